"""Motivation-unit network (seed Sect. 3.3, DESIGN §4.2): low-pass or instantaneous units.

Each unit i has activation ``a_i`` and output ``o_i = clip(a_i, 0, 1)`` (threshold at 0,
saturation at 1) and follows, synchronously from the last step's outputs,

    a_i ← a_i + r_i · (bias_i + Σ_j W_ij o_j + input_i − a_i),   r_i = rate(dt, τ_i, d).

``MotivationParams.unit_dynamics`` d = 0 is the low-pass network, ``r_i = min(dt/τ_i, 1)``;
d = 1 the instantaneous one of the public Hector Walknet (reference notes §1.3), ``r_i = 1``:
``a_i = bias_i + Σ_j W_ij o_j + input_i`` with no memory beyond the self-weights, the sensor
inputs of this step (the PEP sensor, ground contact) and the other units' outputs of the last.
The coordination-channel units follow the same choice (``channel_tau``).

Global units ``walk``, ``stand``, ``forward``, ``backward``; per leg ``leg``, ``swing``,
``stance``, ``target_fw``, ``target_bw`` (index helpers in ``types``). Winner-take-all by mutual
inhibition: swing vs stance of one leg, target_fw vs target_bw, forward vs backward, walk vs stand.
Coalitions by excitation: leg units with walk (and stand, so that standing legs hold).
Self-excitation makes each WTA pair bistable, so a state persists after its trigger is gone
(the memory that the Hector net gets from self-weights 0.6 / 0.25, reference notes §1.3).

The sensory inputs are the leg's PEP sensor (stance → swing) and ground contact after the
minimum swing time (swing → stance). The PEP sensor input is stronger than the contact input so
that reaching the PEP ends a stance even though the foot still touches the ground (as the
Hector net: behindPEP ±6.75 against gc 2.25).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import types as T

#: Relative weight of the PEP sensor against the ground-contact sensor.
PEP_OVER_CONTACT = 2.0
#: Weight stand → stance. A standing, loaded foot beyond its PEP threshold drives its stance
#: unit with −0.5 + o_stance + gain·(1 − PEP_OVER_CONTACT) + w = w − 1.5 (gain 2); stance stays
#: saturated (≥ 1, so swing stays off) only for w ≥ 2.5. With w = 1 such a foot stepped while
#: standing (the rules keep shifting PEP thresholds after the stop).
STAND_TO_STANCE = 2.5


def default_network(
    self_excitation: float = 1.0,
    mutual_inhibition: float = 1.0,
    tau_leg: float = 0.02,
    tau_global: float = 0.05,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Default weight matrix, bias and time constants of the motivation network.

    Swing unit of a walking leg: ``a* = −0.5 + 1·o_swing − 1·o_stance + 0.5·o_walk + inputs``,
    so an ongoing swing (o_swing = 1) settles at 1 and an ongoing stance keeps swing at −1 (off);
    the stance unit mirrors it and is also excited by ``stand`` (standing legs stay in stance).

    Returns:
        weights (N_UNITS, N_UNITS) ``W[target, source]``, bias (N_UNITS,), tau (N_UNITS,) s.
    """
    n = T.N_UNITS
    w = np.zeros((n, n))
    bias = np.zeros(n)
    tau = np.full(n, tau_leg)
    s, m = self_excitation, mutual_inhibition
    for a, b in ((T.WALK, T.STAND), (T.FORWARD, T.BACKWARD)):
        w[a, a] = w[b, b] = s
        w[a, b] = w[b, a] = -2 * m
        tau[a] = tau[b] = tau_global
    for k in range(6):
        leg = T.leg_unit(T.LEG, k)
        sw, st = T.leg_unit(T.SWING, k), T.leg_unit(T.STANCE, k)
        tfw, tbw = T.leg_unit(T.TARGET_FW, k), T.leg_unit(T.TARGET_BW, k)
        # Leg unit: coalition with walk and stand.
        w[leg, T.WALK] = 1.0
        w[leg, T.STAND] = 1.0
        # Swing / stance WTA, gated by the walk coalition.
        bias[sw] = bias[st] = -0.5
        w[sw, sw] = w[st, st] = s
        w[sw, st] = w[st, sw] = -m
        w[sw, T.WALK] = 0.5
        w[st, T.WALK] = 0.5
        # Standing holds every leg in stance (seed Sect. 4, "Standing still and walking"),
        # even against the PEP sensor (STAND_TO_STANCE).
        w[st, T.STAND] = STAND_TO_STANCE
        w[sw, T.STAND] = -1.0
        # Target-net memories: forward / backward WTA.
        w[tfw, tfw] = w[tbw, tbw] = 0.5 * s
        w[tfw, tbw] = w[tbw, tfw] = -m
        w[tfw, T.FORWARD] = 1.0
        w[tbw, T.BACKWARD] = 1.0
    return w, bias, tau


def rate(dt: float, tau, dynamics) -> jnp.ndarray:
    """Per-step update rate of units with time constant(s) ``tau`` (s): ``min(dt/τ, 1)`` for
    ``dynamics`` 0 (low-pass), 1 for ``dynamics`` 1 (instantaneous), linear in between."""
    return dynamics + (1.0 - dynamics) * jnp.minimum(dt / tau, 1.0)


def step(activation: jnp.ndarray, drive: jnp.ndarray, r: jnp.ndarray) -> jnp.ndarray:
    """``a + r (drive − a)``; exactly ``drive`` where ``r`` = 1 (an instantaneous unit)."""
    return jnp.where(r >= 1.0, drive, activation + r * (drive - activation))


def outputs(activation: jnp.ndarray) -> jnp.ndarray:
    """Unit outputs ``o = clip(a, 0, 1)`` (piecewise linear)."""
    return jnp.clip(activation, 0.0, 1.0)


def update(
    activation: jnp.ndarray,
    weights: jnp.ndarray,
    bias: jnp.ndarray,
    tau: jnp.ndarray,
    external_input: jnp.ndarray,
    dt: float,
    connections: tuple | None = None,
    gathered: bool = False,
    constant: tuple | None = None,
    dynamics=0.0,
) -> jnp.ndarray:
    """One step of the whole network (synchronous update).

    Args:
        activation: (n,) current activations (n = ``N_UNITS``, or ``N_BASE_UNITS`` with the
            primitive units compiled out).
        weights: (N, N) ``W[target, source]`` (its first n rows and columns are used).
        bias: (n,) bias.
        tau: (n,) time constants, s.
        external_input: (n,) sensory / command input of this step.
        dt: control period, s.
        connections: optional static sorted ``(target, source)`` pairs holding every non-zero
            of ``weights`` (``Config.motivation_connections``): ``W @ o`` is then summed over
            those only (the presets: 104 of 34 × 34, at most 4 per unit), same value up to
            float rounding.
        gathered: with ``connections``, ``weights`` is already ``gather_weights(W, connections)``
            (L, N), computed once per rollout (``controller.prepare``).
        constant: optional static weights of ``connections`` (``Config.motivation_weights``,
            the same for the whole batch): ``weights`` is then ignored and ``W @ o`` is a
            product with the constant matrix they form.
        dynamics: () ``MotivationParams.unit_dynamics`` (0 low-pass, 1 instantaneous).

    Returns:
        (n,) new activations.
    """
    o = outputs(activation)
    n = activation.shape[-1]
    if constant:
        # One product with a constant matrix: under vmap a single matrix product over the
        # batch instead of per-configuration gathers and sums (CPU throughput,
        # results/benchmarks.md).
        w = constant_matrix(connections, constant, n)
        recurrent = jnp.dot(jnp.asarray(w), o, precision=jax.lax.Precision.HIGHEST)
    elif connections:
        w = weights if gathered else gather_weights(weights, connections, n)
        source, _ = _sources(connections, n)
        recurrent = jnp.sum(w * o[source], axis=0)
    else:
        # HIGHEST: a float32 product on GPUs too (their default f32 matmul may round to TF32).
        w = weights if weights.shape[-1] == n else weights[:n, :n]
        recurrent = jnp.dot(w, o, precision=jax.lax.Precision.HIGHEST)
    drive = bias + recurrent + external_input
    return step(activation, drive, rate(dt, tau, dynamics))


def connections_of(weights) -> tuple:
    """Sorted ``(target, source)`` pairs of the non-zeros of concrete ``weights`` (N, N),
    union over any leading batch axes (``specialize.py``)."""
    w = np.asarray(weights)
    nz = (w.reshape(-1, *w.shape[-2:]) != 0).any(axis=0)
    return tuple((int(t), int(s)) for t, s in zip(*np.nonzero(nz)))


def weights_at(weights, connections: tuple) -> tuple | None:
    """``Config.motivation_weights`` of concrete ``weights`` (N, N) with leading batch axes:
    the float32 weight of each of ``connections``, or ``None`` where the batch's networks
    differ (``specialize.py``)."""
    w = np.asarray(weights, dtype=np.float32).reshape(-1, *np.shape(weights)[-2:])
    if not np.all(w == w[:1]):
        return None
    return tuple(float(w[0, t, s]) for t, s in connections)


@functools.lru_cache(maxsize=32)
def constant_matrix(connections: tuple, values: tuple, n: int) -> np.ndarray:
    """(n, n) float32 ``W[target, source]`` with ``values`` at ``connections``, else 0."""
    w = np.zeros((n, n), dtype=np.float32)
    for (t, s), v in zip(connections, values, strict=True):
        w[t, s] = v
    return w


def gather_weights(weights: jnp.ndarray, connections: tuple, n: int | None = None) -> jnp.ndarray:
    """(L, n) weight of each of the first n units' l-th connection (0 on padding), from (N, N)
    ``weights`` (n = N by default).

    Loop-invariant: ``controller.prepare`` computes it once per rollout; ``update`` accepts it
    in place of ``weights``.
    """
    n = weights.shape[-1] if n is None else n
    source, valid = _sources(connections, n)
    return jnp.where(valid, weights[np.arange(n)[None, :], source], 0.0)


@functools.lru_cache(maxsize=32)
def _sources(connections: tuple, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(L, N) source index of each unit's l-th connection (padding: the unit itself) and
    (L, N) validity, L = the most connections of one unit."""
    rows = [[s for t, s in connections if t == u] for u in range(n)]
    width = max(1, max(len(r) for r in rows))
    source = np.tile(np.arange(n), (width, 1))
    valid = np.zeros((width, n), dtype=bool)
    for u, r in enumerate(rows):
        source[: len(r), u], valid[: len(r), u] = r, True
    return source, valid


def command_inputs(
    velocity: jnp.ndarray, leg_mask: jnp.ndarray, stand_below: float = 0.005, n: int = T.N_UNITS
):
    """External inputs from the velocity command and the amputation mask.

    ``|v| > stand_below`` drives ``walk``, else ``stand``; the sign of v drives ``forward`` or
    ``backward``; a missing leg's leg unit gets a strong inhibition (its procedures are off).

    Args:
        velocity: () commanded velocity, m/s.
        leg_mask: (6,) 1 = leg present.
        stand_below: speed under which the animal stands, m/s.
        n: length of the unit vector.

    Returns:
        (n,) input vector.
    """
    walking = (jnp.abs(velocity) > stand_below).astype(jnp.float32)
    fwd = (velocity >= 0).astype(jnp.float32)
    # ±1 command inputs: strong enough to switch a self-exciting WTA pair, weaker than its
    # saturated self-excitation plus mutual inhibition, so a switch takes a few τ.
    # Built by concatenation in unit order (walk, stand, forward, backward, leg ×6, rest).
    global_in = jnp.stack([2 * walking - 1, 1 - 2 * walking, 2 * fwd - 1, 1 - 2 * fwd])
    rest = jnp.zeros(n - T.N_GLOBAL_UNITS - 6)
    return jnp.concatenate([global_in, -5.0 * (1.0 - leg_mask), rest])


#: ``MotivationParams.sensor_weights`` of the seed presets: PEP sensor +2 / −2 into swing /
#: stance (``PEP_OVER_CONTACT``× the contact's), ground contact −1 / +1.
SENSOR_WEIGHTS = np.array([[PEP_OVER_CONTACT, -PEP_OVER_CONTACT], [-1.0, 1.0]])


def sensor_inputs(
    pep_sensor: jnp.ndarray,
    touchdown: jnp.ndarray,
    gain: jnp.ndarray,
    weights: jnp.ndarray = SENSOR_WEIGHTS,
    n: int = T.N_UNITS,
) -> jnp.ndarray:
    """External inputs of the leg sensors into the swing and stance units.

    Args:
        pep_sensor: (6,) 1 when the foot is beyond its (shifted) PEP threshold.
        touchdown: (6,) ground contact after the minimum swing time, 0..1.
        gain: () sensor gain.
        weights: (2, 2) ``[sensor, unit]``: PEP, contact → swing, stance (``sensor_weights``).
        n: length of the unit vector.

    Returns:
        (n,) input vector (zero for global, leg and target units).
    """
    swing_in = gain * (weights[0, 0] * pep_sensor + weights[1, 0] * touchdown)
    stance_in = gain * (weights[0, 1] * pep_sensor + weights[1, 1] * touchdown)
    # Unit order: global, leg ×6, swing ×6, stance ×6, the rest (types.leg_unit).
    assert T.SWING == T.LEG + 1 and T.STANCE == T.SWING + 1
    zeros = jnp.zeros(T.N_GLOBAL_UNITS + 6 * T.SWING)
    tail = jnp.zeros(n - T.N_GLOBAL_UNITS - 6 * (T.STANCE + 1))
    return jnp.concatenate([zeros, swing_in, stance_in, tail])


def leg_outputs(activation: jnp.ndarray) -> jnp.ndarray:
    """(K, 6) outputs of the per-leg units, one row per kind of ``types.LEG_UNIT_KINDS``
    (K = 10, or 5 with the primitive units compiled out: leg, swing, stance, target_fw/bw)."""
    return outputs(activation[T.N_GLOBAL_UNITS :]).reshape(-1, 6)


class Units(NamedTuple):
    """The motivation units' outputs at one step, as the controller reads them (one hexapod).

    Attributes:
        o: (n,) outputs of all units, 0..1 (``outputs``; global units at ``types.WALK`` …).
        leg: (K, 6) outputs of the per-leg units (``leg_outputs``; rows ``types.SWING`` …).
        direction: () walking direction, +1 where the forward unit's output is at least the
            backward unit's, else −1 (seed Sect. 3.3: the fw/bw units select the direction).
    """

    o: jnp.ndarray
    leg: jnp.ndarray
    direction: jnp.ndarray


def read_units(activation: jnp.ndarray) -> Units:
    """``Units`` of the (n,) unit activations ``activation``."""
    o = outputs(activation)
    direction = jnp.where(o[T.FORWARD] >= o[T.BACKWARD], 1.0, -1.0)
    return Units(o=o, leg=leg_outputs(activation), direction=direction)


def initial_activation(standing: bool = False, backward: bool = False, n: int = T.N_UNITS):
    """(n,) activations of a walking (or standing) hexapod in stance.

    Forward-walking units (forward, target_fw) on, or with ``backward`` the backward and
    target_bw units (the bw Target-net memories); with the primitive units (n = ``N_UNITS``)
    the stance primitive of the walking direction (``primitives.py``) on too.
    """
    a = np.zeros(T.N_UNITS)
    a[T.STAND if standing else T.WALK] = 1.0
    a[T.BACKWARD if backward else T.FORWARD] = 1.0
    for k in range(6):
        a[T.leg_unit(T.LEG, k)] = 1.0
        a[T.leg_unit(T.STANCE, k)] = 1.0
        a[T.leg_unit(T.TARGET_BW if backward else T.TARGET_FW, k)] = 1.0
        a[T.leg_unit(T.STANCE_TO_FRONT if backward else T.STANCE_TO_BACK, k)] = 1.0
    return a[:n]
