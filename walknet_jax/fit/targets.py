"""Fit problems (DESIGN §7): model statistics, losses and the three targets of ``walknet fit``.

- ``synthetic``: rule parameters recovered from trajectories simulated with known values
  (``fit.recovery``; :func:`synthetic_stats` is the older body-parameter problem on gait
  statistics, kept for notebook 03);
- ``fly``: the Spotlight clip (``fly.py``): duty, swing-onset phases, period and swing duration
  in model time (``fly.TIME_SCALE``);
- ``stick``: stick-insect literature (``data/literature_targets.csv``): Dürr 2005 efficacy
  ranges per rule group, swing duration ≈ constant and stance duration ∝ 1/v over velocities.

Model statistics come from a relaxed truncated window (``relax.simulate_window``) and
``soft_gait.soft_summary``; fitted results are checked with the *hard* controller and
``gait.py`` (:func:`hard_stats`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import legs, presets, rollout
from walknet_jax.analysis import gait
from walknet_jax.fit import fly, relax, soft_gait
from walknet_jax.fit.optimize import FitConfig, ParamSpec, apply_specs
from walknet_jax.struct import get_path
from walknet_jax.types import Config, Params

PHASES = tuple(f"phase_{n}" for n in legs.LEG_NAMES[1:])


@dataclasses.dataclass(frozen=True)
class Window:
    """Relaxed rollout used by a loss: temperature, warm-up (no gradient) and window, s."""

    tau_soft: float = 0.1
    warmup: float = 3.0
    window: float = 8.0

    @property
    def cfg(self) -> Config:
        return Config(soft=True, tau_soft=self.tau_soft)


def model_stats(params: Params, win: Window) -> dict:
    """Soft statistics (``soft_gait.soft_summary`` + ``speed_mps``) of one relaxed window."""
    rec = relax.simulate_window(params, win.cfg, win.warmup, win.window)
    stats = soft_gait.soft_summary(rec.swinging, win.cfg.ctrl_dt)
    stats["speed_mps"] = relax.speed(rec, win.cfg.ctrl_dt)
    stats["diverged"] = rec.diverged
    return stats


def stat_loss(stats: dict, targets: dict, scales: dict) -> jax.Array:
    """Σ_k ((stat_k − target_k) / scale_k)²; phases by their chord on the unit circle / 2π."""
    total = 0.0
    for k, scale in scales.items():
        if k.startswith("phase_"):
            d = jnp.abs(jnp.exp(2j * jnp.pi * stats[k]) - jnp.exp(2j * jnp.pi * targets[k]))
            d = d / (2 * jnp.pi)
        else:
            d = stats[k] - targets[k]
        total = total + (d / scale) ** 2
    return total


def duerr_groups(s: jax.Array, dt: float) -> dict:
    """Dürr-2005 efficacy (0..1) per rule group, mean over the group's leg pairs.

    rule 1 (inhibitory; sender lift-off, receiver onsets within 0–0.2 s, the sender's swing):
    ipsilateral posterior→anterior pairs and contralateral pairs; rules 2 and 3 (excitatory;
    sender touchdown, receiver onsets within 0–0.4 s): ipsilateral pairs both ways and
    contralateral pairs.
    """
    ipsi_pa = np.argwhere(legs.IPSI_POST_TO_ANT > 0)
    ipsi = np.argwhere((legs.IPSI_POST_TO_ANT + legs.IPSI_ANT_TO_POST) > 0)
    contra = np.argwhere(legs.CONTRA > 0)

    def mean(pairs, window, event, inhibitory):
        vals = [
            soft_gait.duerr_efficacy(s, dt, int(a), int(b), window, event, inhibitory)
            for a, b in pairs
        ]
        return jnp.mean(jnp.stack(vals))

    return {
        "eff_rule1_ipsi": mean(ipsi_pa, (0.0, 0.2), "swing", True),
        "eff_rule1_contra": mean(contra, (0.0, 0.2), "swing", True),
        "eff_rule23_ipsi": mean(ipsi, (0.0, 0.4), "stance", False),
        "eff_rule23_contra": mean(contra, (0.0, 0.4), "stance", False),
    }


#: Dürr (2005) abstract ranges (literature_targets.csv), fractions.
DUERR_RANGES = {
    "eff_rule1_ipsi": (0.84, 0.95),
    "eff_rule1_contra": (0.29, 0.65),
    "eff_rule23_ipsi": (0.35, 0.56),
    "eff_rule23_contra": (0.08, 0.21),
}


@dataclasses.dataclass(frozen=True)
class Problem:
    """A fit problem: free parameters, loss, targets and how to evaluate a solution.

    Attributes:
        name: target name.
        base: Params the free parameters are applied to.
        specs: free parameters.
        loss: ``loss(theta (P,)) -> scalar`` (pure JAX).
        stats: ``stats(theta) -> dict`` of soft statistics (JAX scalars).
        targets: target statistics (floats, DESIGN §6.1 names where they exist).
        velocities: velocities of the hard check, m/s (None: the base velocity).
        truth: true theta (synthetic target only).
        hard_loss: ``loss(theta) -> scalar`` of the **hard** controller's statistics (pure
            JAX, piecewise constant) for the gradient-free hard stage after the relaxed fit
            (``fit.report.hard_stage``); None: no hard stage.
        settings: the problem's own optimiser settings for ``walknet fit`` (gradient, learning
            rates, patience; steps and seed still come from the command line); None: the
            command line's.
        validation_loss: ``loss(theta)`` on data the hard stage does not optimise (noisy
            models: other noise seeds); the hard stage then keeps the run whose end point
            scores best here instead of on ``hard_loss``. None: select on ``hard_loss``.
    """

    name: str
    base: Params
    specs: tuple[ParamSpec, ...]
    loss: Callable
    stats: Callable
    targets: dict
    velocities: tuple[float, ...] | None = None
    truth: tuple[float, ...] | None = None
    hard_loss: Callable | None = None
    settings: FitConfig | None = None
    validation_loss: Callable | None = None

    @property
    def init(self) -> np.ndarray:
        """(P,) the base's physical values of the free parameters (the 'before' of a fit)."""
        out = []
        for s in self.specs:
            v = np.asarray(get_path(self.base, s.path))
            first = np.asarray(v if s.index is None else v[s.index]).flat[0]  # 'set'
            out.append({"scale": 1.0, "shift": 0.0}.get(s.mode, first))
        return np.asarray(out, float)


SYNTHETIC_SPECS = (
    ParamSpec("velocity", "velocity", 0.5, 0.9, "m/s"),
    ParamSpec("swing_gain", "swing.gain", 0.7, 1.4, "1 (× preset gains 18 /s)", "scale"),
    ParamSpec("pep_shift", "swing.pep_x_fw", -0.04, 0.04, "m (added to the PEPs)", "shift"),
)
SYNTHETIC_TRUTH = (0.62, 1.15, 0.02)
SYNTHETIC_SCALES = {"swing_s": 0.005, "stance_s": 0.01, "period_s": 0.01, "speed_mps": 0.005}


def synthetic_stats(win: Window = Window(), truth=SYNTHETIC_TRUTH) -> Problem:
    """Body-parameter recovery from gait statistics simulated (same window) at ``truth``.

    Free: velocity, swing gain and a PEP shift. Not met within 5 %: the PEP shift is not
    identifiable from these statistics (``results/fit/README.md``); notebook 03's quick demo.
    ``walknet fit --target synthetic`` recovers rule parameters from trajectories instead
    (``fit.recovery.recovery_problem``).
    """
    base = presets.get_preset("tuned", 0.7)
    stats = lambda th: model_stats(apply_specs(base, SYNTHETIC_SPECS, th), win)
    target = {k: float(v) for k, v in stats(jnp.asarray(truth)).items() if jnp.ndim(v) == 0}
    return Problem(
        name="synthetic",
        base=base,
        specs=SYNTHETIC_SPECS,
        loss=lambda th: stat_loss(stats(th), target, SYNTHETIC_SCALES),
        stats=stats,
        targets=target,
        truth=tuple(truth),
    )


FLY_SPECS = (
    ParamSpec("velocity", "velocity", 0.5, 0.95, "m/s (model; × length_scale/TIME_SCALE = fly)"),
    ParamSpec("swing_gain", "swing.gain", 0.5, 1.5, "1 (× preset gains 18 /s)", "scale"),
    ParamSpec("r3_ipsi_v0", "rules.r3_ipsi_sigmoid", 0.2, 0.8, "m/s", "set", 2),
    ParamSpec("r3_contra_c0", "rules.r3_contra_linear", 0.2, 0.8, "1", "set", 0),
    ParamSpec("rule1_gain", "rules.gain", 0.3, 2.0, "1", "set", 0),
    ParamSpec("rule3_gain", "rules.gain", 0.3, 2.0, "1", "set", 2),
)
FLY_SCALES = {k: 0.02 for k in PHASES} | {"duty": 0.02, "period_s": 0.03, "swing_s": 0.02}


def fly_problem(win: Window = Window()) -> Problem:
    """The fly clip: phases, duty (dimensionless) and period/swing in model time."""
    base = fly.fly_preset()
    target = fly.model_targets()
    stats = lambda th: model_stats(apply_specs(base, FLY_SPECS, th), win)
    return Problem(
        name="fly",
        base=base,
        specs=FLY_SPECS,
        loss=lambda th: stat_loss(stats(th), target, FLY_SCALES),
        stats=stats,
        targets=target,
        hard_loss=hard_loss(base, FLY_SPECS, target, FLY_SCALES),
    )


#: The contralateral (sender, receiver) pairs as an index into a (6, 6) table.
CONTRA_PAIRS = tuple(tuple(int(i) for i in ix) for ix in np.nonzero(legs.CONTRA))
STICK_SPECS = (
    ParamSpec("rule1_gain", "rules.gain", 0.2, 2.0, "1", "set", 0),
    ParamSpec("rule2_gain", "rules.gain", 0.2, 2.0, "1", "set", 1),
    ParamSpec("rule3_gain", "rules.gain", 0.2, 2.0, "1", "set", 2),
    ParamSpec("r3_contra_c0", "rules.r3_contra_linear", 0.2, 0.8, "1", "set", 0),
    # Step-to-step variability (pep.jitter): a deterministic walker obeys rule 1 in every step.
    ParamSpec("pep_jitter", "rules.pep_jitter", 0.0, 0.08, "m"),
    ParamSpec("r2_contra_shift", "rules.r2_shift", 0.0, 0.04, "m", "set", CONTRA_PAIRS),
)
STICK_VELOCITIES = (0.2, 0.35, 0.5)
#: Noise seeds of the hard stick loss (averaged) and of the held-out check of a fit.
STICK_KEYS = tuple(range(8))
STICK_VALIDATION_KEYS = tuple(range(200, 208))
STICK_HELDOUT_KEYS = tuple(range(100, 110))
STICK_HARD_DURATION = 30.0  # s per run of the hard loss and of the validation
STICK_HELDOUT_DURATION = 60.0  # s per held-out run
#: The stick fit starts from ``tuned`` with this much PEP jitter (m): a variable walker.
STICK_START_JITTER = 0.02
#: The loss aims at the inner part of each Dürr range (this fraction of its width cut off at
#: both ends), so that the sampling noise of finite noisy runs keeps a fit inside the range.
STICK_RANGE_MARGIN = 0.25


def stick_stats(theta, base: Params, win: Window, velocities=STICK_VELOCITIES) -> dict:
    """Statistics over the velocities: per-velocity swing/stance, stance-vs-v slope, efficacies."""
    per = []
    for v in velocities:
        p = apply_specs(base.replace(velocity=jnp.float32(v)), STICK_SPECS, theta)
        rec = relax.simulate_window(p, win.cfg, win.warmup, win.window)
        st = soft_gait.soft_summary(rec.swinging, win.cfg.ctrl_dt)
        st |= duerr_groups(rec.swinging, win.cfg.ctrl_dt)
        per.append(st)
    out = {k: jnp.mean(jnp.stack([p[k] for p in per])) for k in DUERR_RANGES}
    swing = jnp.stack([p["swing_s"] for p in per])
    stance = jnp.stack([p["stance_s"] for p in per])
    out |= velocity_laws(jnp.asarray(velocities), swing, stance)
    out["swing_s"], out["stance_s"] = jnp.mean(swing), jnp.mean(stance)
    return out


def velocity_laws(velocities: jax.Array, swing: jax.Array, stance: jax.Array) -> dict:
    """``stance_slope`` (least-squares slope of log stance vs log v; insects: −1) and
    ``swing_cv`` (CV of the swing duration over v; insects: ≈ 0) of (V,) durations, s."""
    lv = jnp.log(velocities) - jnp.mean(jnp.log(velocities))
    slope = jnp.sum(lv * (jnp.log(stance) - jnp.log(stance).mean())) / jnp.sum(lv**2)
    return {"stance_slope": slope, "swing_cv": jnp.std(swing) / jnp.mean(swing)}


def stick_loss(stats: dict, margin: float = STICK_RANGE_MARGIN) -> jax.Array:
    """Hinge distance to the Dürr ranges narrowed by ``margin`` of their width at both ends
    (scale 0.05) + slope −1 (scale 0.1) + swing CV (0.05)."""
    total = ((stats["stance_slope"] + 1.0) / 0.1) ** 2 + (stats["swing_cv"] / 0.05) ** 2
    for k, (lo, hi) in DUERR_RANGES.items():
        lo, hi = lo + margin * (hi - lo), hi - margin * (hi - lo)
        total = total + ((jax.nn.relu(lo - stats[k]) + jax.nn.relu(stats[k] - hi)) / 0.05) ** 2
    return total


def stick_hard_stats(
    theta,
    base: Params,
    velocities=STICK_VELOCITIES,
    duration: float = 30.0,
    transient: float = 5.0,
    keys=STICK_KEYS,
) -> dict:
    """:func:`stick_stats` of the **hard** controller (pure JAX; for ``fit.cma``): per velocity
    and noise seed (``keys``: the PEP jitter's draws, one vmapped batch) the soft summary and
    the Dürr groups of the hard record after ``transient``, averaged over the seeds."""
    cfg = Config(duration=duration)
    t0 = round(transient / cfg.ctrl_dt)

    def one(v, k):
        p = apply_specs(base.replace(velocity=v), STICK_SPECS, theta)
        sw = rollout.simulate(p, cfg, jax.random.key(k))[1].swinging[t0:]
        return soft_gait.soft_summary(sw, cfg.ctrl_dt) | duerr_groups(sw, cfg.ctrl_dt)

    vs = jnp.asarray(velocities, jnp.float32)
    per = jax.vmap(lambda v: jax.vmap(lambda k: one(v, k))(jnp.asarray(keys)))(vs)  # (V, K)
    out = {k: jnp.mean(per[k]) for k in DUERR_RANGES}
    swing, stance = jnp.mean(per["swing_s"], axis=1), jnp.mean(per["stance_s"], axis=1)
    return out | velocity_laws(vs, swing, stance)


def stick_heldout(problem: Problem, theta, duration: float = STICK_HELDOUT_DURATION) -> dict:
    """The hard stick statistics at ``theta`` on noise seeds the fit never saw
    (``STICK_HELDOUT_KEYS``, ``duration`` s each), as floats: the check of a fit."""
    theta = jnp.asarray(theta, jnp.float32)
    fn = jax.jit(lambda th: stick_hard_stats(th, problem.base, duration=duration,
                                             keys=STICK_HELDOUT_KEYS))  # fmt: skip
    return {k: float(v) for k, v in fn(theta).items()}


def stick_keys(n_seeds: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Noise seeds of the hard loss and of the validation, ``n_seeds`` each: the defaults
    ``STICK_KEYS`` / ``STICK_VALIDATION_KEYS`` for 8, else ``10000 + i`` and ``20000 + i``;
    never the held-out ``STICK_HELDOUT_KEYS``.

    Raises:
        ValueError: ``n_seeds`` outside 1..10000.
    """
    if not 1 <= n_seeds <= 10_000:
        raise ValueError(f"the stick fit needs 1 to 10000 noise seeds, got {n_seeds}")
    if n_seeds == len(STICK_KEYS):
        return STICK_KEYS, STICK_VALIDATION_KEYS
    return tuple(range(10_000, 10_000 + n_seeds)), tuple(range(20_000, 20_000 + n_seeds))


def stick_problem(
    win: Window = Window(warmup=4.0, window=10.0),
    n_seeds: int = len(STICK_KEYS),
    hard_duration: float = STICK_HARD_DURATION,
) -> Problem:
    """Stick insect: Dürr 2005 ranges, swing ≈ constant, stance ∝ 1/v (slope −1 in log–log).

    ``n_seeds`` noise seeds × ``hard_duration`` s per velocity make one evaluation of the hard
    loss (and, on other seeds, of the validation); more seeds average out more of the PEP
    jitter's sampling noise, which the hard stage could otherwise fit (a GPU affords 64).
    """
    if not np.isfinite(hard_duration) or hard_duration <= 10.0:
        raise ValueError(f"the stick hard duration must be > 10 s, got {hard_duration}")
    keys, val_keys = stick_keys(n_seeds)
    base = presets.get_preset("tuned")
    base = base.replace(rules=base.rules.replace(pep_jitter=jnp.float32(STICK_START_JITTER)))
    stats = lambda th: stick_stats(th, base, win)
    targets = {k: list(r) for k, r in DUERR_RANGES.items()} | {
        "stance_slope": -1.0,
        "swing_cv": 0.0,
    }
    return Problem(
        name="stick",
        base=base,
        specs=STICK_SPECS,
        loss=lambda th: stick_loss(stats(th)),
        stats=stats,
        targets=targets,
        velocities=STICK_VELOCITIES,
        hard_loss=lambda th: stick_loss(
            stick_hard_stats(th, base, duration=hard_duration, keys=keys)
        ),
        validation_loss=lambda th: stick_loss(
            stick_hard_stats(th, base, duration=hard_duration, keys=val_keys)
        ),
    )


def hard_window_stats(
    params: Params, duration: float = 20.0, transient: float = 5.0, key: int = 0
) -> dict:
    """``soft_gait.soft_summary`` of the **hard** controller's 0/1 swing record (pure JAX).

    The same rollout as :func:`hard_stats` (``rollout.simulate``, ``Config(duration)``, the
    record after ``transient``); on hard records the soft estimators agree with ``gait.py`` to
    about 0.02 (``tests/fit/test_fit.py``). Piecewise constant in the parameters: use it with a
    gradient-free optimiser (``fit.cma``).
    """
    cfg = Config(duration=duration)
    rec = rollout.simulate(params, cfg, jax.random.key(key))[1]
    t0 = round(transient / cfg.ctrl_dt)
    stats = soft_gait.soft_summary(rec.swinging[t0:], cfg.ctrl_dt)
    stats["speed_mps"] = (rec.x[-1] - rec.x[t0]) / ((rec.x.shape[0] - 1 - t0) * cfg.ctrl_dt)
    return stats


def hard_loss(
    base: Params, specs, targets: dict, scales: dict, duration: float = 20.0, transient: float = 5.0
):
    """``loss(theta)`` of the hard controller's statistics (:func:`hard_window_stats`) against
    ``targets`` (:func:`stat_loss`; single-velocity problems)."""

    def loss(theta):
        st = hard_window_stats(apply_specs(base, specs, theta), duration, transient)
        return stat_loss(st, targets, scales)

    return loss


def hard_stats(problem: Problem, theta, duration: float = 20.0, transient: float = 5.0):
    """Check with the hard controller: ``gait.summarize`` (+ Dürr groups) per velocity.

    Returns:
        (list of summary dicts, one per velocity; list of (T, 6) hard swing records).
    """
    cfg = Config(duration=duration)
    vs = problem.velocities or (None,)
    out, records = [], []
    for v in vs:
        base = problem.base if v is None else problem.base.replace(velocity=jnp.float32(v))
        p = apply_specs(base, problem.specs, jnp.asarray(theta, jnp.float32))
        rec = rollout.rollout(p, cfg, jax.random.key(0))
        sw = np.asarray(rec.swinging)
        s = gait.summarize(sw, cfg.ctrl_dt, body_x=np.asarray(rec.x), transient=transient)
        t0 = round(transient / cfg.ctrl_dt)
        eff = duerr_groups(jnp.asarray(sw[t0:]), cfg.ctrl_dt)
        s |= {k: float(x) for k, x in eff.items()}
        s["velocity"] = float(p.velocity)
        out.append(s)
        records.append(sw)
    return out, records
