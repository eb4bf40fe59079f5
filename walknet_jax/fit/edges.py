"""A 24-parameter recovery problem (DESIGN §7): per-edge rule strengths and per-leg AEP/PEP of
the hard, noisy controller, from its expected gait statistics.

- **free** (24): the ipsilateral edge strengths of rules 1, 2 and 3 (seed Sect. 3.2; four edges
  each: rule 1 and 2 posterior → anterior, rule 3 anterior → posterior, on both sides) and the
  forward AEP and PEP x of every leg (Target-net memories, seed Sect. 3.1);
- **truth**: the ``tuned`` preset at 0.6 m/s with every free value moved by a seeded uniform
  draw within ±40 % of its half-range (``TRUTH_SEED``);
- **model**: the hard controller with a 1 cm PEP jitter (``pep.jitter``'s distribution, drawn per
  touchdown, ``fit.straight``), so the statistic is a random variable whose expectation is smooth
  in the parameters; every evaluation averages ``n_seeds`` noise seeds × ``duration`` s after a
  ``warmup`` (one vmapped batch);
- **statistics** (35): per leg the swing fraction, the mean foot x at lift-off and at
  touchdown (m, body frame), the step frequency (Hz) and the swing-onset phasors of L2 … R3
  relative to L1 (cos, sin: a phase difference as a chord on the unit circle);
- **data**: the expected statistics at the truth over ``DATA_SEEDS`` seeds (disjoint from the
  training seeds); **loss**: Σ ((mean statistic − data) / scale)²; validated on further unseen
  seeds (``validation_loss``).

The loss is computed by a straight-through rollout (``fit.straight``): its value *is* the hard
controller's, and ``jax.grad`` of the same function is the straight-through gradient (truncated
every ``horizon`` s), so gradient-free and gradient methods see one and the same loss.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import legs, presets
from walknet_jax.fit import soft_gait
from walknet_jax.fit import straight as fit_straight
from walknet_jax.fit.optimize import ParamSpec, apply_specs
from walknet_jax.fit.targets import Problem
from walknet_jax.types import Params

#: Ipsilateral edges (sender, receiver): rules 1 and 2 posterior → anterior, rule 3 the reverse.
POST_TO_ANT = tuple(tuple(int(i) for i in e) for e in np.argwhere(legs.IPSI_POST_TO_ANT > 0))
ANT_TO_POST = tuple(tuple(int(i) for i in e) for e in np.argwhere(legs.IPSI_ANT_TO_POST > 0))
VELOCITY = 0.6  # m/s
JITTER = 0.01  # m, PEP jitter σ of the model
TRUTH_SEED = 7
TRUTH_FRACTION = 0.4
#: Noise seeds: the data's, the validation's (the training seeds are 0 … n_seeds − 1).
DATA_SEEDS = tuple(range(50_000, 50_256))
VALIDATION_SEEDS = tuple(range(60_000, 60_064))
#: Loss scale of each statistic group.
SCALES = {"swing_fraction": 0.01, "liftoff_x": 0.005, "touchdown_x": 0.005, "freq_hz": 0.02}
SCALES |= {"phasor": 0.04}


def base_params(velocity: float = VELOCITY) -> Params:
    """``tuned`` at ``velocity`` with the model's PEP jitter."""
    p = presets.get_preset("tuned", velocity)
    return p.replace(rules=p.rules.replace(pep_jitter=jnp.float32(JITTER)))


def _edge_spec(rule: int, field: str, edge, lo: float, hi: float) -> ParamSpec:
    name = f"r{rule}_{legs.LEG_NAMES[edge[0]]}{legs.LEG_NAMES[edge[1]]}"
    return ParamSpec(name, f"rules.{field}", lo, hi, "m (PEP shift of the edge)", "set", edge)


def edge_specs(base: Params | None = None) -> tuple[ParamSpec, ...]:
    """The 24 free parameters: 12 edge strengths (m) and 6 AEP + 6 PEP x (m, ± 5 cm)."""
    base = base_params() if base is None else base
    specs = [_edge_spec(1, "r1_swing_shift", e, -0.35, -0.05) for e in POST_TO_ANT]
    specs += [_edge_spec(2, "r2_shift", e, 0.04, 0.24) for e in POST_TO_ANT]
    specs += [_edge_spec(3, "r3_shift", e, 0.05, 0.20) for e in ANT_TO_POST]
    for field, what in (("aep_x_fw", "AEP"), ("pep_x_fw", "PEP")):
        values = np.asarray(getattr(base.swing, field), float)
        for k, name in enumerate(legs.LEG_NAMES):
            v = float(values[k])
            unit = f"m ({what} x, body frame)"
            specs.append(ParamSpec(f"{what.lower()}_{name}", f"swing.{field}", v - 0.05, v + 0.05,
                                   unit, "set", k))  # fmt: skip
    return tuple(specs)


def true_theta(specs, seed: int = TRUTH_SEED, fraction: float = TRUTH_FRACTION) -> np.ndarray:
    """(P,) truth: the preset's values moved by U(−fraction, fraction) × half-range."""
    init = np.asarray([_value(base_params(), s) for s in specs])
    half = np.asarray([(s.hi - s.lo) / 2 for s in specs])
    draw = np.random.default_rng(seed).uniform(-fraction, fraction, len(specs))
    return init + draw * half


def _value(params: Params, spec: ParamSpec) -> float:
    from walknet_jax.struct import get_path

    return float(np.asarray(get_path(params, spec.path))[spec.index])


def record_stats(rec: fit_straight.StraightRecord, dt: float) -> dict:
    """Statistics of one hard record (pure JAX; differentiable through the straight-through
    tangents): swing fraction (6,), lift-off / touchdown foot x (6,) each, m, step frequency
    (Hz) and the (5, 2) swing-onset phasors of L2 … R3 relative to L1."""
    s, fx = rec.swinging, rec.foot_x
    on, off = soft_gait.onset_density(s), soft_gait.touchdown_density(s)
    freq = soft_gait.step_frequency(s, dt)
    _, z = soft_gait.onset_phases(s, dt, freq)
    return {
        "swing_fraction": soft_gait.swing_fraction(s),
        "liftoff_x": jnp.sum(on * fx, axis=0) / (jnp.sum(on, axis=0) + 1e-6),
        "touchdown_x": jnp.sum(off * fx, axis=0) / (jnp.sum(off, axis=0) + 1e-6),
        "freq_hz": freq,
        "phasor": jnp.stack([jnp.real(z[1:]), jnp.imag(z[1:])], axis=-1),
    }


@dataclasses.dataclass(frozen=True)
class Sampling:
    """How one evaluation samples the model (static).

    Attributes:
        n_seeds: noise seeds per evaluation (vmapped).
        warmup: hard warm-up before the record, s (no gradient).
        duration: recorded window, s.
        horizon: truncation of the straight-through gradient, s (None: the whole window).
        tau_soft: temperature of the straight-through derivatives.
        remat: recompute each truncation chunk in the backward pass (less memory).
    """

    n_seeds: int = 16
    warmup: float = 3.0
    duration: float = 15.0
    horizon: float | None = 0.5
    tau_soft: float = 0.5
    remat: bool = True


def expected_stats(theta, base: Params, specs, sampling: Sampling, seeds) -> dict:
    """Mean over ``seeds`` of :func:`record_stats` (pure JAX; one vmapped batch)."""
    cfg = fit_straight.straight_config(sampling.tau_soft)
    params = apply_specs(base, specs, theta)

    def one(seed):
        rec = fit_straight.simulate(params, cfg, jax.random.key(seed), sampling.warmup,
                                    sampling.duration, sampling.horizon, sampling.remat)  # fmt: skip
        return record_stats(rec, cfg.ctrl_dt)

    per = jax.vmap(one)(jnp.asarray(seeds, jnp.uint32))
    return jax.tree_util.tree_map(lambda x: jnp.mean(x, axis=0), per)


def stats_loss(stats: dict, data: dict) -> jax.Array:
    """Σ over groups and legs of ((statistic − data) / SCALES[group])² (scalar)."""
    total = 0.0
    for k, scale in SCALES.items():
        total = total + jnp.sum(((stats[k] - data[k]) / scale) ** 2)
    return total


def edge_problem(sampling: Sampling = Sampling(), truth=None) -> Problem:
    """The 24-parameter recovery problem (``Problem.loss`` = ``hard_loss``, see module doc)."""
    base = base_params()
    specs = edge_specs(base)
    truth = true_theta(specs) if truth is None else np.asarray(truth, float)
    data_sampling = dataclasses.replace(sampling, horizon=None, remat=False)
    data = jax.jit(lambda th: expected_stats(th, base, specs, data_sampling, DATA_SEEDS))(
        jnp.asarray(truth, jnp.float32)
    )
    data = jax.tree_util.tree_map(np.asarray, data)
    train = tuple(range(sampling.n_seeds))
    loss = lambda th: stats_loss(expected_stats(th, base, specs, sampling, train), data)
    validation = lambda th: stats_loss(
        expected_stats(th, base, specs, data_sampling, VALIDATION_SEEDS), data
    )
    return Problem(
        name="edges",
        base=base,
        specs=specs,
        loss=loss,
        stats=lambda th: expected_stats(th, base, specs, sampling, train),
        targets={k: np.asarray(v).tolist() for k, v in data.items()},
        truth=tuple(float(t) for t in truth),
        hard_loss=loss,
        validation_loss=validation,
    )
