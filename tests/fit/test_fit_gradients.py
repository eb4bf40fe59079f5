"""Derivatives of the hard controller (DESIGN §7): straight-through gates, the straight-through
rollout, its event derivatives against known answers, and the mixed first/zeroth-order
estimator."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import fit, presets, rollout
from walknet_jax.controller import gates
from walknet_jax.fit import soft_gait
from walknet_jax.fit import straight as fit_straight
from walknet_jax.types import Config

pytestmark = pytest.mark.slow  # straight-through and estimator compiles (about 1.5 min)

STE = Config(soft=True, straight_through=True, tau_soft=0.7)


def test_gates_straight_through_values_and_event_derivative():
    """Forward values are the hard steps; summed over the samples of a linear crossing, the
    ramp's derivative is 1 / (change per step); ``crossing`` interpolates between samples."""
    x = jnp.linspace(-0.05, 0.05, 41)
    np.testing.assert_array_equal(gates.above(x, STE, 0.01), gates.above(x, Config(), 0.01))
    lo, hi = jnp.float32(-0.02), jnp.float32(0.02)
    np.testing.assert_array_equal(gates.window(x, lo, hi, STE), gates.window(x, lo, hi, Config()))
    step = 0.007  # a foot moving 0.7 m/s for 10 ms, the ramp's width at tau 0.7, scale 0.01
    track = lambda a: jnp.sum(gates.above(a + step * jnp.arange(-20, 20), STE, 0.01))
    assert float(jax.grad(track)(0.0021)) == pytest.approx(1 / step, rel=1e-5)
    g = jax.grad(lambda x, xp: gates.crossing(x, xp, STE), argnums=(0, 1))(3.0, -1.0)
    np.testing.assert_allclose(g, (1 / 16, 3 / 16), rtol=1e-6)  # d[x / (x − x_prev)]
    assert float(gates.crossing(3.0, -1.0, STE)) == 1.0
    assert float(jax.grad(lambda x: gates.crossing(x, 2.0, STE))(3.0)) == 0.0  # no crossing


@pytest.fixture(scope="module")
def tuned():
    return presets.get_preset("tuned", 0.7)


def test_straight_rollout_is_the_hard_rollout(tuned):
    """The straight-through rollout's forward pass is ``rollout.simulate``'s, sample for sample."""
    cfg = Config(duration=8.0)
    key = jax.random.key(3)
    hard = jax.jit(lambda p: rollout.simulate(p, cfg, key)[1].swinging)(tuned)
    ste = jax.jit(
        lambda p: fit_straight.simulate(p, fit_straight.straight_config(), key, 2.0, 6.0).swinging
    )(tuned)
    np.testing.assert_array_equal(np.asarray(ste), np.asarray(hard)[200:])


def _isolated(p, jitter):
    """``p`` with every coordination rule off (each leg steps alone) and a PEP jitter, m."""
    return p.replace(rules=p.rules.replace(gain=0.0 * p.rules.gain, pep_jitter=jnp.float32(jitter)))


def test_jitter_drawn_per_touchdown_and_reparameterised(tuned):
    """Each touchdown of leg k draws σ·z[k, n] from the seed's table; d offset / dσ = z."""
    p = _isolated(tuned, 0.01)
    cfg = fit_straight.straight_config()

    def run(sigma):
        q = p.replace(rules=p.rules.replace(pep_jitter=sigma))
        c = fit_straight.init_carry(q, cfg, jax.random.key(5))

        def step(c, _):
            c = fit_straight.straight_step(q, cfg, c)
            return c, (c.ctrl.pep_offset, c.count)

        return jax.lax.scan(step, c, None, length=400)

    (last, (off, count)), (_, (d_off, _)) = jax.jvp(run, (jnp.float32(0.01),), (1.0,))
    off, count, d_off = np.asarray(off), np.asarray(count), np.asarray(d_off)
    noise = np.asarray(last.noise)
    assert count[-1].min() >= 2  # every leg touched down at least twice
    for k in range(6):
        n = count[:, k]
        held = n > 0
        z = noise[k, n[held] - 1]
        np.testing.assert_allclose(off[held, k], 0.01 * z, rtol=1e-6)
        np.testing.assert_allclose(d_off[held, k], z, rtol=1e-5)
        assert np.all(off[~held, k] == 0.0)


def _liftoff_rollout(p):
    """Rollout of isolated legs with a 1 cm jitter and a constant body speed: θ (6,) shifts each
    leg's PEP, m; observes each leg's mean foot x at lift-off over a 6 s window after 1 s (the
    first stances, which carry no jitter, end in the warm-up)."""
    from walknet_jax.fit import grad_estimators as ge

    p = _isolated(p, 0.01)
    p = p.replace(stance=p.stance.replace(leg_speed_coupling=jnp.float32(0.0)))

    def observe(sw_and_x):
        sw, fx = sw_and_x
        on = soft_gait.onset_density(sw)
        return jnp.sum(on * fx, axis=0) / jnp.sum(on, axis=0)

    def params_of(theta):
        return p.replace(swing=p.swing.replace(pep_x_fw=p.swing.pep_x_fw + theta))

    return ge.Rollout(params_of=params_of, observe=observe, warmup=1.0, window=6.0, foot_x=True)


@pytest.fixture(scope="module")
def liftoff_estimates(tuned):
    """Per-seed samples (64, 6, 6) of d E[lift-off x_k] / d PEP_j: central differences with
    common random numbers (3 mm) and the ES estimate (one direction per seed)."""
    from walknet_jax.fit import grad_estimators as ge

    rollout = _liftoff_rollout(tuned)
    keys = jax.random.split(jax.random.key(0), 64)
    theta, scale = jnp.zeros(6), jnp.full(6, 0.003)
    fd = ge.samples(ge.Estimator("fd"), rollout, theta, keys, scale)
    es = ge.samples(ge.Estimator("es"), rollout, theta, keys, scale)
    return np.asarray(fd), np.asarray(es)


def test_smoothed_gradient_unbiased_known_answer(liftoff_estimates):
    """A leg lifts off where its foot meets its threshold PEP + σz (plus the distance the body
    moves, at constant speed, while the swing unit wins): the expected lift-off x of each
    uncoupled leg moves one for one with its own PEP and not with the others', so
    d E[lift-off x] / d PEP = I. Central differences and the ES estimate of the smoothed
    statistic both find it: every entry within 4 standard errors of I over 64 seeds."""
    for est in liftoff_estimates:
        mean, se = est.mean(0), est.std(0, ddof=1) / np.sqrt(est.shape[0])
        err = np.abs(mean - np.eye(6))
        assert np.all(err < 4 * se + 0.02), (mean.round(3), se.round(3))
    fd = liftoff_estimates[0]
    assert np.all(np.abs(np.diag(fd.mean(0)) - 1.0) < 0.1)  # the reference is tight


def _biased_quadratic():
    """A quadratic loss whose autodiff gradient is wrong: scaled by 0.3 and rotated."""
    target = jnp.array([1.2, -0.3, 0.5])
    scale = jnp.array([0.1, 0.05, 0.2])

    @jax.custom_jvp
    def loss(th):
        return jnp.sum(((th - target) / scale) ** 2)

    @loss.defjvp
    def _(primals, tangents):
        (th,), (dth,) = primals, tangents
        g = 2 * (th - target) / scale**2
        return loss(th), 0.3 * jnp.dot(jnp.roll(g, 1), dth)

    specs = tuple(fit.ParamSpec(n, "velocity", -2.0, 2.0) for n in "abc")
    return specs, loss, target


def test_mixed_estimator_unbiased_with_a_wrong_first_order_gradient():
    """``grad='mix'`` uses the autodiff gradient only as a control variate: averaged over
    many draws it is the ES-smoothed gradient (for a quadratic, the true gradient) even where
    the autodiff gradient is wrong, and a fit with it still finds the optimum."""
    specs, loss, target = _biased_quadratic()
    u = fit.to_unconstrained(specs, jnp.array([[0.2, 0.4, -0.6]]))
    loss_u = lambda v: loss(fit.to_physical(specs, v))
    true = np.asarray(jax.grad(lambda v: jnp.sum(((fit.to_physical(specs, v) - target)
                                                 / jnp.array([0.1, 0.05, 0.2])) ** 2))(u[0]))  # fmt: skip
    est = jax.jit(lambda k: fit.mixed_gradient(loss_u, u[0], k, 0.01, 4)[1])
    grads = np.asarray([est(jax.random.key(k)) for k in range(400)])
    se = grads.std(0) / np.sqrt(len(grads))
    assert np.all(np.abs(grads.mean(0) - true) < 4 * se + 1e-3 * np.abs(true)), (
        grads.mean(0),
        true,
    )
    res = fit.fit(loss, specs, fit.random_starts(specs, 4, seed=2),
                  fit.FitConfig(steps=400, lr=0.1, lr_final=0.01, grad="mix", es_pairs=4,
                                es_sigma=0.05, es_sigma_final=0.01, patience=60))  # fmt: skip
    np.testing.assert_allclose(res.theta, target, atol=0.02)


def test_wall_budget_stops_fit_and_cma():
    """``wall_budget`` ends a fit and a CMA-ES run early (counted after the first iteration)."""
    from walknet_jax.fit import cma as fit_cma

    specs, loss, _ = _biased_quadratic()
    cfg = fit.FitConfig(steps=10_000, grad="es", patience=10_000, wall_budget=0.5)
    res = fit.fit(loss, specs, fit.random_starts(specs, 2, seed=0), cfg)
    assert res.steps_run < 10_000 and res.history.shape[0] == res.steps_run
    assert res.history_wall_s[-1] - res.history_wall_s[0] >= 0.5
    rugged = lambda th: jnp.sum(jnp.sin(3e3 * th))  # tol_sigma 0: only the budget stops it
    r = fit_cma.cmaes(
        rugged, specs, [0.0, 0.0, 0.0], fit_cma.CMAConfig(10_000, wall_budget=0.5, tol_sigma=0.0)
    )
    assert len(r.history) < 10_000 and r.history_wall_s[-1] - r.history_wall_s[0] >= 0.5


def test_straight_fly_loss_is_the_hard_loss():
    """The fly race differentiates today's hard fly loss itself: same value at the preset."""
    from walknet_jax.fit import race as fit_race
    from walknet_jax.fit import targets as fit_targets

    problem = fit_targets.fly_problem()
    theta = jnp.asarray(problem.init, jnp.float32)
    args = (problem.base, problem.specs, problem.targets, fit_targets.FLY_SCALES)
    hard = float(jax.jit(problem.hard_loss)(theta))
    assert float(jax.jit(fit_race.fly_straight_loss(*args))(theta)) == pytest.approx(hard, rel=1e-6)
