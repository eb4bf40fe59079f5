"""Fitting (DESIGN §7): soft→hard convergence, gradients vs finite differences, differentiable
gait statistics vs gait.py, the fly extractor, the optimiser machinery and parameter recovery."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import fit, presets, rollout
from walknet_jax.analysis import gait
from walknet_jax.fit import fly, relax, soft_gait
from walknet_jax.types import Config

pytestmark = pytest.mark.slow  # fits and CMA-ES runs (about 2 min on 2 cores)

KEYS = ("period_s", "swing_s", "duty", "phase_L2", "phase_L3", "phase_R1", "phase_R2", "phase_R3")


def _deviation(a: dict, b: dict) -> float:
    """Max deviation: durations relative to period, duty absolute, phases circular."""
    dev = [abs(a["period_s"] - b["period_s"]) / b["period_s"]]
    dev += [abs(a["swing_s"] - b["swing_s"]) / b["period_s"], abs(a["duty"] - b["duty"])]
    dev += [float(gait.circular_distance(a[k], b[k])) for k in KEYS[3:]]
    return max(dev)


def test_soft_rollout_converges_to_hard():
    """Gait statistics of the soft controller approach the hard ones as tau_soft → 0."""
    params = presets.get_preset("tuned", 0.7)
    stats = {}
    for tau in (None, 0.3, 0.03, 0.01):
        cfg = Config(duration=12.0, soft=tau is not None, tau_soft=tau or 0.05)
        sw = np.asarray(rollout.rollout(params, cfg, jax.random.key(0)).swinging)
        stats[tau] = gait.summarize(sw, cfg.ctrl_dt, transient=4.0)
    dev = {tau: _deviation(stats[tau], stats[None]) for tau in (0.3, 0.03, 0.01)}
    assert dev[0.03] < dev[0.3] and dev[0.01] < dev[0.3], dev
    assert dev[0.03] < 0.04 and dev[0.01] < 0.04, dev


def test_gradients_agree_with_finite_differences():
    """Reverse-mode gradients of a relaxed short-horizon rollout match central differences."""
    params = presets.get_preset("tuned", 0.7)
    cfg = Config(soft=True, tau_soft=0.5)

    def f(theta):
        p = params.replace(
            velocity=theta[1], swing=params.swing.replace(gain=params.swing.gain * theta[0])
        )
        rec = relax.simulate_window(p, cfg, 0.0, 0.5)
        return jnp.mean(rec.swinging) + jnp.mean(rec.x)

    theta = jnp.array([1.0, 0.7])
    g = np.asarray(jax.jit(jax.grad(f))(theta))
    ff = jax.jit(f)
    h = 1e-3
    fd = np.array([(ff(theta + e) - ff(theta - e)) / (2 * h) for e in jnp.eye(2) * h])
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(g, fd, rtol=0.05, atol=2e-3)


def _pattern(phases, duty, period=1.0, dt=0.01, duration=20.0, jitter=0.0, seed=0):
    """Hard (T, 6) record: leg k swings from phase_k·P for (1 − duty)·P each cycle."""
    t = np.arange(round(duration / dt)) * dt
    rng = np.random.default_rng(seed)
    sw = np.zeros((t.size, 6))
    for k, ph in enumerate(phases):
        onsets = np.arange(-1, duration / period + 1) * period + ph * period
        onsets = onsets + jitter * rng.standard_normal(onsets.size)
        for o in onsets:
            sw[(t >= o) & (t < o + (1 - duty) * period), k] = 1.0
    return sw


@pytest.mark.parametrize(
    "phases,duty,jitter",
    [
        ((0, 0.5, 0, 0.5, 0, 0.5), 0.6, 0.0),
        ((0, 0.58, 0.13, 0.49, 0.08, 0.66), 0.62, 0.01),
        ((0, 5 / 6, 2 / 3, 0.5, 1 / 3, 1 / 6), 0.85, 0.02),
    ],
)
def test_soft_statistics_match_gait_py(phases, duty, jitter):
    sw = _pattern(phases, duty, period=1.1, jitter=jitter)
    hard = gait.summarize(sw, 0.01, transient=0.0)
    soft = {
        k: float(v)
        for k, v in soft_gait.soft_summary(jnp.asarray(sw), 0.01).items()
        if jnp.ndim(v) == 0
    }
    assert _deviation(soft, hard) < 0.02
    for k in ("frac_3down", "frac_4down", "frac_5down", "tcs"):
        assert abs(soft[k] - hard[k]) < 0.03, k
    assert abs(soft["delay31_s"] - hard["delay31_s"]) < 0.03 * hard["period_s"]
    for a, b, ev in ((2, 1, "stance"), (1, 0, "swing"), (0, 3, "stance")):
        h = gait.coupling_efficacy(sw, 0.01, a, b, sender_event=ev, transient=0.0)
        s = float(soft_gait.coupling_efficacy(jnp.asarray(sw), 0.01, a, b, (0.0, 0.3), ev))
        assert abs(h - s) < 0.06, (a, b, ev, h, s)


def test_duerr_efficacy_ideal_tripod():
    sw = jnp.asarray(_pattern((0, 0.5, 0, 0.5, 0, 0.5), 0.6))
    # Rule 1: L1 never starts a swing while L2 swings → inhibitory efficacy 1.
    assert float(soft_gait.duerr_efficacy(sw, 0.01, 1, 0, (0.0, 0.3), "swing", True)) > 0.99
    # Rule 2: after L2's touchdown, L1 lifts off within 0.1 s every time → excitatory 1.
    assert float(soft_gait.duerr_efficacy(sw, 0.01, 1, 0, (0.0, 0.1), "stance", False)) > 0.95


def test_soft_statistics_on_fly_clip_and_gradients_finite():
    sw, dt = fly.clip_record()
    t0 = round(fly.TRANSIENT / dt)
    hard = gait.summarize(sw[t0:], dt, transient=0.0)
    soft = soft_gait.soft_summary(jnp.asarray(sw[t0:]), dt)
    assert _deviation({k: float(soft[k]) for k in KEYS}, hard) < 0.05
    g = jax.grad(lambda s: soft_gait.soft_summary(s, dt)["phase_L2"])(jnp.asarray(sw[t0:]))
    assert np.all(np.isfinite(np.asarray(g)))


def test_fly_extractor_reproduces_clip_statistics():
    stats = fly.clip_stats()
    for k in ("period_s", "swing_s", "duty"):
        lo, hi = fly.EXPECTED[k]
        assert lo <= stats[k] <= hi, (k, stats[k])
    for k in ("phase_L2", "phase_L3", "phase_R1", "phase_R2", "phase_R3"):
        assert gait.circular_distance(stats[k], fly.EXPECTED[k]) < 0.05, (k, stats[k])
    assert stats["n_steps"] >= 60
    # The extractor on a smooth synthetic step cycle: the tip moves forward (swing) during
    # 30 % of each 90 ms cycle and back during the rest, with zero velocity at the turns.
    t = np.arange(330) / 330.0
    ph = np.mod(t / 0.09, 1.0)
    x = np.where(
        ph < 0.3, 0.5 - 0.5 * np.cos(np.pi * ph / 0.3), 0.5 + 0.5 * np.cos(np.pi * (ph - 0.3) / 0.7)
    )
    sw = fly.extract_swing(np.tile(x[:, None], (1, 6)), 330.0)
    # Sampling and smoothing lengthen a fast forward stroke by about one frame per cycle.
    assert 0.31 <= sw[30:-30].mean() < 0.37  # true forward fraction 0.311


def test_length_and_time_scaling_consistent():
    """The fly's stance speed maps to a model velocity inside the fly fit's bounds."""
    v_model = fly.stance_speed() * 1e-3 / (fly.length_scale() / fly.TIME_SCALE)
    assert 0.5 < v_model < 0.95
    assert 1e-3 < fly.length_scale() < 1e-2


def _toy():
    specs = (fit.ParamSpec("a", "velocity", 0.0, 2.0), fit.ParamSpec("b", "yaw_rate", -1.0, 1.0))
    target = jnp.array([1.3, -0.4])
    return specs, lambda th: jnp.sum(((th - target) / jnp.array([0.1, 0.05])) ** 2), target


@pytest.mark.parametrize("grad", ["ad", "es"])
def test_fit_machinery_bounds_and_early_stopping(grad):
    specs, loss, target = _toy()
    init = fit.random_starts(specs, 8, seed=3)
    cfg = fit.FitConfig(steps=300, lr=0.2, lr_final=0.01, grad=grad, es_pairs=8, patience=30)
    res = fit.fit(loss, specs, init, cfg)
    np.testing.assert_allclose(res.theta, target, atol=0.03)
    assert res.best_theta.shape == (8, 2) and res.history.shape[1] == 8
    assert np.all(res.best_theta[:, 0] >= 0) and np.all(res.best_theta[:, 0] <= 2)
    assert res.steps_run < 300  # early stopping froze every start


def test_checkpoint_resume_gives_identical_result(tmp_path):
    """A fit killed after its step-10 checkpoint resumes there and ends as an uninterrupted one."""
    specs, loss, _ = _toy()
    init = fit.random_starts(specs, 4, seed=1)
    cfg = fit.FitConfig(steps=20, grad="es", checkpoint_every=5, patience=99)
    full = fit.fit(loss, specs, init, cfg)

    def kill(step, _):
        if step == 11:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fit.fit(loss, specs, init, cfg, checkpoint_dir=tmp_path, progress=kill)
    seen = []
    resumed = fit.fit(loss, specs, init, cfg, tmp_path, progress=lambda s, _: seen.append(s))
    assert seen[0] == 10 and resumed.history.shape == (20, 4)
    np.testing.assert_allclose(resumed.best_loss, full.best_loss, rtol=1e-6)
    np.testing.assert_allclose(resumed.best_theta, full.best_theta, rtol=1e-6)
    other = fit.FitConfig(steps=20, grad="es", checkpoint_every=5, patience=99, seed=1)
    fresh = fit.fit(loss, specs, init, other, tmp_path, progress=lambda s, _: seen.append(s))
    assert fresh.history.shape == (20, 4)  # a checkpoint of other settings is not reused


def test_recovery_loss_zero_at_truth_and_informative():
    """The recovery data are reproduced exactly at the truth by the jitted, vmapped loss the fit
    uses, and a 5 % change of any one rule parameter raises the loss (fit_recovery)."""
    from walknet_jax.fit import recovery as fit_recovery

    problem = fit_recovery.recovery_problem(fit_recovery.Shots(n_shots=4))
    truth = np.asarray(problem.truth)
    pts = np.concatenate(
        [truth[None], truth * (1 + 0.05 * np.eye(3)), truth * (1 - 0.05 * np.eye(3))]
    )
    loss = np.asarray(jax.jit(jax.vmap(problem.loss))(jnp.asarray(pts, jnp.float32)))
    assert loss[0] < 1e-8, loss
    assert np.all(loss[1:] > 1e-3), loss  # 4 windows; the fit uses 16


@pytest.mark.slow
def test_parameter_recovery_rule_parameters():
    """Rule-1 gain, rule-2 window start and rule-3 gain recovered within 5 % by the best of 8
    random starts (Adam + autodiff, fit_recovery: 16 relaxed 0.6 s trajectory windows)."""
    from walknet_jax.fit import recovery as fit_recovery

    problem = fit_recovery.recovery_problem()
    init = fit.random_starts(problem.specs, 8, seed=1)
    res = fit.fit(problem.loss, problem.specs, init, problem.settings)
    rel = np.abs(res.theta - np.asarray(problem.truth)) / np.abs(problem.truth)
    assert np.all(rel < 0.05), (res.theta, problem.truth, rel)


def test_cmaes_finds_toy_optimum_inside_bounds():
    """The gradient-free baseline (CMA-ES in the bounded coordinates) finds the toy optimum."""
    from walknet_jax.fit import cma as fit_cma

    specs, loss, target = _toy()
    res = fit_cma.cmaes(loss, specs, [0.2, 0.8], fit_cma.CMAConfig(generations=80, popsize=12))
    np.testing.assert_allclose(res.theta, target, atol=0.01)
    assert res.loss < 0.05 and res.evaluations <= 80 * 12
    assert np.all(np.diff(res.history) <= 0) and res.history_wall_s.shape == res.history.shape
    # A loss that is NaN on half the box: those points rank last, the optimum is still found.
    nan_loss = lambda th: jnp.where(th[0] > 1.8, jnp.nan, loss(th))
    res = fit_cma.cmaes(nan_loss, specs, [0.2, 0.8], fit_cma.CMAConfig(generations=80, seed=1))
    np.testing.assert_allclose(res.theta, target, atol=0.02)


@pytest.mark.slow
def test_fly_fit_hard_controller_meets_clip():
    """CMA-ES on the hard controller's statistics (the fly fit's hard stage, from the preset's
    values): swing-onset phases within 0.05 of the clip's and duty within 0.05 (gait.py)."""
    from walknet_jax.fit import cma as fit_cma
    from walknet_jax.fit import targets as fit_targets

    problem = fit_targets.fly_problem()
    loss = problem.hard_loss
    cfg = fit_cma.CMAConfig(generations=40, popsize=16, sigma0=0.5)
    res = fit_cma.cmaes(loss, problem.specs, problem.init, cfg)
    (hard,), _ = fit_targets.hard_stats(problem, res.theta)
    for k in fit_targets.PHASES:
        assert gait.circular_distance(hard[k], problem.targets[k]) < 0.05, (k, hard[k])
    assert abs(hard["duty"] - problem.targets["duty"]) < 0.05
    lo = np.array([s.lo for s in problem.specs])
    hi = np.array([s.hi for s in problem.specs])
    assert np.all((res.theta >= lo) & (res.theta <= hi))


@pytest.mark.slow
def test_stick_fit_hard_controller_in_duerr_ranges():
    """CMA-ES on the hard, noisy controller's stick statistics (8 noise seeds × 30 s per
    velocity), from the problem's start (``tuned`` with a 2 cm PEP jitter): on 10 noise seeds
    the fit never saw (60 s each) every Dürr-2005 efficacy group lies inside its range."""
    from walknet_jax.fit import cma as fit_cma
    from walknet_jax.fit import targets as fit_targets

    problem = fit_targets.stick_problem()
    names = [s.name for s in problem.specs]
    start = np.asarray(problem.init)
    assert start[names.index("pep_jitter")] == pytest.approx(fit_targets.STICK_START_JITTER)
    cfg = fit_cma.CMAConfig(generations=30, popsize=16, sigma0=0.5)
    res = fit_cma.cmaes(problem.hard_loss, problem.specs, start, cfg)
    held = fit_targets.stick_heldout(problem, res.theta)
    for k, (lo, hi) in fit_targets.DUERR_RANGES.items():
        assert lo <= held[k] <= hi, (k, held[k], (lo, hi), res.theta)
    assert res.theta[names.index("pep_jitter")] > 0.01  # the fit needs the variability


def test_stick_noise_sample_options():
    """``--noise-seeds`` / ``--hard-duration``: disjoint training, validation and held-out
    seeds; the defaults are the documented 8 + 8 seeds; bad values and other targets refused."""
    from walknet_jax import cli
    from walknet_jax.fit import targets as fit_targets

    assert fit_targets.stick_keys(8) == (fit_targets.STICK_KEYS, fit_targets.STICK_VALIDATION_KEYS)
    train, val = fit_targets.stick_keys(64)
    assert len(set(train)) == len(set(val)) == 64
    assert not set(train) & set(val)
    assert not (set(train) | set(val)) & set(fit_targets.STICK_HELDOUT_KEYS)
    with pytest.raises(ValueError, match="noise seeds"):
        fit_targets.stick_keys(0)
    with pytest.raises(ValueError, match="hard duration"):
        fit_targets.stick_problem(hard_duration=5.0)
    with pytest.raises(SystemExit, match="stick only"):
        cli.main(["fit", "--target", "fly", "--noise-seeds", "16", "--out", "/nonexistent"])


def test_stick_heldout_summary_mean_se_and_verdict():
    """``sweeps/research/stick_heldout.py``: mean, standard error and seed SD per Dürr group,
    and the in-range verdict judged on the mean over seeds."""
    import importlib.util
    from pathlib import Path

    from walknet_jax.fit import targets as fit_targets

    path = Path(__file__).resolve().parents[2] / "sweeps" / "research" / "stick_heldout.py"
    spec = importlib.util.spec_from_file_location("stick_heldout", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    per_seed = {k: np.array([lo, hi, lo, hi]) for k, (lo, hi) in fit_targets.DUERR_RANGES.items()}
    per_seed["eff_rule1_ipsi"] = np.array([0.80, 0.82, 0.81, 0.83])  # below 0.84–0.95
    out = mod.summarise(per_seed)
    lo, hi = fit_targets.DUERR_RANGES["eff_rule1_contra"]
    assert out["eff_rule1_contra"]["mean"] == pytest.approx((lo + hi) / 2)
    sd = np.std([lo, hi, lo, hi], ddof=1)
    assert out["eff_rule1_contra"]["sd_per_seed"] == pytest.approx(sd)
    assert out["eff_rule1_contra"]["se"] == pytest.approx(sd / 2)
    assert out["eff_rule1_contra"]["in_range"]
    assert not out["eff_rule1_ipsi"]["in_range"]
