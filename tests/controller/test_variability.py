"""Step-to-step variability: the PEP jitter (``RuleParams.pep_jitter``, ``pep.jitter``).

Insects obey their coupling rules in most but not all steps (Dürr 2005); a deterministic Walknet
obeys rule 1 ipsilaterally in every step. The jitter scatters each leg's lift-off threshold from
stance to stance; σ = 0 (every preset) must leave the deterministic controller unchanged.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import presets, rollout
from walknet_jax.controller import pep, specialize
from walknet_jax.fit import targets as fit_targets
from walknet_jax.types import Config

pytestmark = pytest.mark.slow  # long noisy rollouts


def _with_jitter(params, sigma):
    return params.replace(rules=params.rules.replace(pep_jitter=jnp.float32(sigma)))


def test_jitter_draws_only_at_touchdown_with_the_given_spread():
    key, sigma = jax.random.PRNGKey(3), 0.02
    was = jnp.array([1.0, 1.0, 0.0, 0.0, 1.0, 0.0])
    now = jnp.array([0.0, 1.0, 0.0, 1.0, 0.0, 0.0])  # legs 0 and 4 touch down
    offset = jnp.full(6, 0.5)
    new_key, new = pep.jitter(key, offset, jnp.float32(sigma), was, now)
    assert not np.array_equal(np.asarray(new_key), np.asarray(key))
    np.testing.assert_array_equal(np.asarray(new)[[1, 2, 3, 5]], 0.5)  # held through stance
    assert np.all(np.asarray(new)[[0, 4]] != 0.5)
    # Over many touchdowns the offsets are N(0, σ²).
    draws = jax.vmap(lambda k: pep.jitter(k, jnp.zeros(6), jnp.float32(sigma), was, now)[1])(
        jax.random.split(key, 4000)
    )
    fresh = np.asarray(draws)[:, [0, 4]].ravel()
    assert abs(fresh.mean()) < 3 * sigma / np.sqrt(fresh.size)
    assert fresh.std() == pytest.approx(sigma, rel=0.05)


@pytest.fixture(scope="module")
def records():
    """Batch of 4 at 0.3 m/s, 10 s: σ 0 / 0 (other key) / 0.02 / 0.02 (other key)."""
    base = presets.get_preset("tuned", velocity=0.3)
    sig = jnp.array([0.0, 0.0, 0.02, 0.02], jnp.float32)
    p = rollout.batch_params(base, 4)
    p = p.replace(rules=p.rules.replace(pep_jitter=sig))
    keys = jnp.stack([jax.random.key(k) for k in (0, 1, 0, 1)])
    return jax.device_get(rollout.rollout_batch(p, Config(duration=10.0), keys))


def test_zero_jitter_is_the_deterministic_controller(records):
    # σ = 0: the key does not matter and the compiled-out path gives the same record.
    np.testing.assert_array_equal(records.swinging[0], records.swinging[1])
    np.testing.assert_array_equal(records.foot_x[0], records.foot_x[1])
    base = presets.get_preset("tuned", velocity=0.3)
    cfg = Config(duration=10.0, pep_jitter=True)  # jitter computed, with σ = 0
    rec = jax.device_get(rollout.rollout(base, cfg, jax.random.key(5)))
    np.testing.assert_array_equal(rec.swinging, records.swinging[0])
    # Same steps; positions to float32 rounding (one run vs a batch of 4 compile differently).
    np.testing.assert_allclose(rec.foot_x, records.foot_x[0], atol=1e-5)


def test_jitter_scatters_lift_off_and_depends_on_the_key(records):
    assert not np.array_equal(records.swinging[2], records.swinging[3])
    assert not np.array_equal(records.swinging[0], records.swinging[2])
    # Lift-off threshold of each leg over its steps after a 3 s transient: the jitter spreads
    # it (a deterministic periodic walk repeats it to within the rules' own variation).
    i0 = 300
    spread = []
    for run in (0, 2):
        sw, thr = records.swinging[run][i0:], records.pep_threshold[run][i0:]
        lift = np.diff(sw, axis=0) > 0.5
        spread.append([np.std(thr[1:][lift[:, k], k]) for k in range(6)])
    assert np.median(spread[1]) > 0.008 and np.median(spread[1]) > 3 * np.median(spread[0])


def test_specialize_refuses_to_compile_out_a_jitter_the_params_use():
    p = _with_jitter(presets.get_preset("tuned"), 0.01)
    assert specialize.specialize(p, Config()).pep_jitter is None  # kept in
    assert specialize.specialize(presets.get_preset("tuned"), Config()).pep_jitter is False
    with pytest.raises(ValueError, match="pep_jitter"):
        specialize.check(p, Config(pep_jitter=False))


def test_jitter_lets_rule_1_fail_sometimes_as_in_insects():
    # Dürr-2005 efficacy of rule 1 on ipsilateral pairs (fit_targets.duerr_groups): exactly 1
    # for the deterministic walker (the anterior leg never lifts while its posterior neighbour
    # swings), below 1 with jitter (insects: 0.84-0.95); contralaterally as well (0.29-0.65).
    problem = fit_targets.stick_problem()
    jitter = [s.name for s in problem.specs].index("pep_jitter")
    theta = jnp.asarray(problem.init, jnp.float32).at[jitter].set(0.0)  # tuned, deterministic
    stats = jax.jit(lambda th: fit_targets.stick_hard_stats(th, problem.base, keys=(0,)))
    det = stats(theta)
    noisy = stats(theta.at[jitter].set(0.05))
    assert float(det["eff_rule1_ipsi"]) == pytest.approx(1.0, abs=1e-6)
    assert float(det["eff_rule1_contra"]) == pytest.approx(1.0, abs=1e-6)
    assert float(noisy["eff_rule1_ipsi"]) < 0.99
    assert float(noisy["eff_rule1_contra"]) < 0.8
