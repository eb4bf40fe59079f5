"""Scenario ``backward``: backward walking with Swing-nets 2 and 3 (seed Sect. 3.1,
4.2), the mirrored backward rules, and the forward → backward switch of the fw/bw units."""

import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import controller, legs, presets
from walknet_jax import types as T
from walknet_jax.controller import channels, rules
from walknet_jax.legs import leg_index as I
from walknet_jax.scenarios import backward

pytestmark = pytest.mark.slow  # the backward scenario's rollouts


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("backward")
    return backward.run(out, quick=True)


def test_backward_rules_mirror_front_and_hind():
    r = presets.get_preset("tuned").rules
    bw = rules.backward_rules(r)
    # Rule 1 (seed: posterior → anterior) now runs from the body's front legs backward.
    r1 = np.asarray(bw.r1_swing_shift)
    for sender, receiver in [("L1", "L2"), ("L2", "L3"), ("R1", "R2"), ("R2", "R3")]:
        assert r1[I(sender), I(receiver)] == pytest.approx(-0.20)
    assert r1[I("L2"), I("L1")] == 0.0
    # Rule 3 ipsilateral edges and rule-4 targeting run hind → front.
    np.testing.assert_array_equal(np.asarray(bw.r3_is_ipsi), legs.IPSI_POST_TO_ANT)
    np.testing.assert_array_equal(np.asarray(bw.r4_weight), legs.IPSI_POST_TO_ANT)
    # Contralateral rule-3 constants follow the segment's role: hind senders get the front's.
    r3 = np.asarray(bw.r3_shift)
    assert r3[I("L3"), I("R3")] == pytest.approx(float(r.r3_shift[I("L1"), I("R1")]))
    # Mirroring twice is the identity; forward selection returns the tables unchanged.
    again = rules.backward_rules(bw)
    for f in rules.EDGE_FIELDS:
        np.testing.assert_array_equal(np.asarray(getattr(again, f)), np.asarray(getattr(r, f)))
    # The controller's edge tables select exactly these: the tables walking forward, the
    # backward rules' walking backward (every edge, channels.ALL_EDGES).
    tables = channels.edge_tables(presets.get_preset("tuned"), channels.ALL_EDGES)
    for d, want in ((1.0, r), (-1.0, bw)):
        d = jnp.float32(d)
        for f in (n for names in rules.RULE_TABLES for n in names):
            got = np.asarray(channels.entries(tables, f, d)).reshape(6, 6)
            np.testing.assert_array_equal(got, np.asarray(getattr(want, f)), err_msg=f)
        got = np.asarray(channels.coactivation(tables, d))
        np.testing.assert_array_equal(got, np.asarray(want.r5_coactivation))


def test_backward_unit_drives_mirrored_channels():
    params = presets.get_preset("tuned", velocity=-0.2)
    ones, zeros = jnp.ones(6), jnp.zeros(6)
    edges = channels.ALL_EDGES
    tables = channels.edge_tables(params, edges)
    drive = channels.channel_inputs(0.0, 1.0, ones, zeros, ones, tables, edges)
    drive = np.asarray(channels.as_table(drive, edges))
    # The backward rules' edges: their tables' non-zeros (rule 5: the diagonal).
    bw = rules.backward_rules(params.rules)
    nonzero = lambda name: np.abs(np.asarray(getattr(bw, name))) > 0
    bw_masks = np.stack([np.eye(6) if n is None else nonzero(n) for n in channels.MASK_TABLE])
    # Only the backward edges, fully driven; the middle-leg channel stays shut (intact legs).
    middle = T.RULE_NAMES.index("middle_leg")
    np.testing.assert_array_equal(drive[:middle], bw_masks[:middle])
    assert np.all(drive[middle] == 0)
    state = controller.init_controller(params, None)
    o = np.asarray(state.activation)
    assert o[T.BACKWARD] == 1.0 and o[T.FORWARD] == 0.0
    np.testing.assert_array_equal(np.asarray(state.aep_target), np.asarray(params.swing.aep_x_bw))


@pytest.mark.parametrize("net", [2, 3])
def test_backward_walking_is_stable(result, net):
    (m,) = [m for m in result.metrics["runs"] if m["swing_net"] == net]
    assert m["velocity_m_s"] == pytest.approx(-0.3)
    assert not m["fell"]
    assert m["speed_m_s"] < 0  # walks backward
    assert m["min_steps"] >= backward.MIN_STEPS  # every leg steps
    assert m["swing_cv_max"] <= backward.SWING_CV_MAX
    # Metachronal wave in the walking direction: front → middle → hind, each posterior leg's
    # swing onset 0.05–0.5 cycle after its anterior neighbour's (forward walking: 0.5–0.95).
    lo, hi = backward.WAVE_PHASE_RANGE
    assert all(lo <= p <= hi for p in m["wave_phase"]), m["wave_phase"]
    # Direction symmetry: backward runs at the forward speed of the same |v| (the tuned body
    # model slows with more legs down, in both directions) and its contralateral legs are no
    # further from anti-phase than in forward walking.
    assert m["speed_ratio"] == pytest.approx(m["forward_speed_ratio"], abs=0.02)
    assert m["contra_deviation_max"] <= m["forward_contra_deviation_max"] + 0.02


def test_swing_net_2_speed_within_15_percent(result):
    (m,) = [m for m in result.metrics["runs"] if m["swing_net"] == 2]
    assert abs(m["speed_ratio"] - 1.0) <= backward.SPEED_TOLERANCE


def test_swing_net_1_cannot_lift_the_leg_walking_backward(result):
    # Seed Sect. 3.1: Swing-net 1 "cannot directly be used for backward walking": its lift is
    # crosstalk from α protraction, absent in a backward swing. Nets 2 and 3 lift either way.
    net1 = result.metrics["swing_net_1"]
    assert max(net1["backward"]["swing_clearance_m"]) < 0.002  # the swinging foot drags
    assert min(net1["forward"]["swing_clearance_m"]) > 0.03
    for m in result.metrics["runs"]:
        assert min(m["swing_clearance_m"]) > 0.03, (m["swing_net"], m["swing_clearance_m"])


def test_reversal_switches_units_and_wave(result):
    rev = result.metrics["reversal"]
    assert rev["units_switched_to_bw"]
    assert rev["wave_reversed"], (rev["forward"]["wave_phase"], rev["backward"]["wave_phase"])
    assert rev["forward"]["speed_m_s"] > 0.1 and rev["backward"]["speed_m_s"] < -0.1
    assert not rev["backward"]["fell"]
    assert (result.figures[0]).exists() and (result.figures[1]).exists()
