"""Motor-primitive units and the swing starter: the leg network of the public Hector Walknet.

The seed (Sect. 3.3) equips each procedure with a motivation unit and multiplies the procedure's
output by it. The public Hector Walknet (cognitiveWalker, reference notes §1.3) refines this
with four motor-primitive units per leg between the swing/stance units and the movements, and a
phasic swing starter; its units have no time constants (``MotivationParams.unit_dynamics`` = 1)
and are updated synchronously from the last step's outputs plus this step's sensors. Per leg
(``W[target, source]``, ``ws = 3``: ``k = 9·ws/(ws+1) = 6.75``, ``g = 9/(ws+1) = 2.25``):

* swing ← swing 0.6, stance −0.75, leg 0.25, swing_to_front 0.8, swing_to_back 0.8,
  swing_starter +6.75 (and the PEP sensor +6.75, ``sensor_weights``);
* stance ← stance 0.25, swing −0.75, leg 0.25, stance_to_front 0.8, stance_to_back 0.8,
  swing_starter −6.75 (PEP sensor −6.75, ground contact +2.25);
* swing_to_front ← itself 0.6, swing 0.45, swing_to_back −0.6, backward −0.15;
* swing_to_back ← itself 0.6, swing 0.45, swing_to_front −0.6, forward −0.15;
* stance_to_back ← itself 0.6, stance 0.45, stance_to_front −0.6, backward −0.15;
* stance_to_front ← itself 0.25, stance 0.45, stance_to_back −0.6, forward −0.15;
* swing_starter ← swing 1: a phasic unit, on (1) in the first ``steps(starter_window)`` steps
  its input is above 0.25, then 0 until the input falls below 0.25 again (``starter``).

"forward" / "backward" are the leg's walking-direction units, here its Target-net units
(target_fw / target_bw). With ``primitive_gating`` = 1 Swing-net runs while swing_to_front or
swing_to_back is above 0.5 and Stance-net while stance_to_back or stance_to_front is: the
primitives lag the swing/stance units by two steps, so after a touchdown Swing-net keeps running
for 11 steps beside Stance-net and their joint velocities add (reference notes §1.3).

The units hold no weights in the seed's network, so ``specialize`` compiles them out there
(``Config.primitive_units = False``) and those presets carry the seed's 34 units only.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from walknet_jax import types as T
from walknet_jax.controller import clock, gates, motivation
from walknet_jax.types import Config, MotivationParams

#: Input threshold of the phasic swing-starter unit (Hector's ``PhasicUnit``).
STARTER_THRESHOLD = 0.25
#: Threshold above which a motor-primitive unit runs its movement.
PRIMITIVE_THRESHOLD = 0.5
#: Hector's ``ws = 3``: sensor and starter weight ``9 ws/(ws + 1)``, contact ``9/(ws + 1)``.
HECTOR_K, HECTOR_G = 6.75, 2.25
#: Sensor weights ``[sensor, unit]`` (PEP, contact) → (swing, stance) of the Hector network.
HECTOR_SENSOR_WEIGHTS = np.array([[HECTOR_K, -HECTOR_K], [0.0, HECTOR_G]])
#: First index of the units that are not the seed's (the primitives and the starters).
FIRST = T.N_BASE_UNITS
_STARTERS = slice(T.leg_unit(T.SWING_STARTER, 0), T.leg_unit(T.SWING_STARTER, 0) + 6)
assert _STARTERS.stop == T.N_UNITS  # the starters are the last block (``starter``)


def hector_network() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights, bias and τ of the Hector leg network above (global units as ``default_network``).

    The swing and stance units lose the seed network's bias (−0.5), self-weights (1), mutual
    inhibition (−1) and walk input (0.5) for Hector's; the stand unit keeps its hold on stance
    (2.5) and swing (−1), which Hector does not have.

    Returns:
        weights (N_UNITS, N_UNITS) ``W[target, source]``, bias (N_UNITS,), tau (N_UNITS,) s.
    """
    w, bias, tau = motivation.default_network()
    for k in range(6):
        u = {kind: T.leg_unit(i, k) for i, kind in enumerate(T.LEG_UNIT_KINDS)}
        sw, st, leg = u["swing"], u["stance"], u["leg"]
        fw, bw = u["target_fw"], u["target_bw"]
        sw_f, sw_b = u["swing_to_front"], u["swing_to_back"]
        st_b, st_f, start = u["stance_to_back"], u["stance_to_front"], u["swing_starter"]
        bias[sw] = bias[st] = 0.0
        w[sw, T.WALK] = w[st, T.WALK] = 0.0
        w[sw, [sw, st, leg, sw_f, sw_b, start]] = [0.6, -0.75, 0.25, 0.8, 0.8, HECTOR_K]
        w[st, [st, sw, leg, st_f, st_b, start]] = [0.25, -0.75, 0.25, 0.8, 0.8, -HECTOR_K]
        w[sw_f, [sw_f, sw, sw_b, bw]] = [0.6, 0.45, -0.6, -0.15]
        w[sw_b, [sw_b, sw, sw_f, fw]] = [0.6, 0.45, -0.6, -0.15]
        w[st_b, [st_b, st, st_f, bw]] = [0.6, 0.45, -0.6, -0.15]
        w[st_f, [st_f, st, st_b, fw]] = [0.25, 0.45, -0.6, -0.15]
        w[start, sw] = 1.0
    return w, bias, tau


def used(mp: MotivationParams) -> bool:
    """Whether concrete ``mp`` (any leading batch axes) needs the primitive units: a non-zero
    weight to or from one of them, or ``primitive_gating`` ≠ 0."""
    w = np.asarray(mp.weights)
    return bool(
        np.any(w[..., FIRST:, :] != 0)
        or np.any(w[..., :, FIRST:] != 0)
        or np.any(np.asarray(mp.primitive_gating) != 0)
    )


def starter(activation: jnp.ndarray, count: jnp.ndarray, window, cfg: Config):
    """The phasic swing starters after this step's update of the network.

    Each starter's updated activation (``W[starter, swing] · o_swing`` of the last step) is its
    input; ``count`` counts the consecutive steps it has been above ``STARTER_THRESHOLD``, and
    the output is 1 for counts 1 … ``steps(window)`` (the steps after a swing onset's step:
    20 steps for 0.2 s), else 0.

    Args:
        activation: (N_UNITS,) activations after ``motivation.update``.
        count: (6,) int32 counts of the last step.
        window: () ``starter_window``, s.
        cfg: static configuration.

    Returns:
        (activations with the starters' outputs, (6,) new counts).
    """
    above = activation[_STARTERS] > STARTER_THRESHOLD
    count = jnp.where(above, count + 1, 0)
    on = (count >= 1) * clock.before(count - 1, window, cfg.ctrl_dt, cfg)
    return jnp.concatenate([activation[: _STARTERS.start], on]), count


def _above_half(o: jnp.ndarray, cfg: Config) -> jnp.ndarray:
    """``1[o > 0.5]`` (soft: a sigmoid)."""
    return 1.0 - gates.above(PRIMITIVE_THRESHOLD - o, cfg, 0.1)


def movement_gates(leg_o: jnp.ndarray, gating, cfg: Config) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(6,) factors of Swing-net and Stance-net: the unit outputs (gating 0) or the primitives.

    Args:
        leg_o: (10, 6) per-leg unit outputs (``motivation.leg_outputs``).
        gating: () ``MotivationParams.primitive_gating``.
        cfg: static configuration.
    """
    swing_on = _above_half(leg_o[T.SWING_TO_FRONT], cfg) + _above_half(leg_o[T.SWING_TO_BACK], cfg)
    stance_on = _above_half(leg_o[T.STANCE_TO_BACK], cfg) + _above_half(
        leg_o[T.STANCE_TO_FRONT], cfg
    )
    swing = (1.0 - gating) * leg_o[T.SWING] + gating * jnp.minimum(swing_on, 1.0)
    stance = (1.0 - gating) * leg_o[T.STANCE] + gating * jnp.minimum(stance_on, 1.0)
    return swing, stance
