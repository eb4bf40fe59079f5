"""Coordination channels on an edge list (seed Sect. 3.2–3.3): one code path for every edge
(``channels.ALL_EDGES``, the unspecialised Config) and for the sub-list ``Config.rule_edges``."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import controller
from walknet_jax import types as T
from walknet_jax.controller import channels, coordination, motivation, specialize
from walknet_jax.types import Config


def test_the_state_of_every_edge_is_the_216_edge_vector(tuned_params):
    state = controller.init_controller(tuned_params, Config())
    assert state.channel.shape == (T.N_RULES * 36,) and state.channel.dtype == jnp.float32
    table = np.asarray(channels.as_table(state.channel, channels.ALL_EDGES))
    np.testing.assert_array_equal(table.reshape(-1), np.asarray(state.channel))
    # Walking forward the forward rules' edges are open (1 − inhibition), every other shut.
    r = tuned_params.rules
    for rule, name in enumerate(channels.MASK_TABLE):
        edges = np.eye(6) if name is None else np.abs(np.asarray(getattr(r, name))) > 0
        want = edges * (1.0 - float(r.channel_inhibition[rule]))
        np.testing.assert_array_equal(table[rule], want.astype(np.float32), err_msg=str(rule))


def test_as_table_places_each_edge_of_a_sub_list(tuned_params):
    edges = channels.edges_for(tuned_params.rules)
    x = jnp.arange(1, len(edges) + 1, dtype=jnp.float32)
    table = np.asarray(channels.as_table(x, edges))
    assert table.shape == (T.N_RULES, 6, 6) and np.count_nonzero(table) == len(edges)
    for i, (r, s, k) in enumerate(edges):
        assert table[r, s, k] == i + 1
    batched = channels.as_table(jnp.stack([x, 2 * x]), edges)
    np.testing.assert_array_equal(np.asarray(batched[1]), 2 * table)


def _step_inputs(params, direction, seed):
    """A mid-walk moment: previous channels, units, swing states, foot positions, loads."""
    rng = np.random.default_rng(seed)
    cfg = Config()
    state = controller.init_controller(params, cfg)
    activation = np.asarray(state.activation).copy()
    leg = T.N_GLOBAL_UNITS + np.arange(6)
    activation[leg + 6 * T.SWING] = rng.uniform(0.0, 1.0, 6)
    if direction < 0:
        activation[[T.FORWARD, T.BACKWARD]] = 0.0, 1.0
        activation[leg + 6 * T.TARGET_FW], activation[leg + 6 * T.TARGET_BW] = 0.0, 1.0
    units = motivation.read_units(jnp.asarray(activation))
    swinging = jnp.asarray(rng.integers(0, 2, 6), jnp.float32)
    time_in_state = jnp.asarray(rng.integers(0, 40, 6), jnp.int32)
    sw = params.swing
    aep, pep = (sw.aep_x_fw, sw.pep_x_fw) if direction > 0 else (sw.aep_x_bw, sw.pep_x_bw)
    foot_x = pep + jnp.asarray(rng.uniform(0.0, 1.0, 6), jnp.float32) * (aep - pep)
    load = jnp.asarray(rng.uniform(0.5, 2.0, 6), jnp.float32)
    return units, (swinging, time_in_state), (foot_x, pep, aep, jnp.float32(direction)), load


@pytest.mark.parametrize("direction", [1.0, -1.0])
@pytest.mark.parametrize("amputated", [False, True])
def test_a_sub_list_computes_what_every_edge_computes(tuned_params, direction, amputated):
    # Every rule on (gain 1, rule 5 and the middle-leg influence included), L2 missing or not:
    # the sparse list gives every listed channel exactly and the shifts and targets up to the
    # order of the per-receiver sums.
    r = tuned_params.rules.replace(gain=jnp.ones(T.N_RULES, jnp.float32))
    mask = jnp.ones(6).at[1].set(0.0) if amputated else jnp.ones(6)
    params = tuned_params.replace(rules=r, leg_mask=mask, velocity=jnp.float32(0.3 * direction))
    sparse_cfg = specialize.specialize(params, Config())
    dense_cfg = Config()
    out = {}
    for name, cfg in (("dense", dense_cfg), ("sparse", sparse_cfg)):
        edges = channels.edges_of(cfg)
        state = controller.init_controller(params, cfg)
        units, leg_state, targets, load = _step_inputs(params, direction, seed=3)
        prepared = controller.prepare(params, cfg)
        step = jax.jit(
            lambda s, u, ls, t, ld, p, cfg=cfg: coordination.coordinate(
                params, cfg, s, u, ls, t, ld, p
            )
        )
        coord = step(state, units, leg_state, targets, load, prepared)
        out[name] = (np.asarray(channels.as_table(coord.channel, edges)), coord)
    (dense_table, dense), (sparse_table, sparse) = out["dense"], out["sparse"]
    listed = np.zeros((T.N_RULES, 6, 6), bool)
    for e in sparse_cfg.rule_edges:
        listed[e] = True
    np.testing.assert_array_equal(sparse_table[listed], dense_table[listed])
    assert np.all(np.clip(dense_table[~listed], 0.0, 1.0) == 0)  # unlisted channels stay shut
    np.testing.assert_allclose(sparse.pep_shift, dense.pep_shift, atol=1e-7)
    np.testing.assert_allclose(sparse.aep_target, dense.aep_target, atol=1e-7)
    assert np.any(np.abs(np.asarray(dense.pep_shift)) > 1e-3)  # the rules act here
