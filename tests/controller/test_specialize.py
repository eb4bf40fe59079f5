"""Static specialisation: sparse channels, sparse motivation network, rule 6 and the
swing reflexes compiled out — the same Records as the dense, fully general controller."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import presets, rollout
from walknet_jax import types as T
from walknet_jax.controller import channels, specialize
from walknet_jax.types import Config

B = 4


def _batch(name="tuned", **changes):
    p = rollout.batch_params(presets.get_preset(name), B)
    p = p.replace(velocity=jnp.linspace(0.1, 0.5, B, dtype=jnp.float32))
    return p.replace(**changes) if changes else p


def _records(params, cfg):
    keys = jax.random.split(jax.random.key(0), B)
    dense = jax.device_get(rollout._rollout_batch(params, cfg, keys))
    fast = jax.device_get(rollout.rollout_batch(params, cfg, keys))
    return dense, fast


def _rule6_on(p):
    return p.replace(rule6=p.rule6.replace(gain=jnp.ones(B)))


def _backward(p):
    return p.replace(velocity=-p.velocity)


def _reflexes_on(p):
    r = p.swing_reflex
    return p.replace(swing_reflex=r.replace(search_gain=jnp.ones(B), levator_gain=jnp.ones(B)))


def _varied_network(p):
    # One configuration's swing/stance self-excitation 10 % weaker: the batch no longer shares
    # its motivation weights, so the per-configuration (gathered) sum runs instead of constants.
    w = p.motivation.weights
    sw = T.N_GLOBAL_UNITS + T.SWING * 6 + np.arange(6)
    st = T.N_GLOBAL_UNITS + T.STANCE * 6 + np.arange(6)
    w = w.at[1, sw, sw].multiply(0.9).at[1, st, st].multiply(0.9)
    return p.replace(motivation=p.motivation.replace(weights=w))


@pytest.mark.parametrize(
    ("preset", "change", "swing_net"),
    [
        ("tuned", None, 1),
        ("seed2013", None, 1),
        ("tuned", _backward, 1),
        ("tuned", _rule6_on, 2),
        ("tuned", _reflexes_on, 1),
    ],
)
@pytest.mark.slow
def test_specialised_records_match_dense(preset, change, swing_net):
    params = _batch(preset)
    params = change(params) if change else params
    cfg = Config(duration=3.0, swing_net=swing_net)
    dense, fast = _records(params, cfg)
    for field in ("swinging", "contact", "foot_x", "foot_z", "x", "y", "stability_margin"):
        np.testing.assert_array_equal(getattr(fast, field), getattr(dense, field), err_msg=field)
    np.testing.assert_allclose(fast.load, dense.load, atol=1e-4)
    # Only the order of the per-receiver sums of the PEP shifts differs (float rounding).
    np.testing.assert_allclose(fast.pep_threshold, dense.pep_threshold, atol=1e-6)


def test_per_configuration_motivation_weights_match_dense_up_to_rounding():
    # Weights that differ across the batch: the gathered per-configuration sum (4 terms per
    # unit) against the dense 34-term product; with weights like 0.9 their roundings differ.
    params = _varied_network(_batch())
    assert specialize.specialize(params, Config()).motivation_weights is None
    dense, fast = _records(params, Config(duration=3.0))
    for field in ("swinging", "contact"):
        np.testing.assert_array_equal(getattr(fast, field), getattr(dense, field), err_msg=field)
    for field in ("foot_x", "foot_z", "x", "y", "stability_margin"):
        np.testing.assert_allclose(getattr(fast, field), getattr(dense, field), atol=1e-6)


def test_specialize_reads_the_params():
    params = _batch()
    cfg = specialize.specialize(params, Config())
    assert len(cfg.rule_edges) == 56  # of 216: the presets' edges, both walking directions
    assert len(cfg.motivation_connections) == 104  # of 34 x 34
    # One network for the whole batch: its weights become constants of the program …
    w = np.asarray(params.motivation.weights)[0]
    assert cfg.motivation_weights == tuple(float(w[t, s]) for t, s in cfg.motivation_connections)
    # … but not where the configurations' networks differ (per-configuration weights).
    varied = params.motivation.weights.at[1, 0, 0].multiply(0.5)
    mixed = specialize.specialize(
        params.replace(motivation=params.motivation.replace(weights=varied)), Config()
    )
    assert mixed.motivation_weights is None and mixed.motivation_connections is not None
    assert cfg.rule6 is False and cfg.swing_reflexes is False
    on = specialize.specialize(_reflexes_on(_rule6_on(params)), Config())
    assert on.rule6 is None and on.swing_reflexes is None  # compiled in


def test_specialize_leaves_traced_params_alone():
    seen = []
    jax.jit(lambda p: seen.append(specialize.specialize(p, Config())) or p.velocity)(_batch())
    assert seen == [Config()]


def test_static_switches_never_drop_what_the_params_turn_on():
    params = _batch()
    with pytest.raises(ValueError, match="rule6"):
        specialize.specialize(_rule6_on(params), Config(rule6=False))
    with pytest.raises(ValueError, match="swing_reflexes"):
        specialize.specialize(_reflexes_on(params), Config(swing_reflexes=False))
    few = channels.edges_for(params.rules)[:-3]
    with pytest.raises(ValueError, match="rule_edges"):
        specialize.specialize(params, Config(rule_edges=few))
    w = params.motivation.weights.at[:, 0, 9].set(0.5)  # a connection the list lacks
    bad = params.replace(motivation=params.motivation.replace(weights=w))
    listed = specialize.specialize(params, Config()).motivation_connections
    with pytest.raises(ValueError, match="motivation_connections"):
        specialize.specialize(bad, Config(motivation_connections=listed))
    values = specialize.specialize(params, Config()).motivation_weights
    other = params.motivation.weights.at[:, 10, 10].multiply(2.0)  # a listed connection changed
    changed = params.replace(motivation=params.motivation.replace(weights=other))
    fixed = Config(motivation_connections=listed, motivation_weights=values)
    with pytest.raises(ValueError, match="motivation_weights"):
        specialize.specialize(changed, fixed)
