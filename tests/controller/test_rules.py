"""Coordination rules 1–4 against hand-computed cases from the seed's pseudocode (Sect. 3.2).

Each rule's (6, 6) sender → receiver shifts are read from the controller's own path
(``coordination.shift_table``: every edge, before channel gating)."""

import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import legs
from walknet_jax import types as T
from walknet_jax.controller import channels, coordination, rules, target_net
from walknet_jax.legs import leg_index as I
from walknet_jax.types import Config

CFG = Config()
RULE1, RULE2, RULE3, RULE5 = (T.RULE_NAMES.index(n) for n in ("rule1", "rule2", "rule3", "rule5"))


def _table(params, rule, swinging, time_in_state, v, foot_x=None, pep_x=None, aep_x=None,
           direction=1.0, rel_load=None):  # fmt: skip
    """(6, 6) shifts of rule index ``rule`` before channel gating, m, at rule velocity ``v``."""
    p = params.replace(
        velocity=jnp.float32(v), rules=params.rules.replace(velocity_scale=jnp.float32(1.0))
    )
    zeros = jnp.zeros(6)
    targets = tuple(zeros if x is None else x for x in (foot_x, pep_x, aep_x)) + (direction,)
    leg_state = (swinging, jnp.broadcast_to(jnp.asarray(time_in_state, jnp.int32), (6,)))
    rel = zeros if rel_load is None else rel_load
    return np.asarray(coordination.shift_table(p, CFG, leg_state, targets, rel)[rule])


def _rule1(params, swinging, time_in_state, v):
    return _table(params, RULE1, swinging, time_in_state, v)


def _rule2(params, swinging, time_in_state):
    return _table(params, RULE2, swinging, time_in_state, 0.1)


def _rule3(params, swinging, foot_x, pep_x, aep_x, v):
    return _table(params, RULE3, swinging, 100, v, foot_x, pep_x, aep_x)


def _rule4_target(params, foot_x, aep_x, pep_x, channel):
    """Rule-4 targets with (6, 6) rule-4 channel outputs ``channel`` (gain 1), walking forward."""
    edges = channels.ALL_EDGES
    gated = jnp.zeros((T.N_RULES, 6, 6)).at[T.RULE_NAMES.index("rule4")].set(channel)
    tables = channels.edge_tables(params, edges)
    return target_net.rule4_target(
        foot_x, aep_x, pep_x, gated.reshape(-1), tables, params.rules, 1.0, edges
    )


def _state(swinging=(), time_in_state=100):
    """Swing states and the timers (control steps since the last onset, clock.py)."""
    sw = np.zeros(6)
    for name in swinging:
        sw[I(name)] = 1.0
    return jnp.asarray(sw), jnp.full(6, time_in_state, jnp.int32)


@pytest.mark.parametrize("v, expected", [(0.1, 0.27), (0.45, 0.125), (0.6, 0.0), (0.3, 0.25)])
def test_delay_1b(seed_params, v, expected):
    assert float(rules.delay_1b(jnp.float32(v), seed_params.rules)) == pytest.approx(
        expected, abs=1e-6
    )


def test_rule1_swing_shift_and_topology(seed_params):
    for sender, receiver in [("L2", "L1"), ("L3", "L2"), ("R2", "R1"), ("R3", "R2")]:
        sw, t = _state([sender])
        shift = np.asarray(_rule1(seed_params, sw, t, 0.1))
        expected = np.zeros((6, 6))
        expected[I(sender), I(receiver)] = -0.20
        np.testing.assert_allclose(shift, expected, atol=1e-7)
    # Front legs send nothing (no anterior receiver).
    sw, t = _state(["L1", "R1"])
    assert np.all(np.asarray(_rule1(seed_params, sw, t, 0.1)) == 0)


def test_rule1_post_swing_delay(seed_params):
    sw = jnp.zeros(6)
    steps = lambda k: jnp.full(6, k, jnp.int32)  # control steps after the stance onset
    # v = 0.1 → delay_1b = 0.27 s: −0.05 at 0.1 s after stance onset, nothing at 0.3 s.
    inside = np.asarray(_rule1(seed_params, sw, steps(10), 0.1))
    outside = np.asarray(_rule1(seed_params, sw, steps(30), 0.1))
    assert inside[I("L2"), I("L1")] == pytest.approx(-0.05, abs=1e-7)
    assert inside[I("R3"), I("R2")] == pytest.approx(-0.05, abs=1e-7)
    assert np.all(outside == 0)
    # v = 0.45 → delay 0.125 s: 0.1 s inside, 0.13 s outside.
    assert np.asarray(_rule1(seed_params, sw, steps(10), 0.45))[1, 0] == pytest.approx(-0.05)
    assert np.asarray(_rule1(seed_params, sw, steps(13), 0.45))[1, 0] == 0
    # v = 0.6 → delay 0: never.
    assert np.all(np.asarray(_rule1(seed_params, sw, steps(0), 0.6)) == 0)


@pytest.mark.parametrize(
    "step, active", [(26, False), (27, True), (30, True), (31, True), (32, False), (33, False)]
)
def test_rule2_window_and_values(seed_params, step, active):
    # 0.27–0.32 s after the sender's stance onset = steps 27 … 31 (clock.py).
    sw, tt = _state([], time_in_state=step)
    shift = np.asarray(_rule2(seed_params, sw, tt))
    expected = np.zeros((6, 6))
    if active:
        for s, k in [("L2", "L1"), ("L3", "L2"), ("R2", "R1"), ("R3", "R2")]:
            expected[I(s), I(k)] = 0.08
        for s, k in [
            ("L1", "R1"),
            ("L2", "R2"),
            ("L3", "R3"),
            ("R1", "L1"),
            ("R2", "L2"),
            ("R3", "L3"),
        ]:
            expected[I(s), I(k)] = 0.02
    np.testing.assert_allclose(shift, expected, atol=1e-7)


def test_rule2_silent_while_sender_swings(seed_params):
    sw, tt = _state(list(legs.LEG_NAMES), time_in_state=30)
    assert np.all(np.asarray(_rule2(seed_params, sw, tt)) == 0)


@pytest.mark.parametrize("v", [0.2, 0.5])
def test_rule3_thresholds(seed_params, v):
    length = jnp.full(6, 0.3)
    ipsi, contra = rules.rule3_thresholds(jnp.float32(v), length, seed_params.rules)
    np.testing.assert_allclose(ipsi, 0.3 / (1 + np.exp(-15 * (v - 0.37))), rtol=1e-5)
    np.testing.assert_allclose(contra, 0.3 * (0.5 + 0.5 * v), rtol=1e-5)
    # Hand values: v = 0.2 → 0.0217 / 0.18 m; v = 0.5 → 0.2626 / 0.225 m.
    hand = {0.2: (0.02173, 0.18), 0.5: (0.26262, 0.225)}[v]
    assert float(ipsi[0]) == pytest.approx(hand[0], abs=2e-4)
    assert float(contra[0]) == pytest.approx(hand[1], abs=1e-6)


def _rule3_at(params, v, offset_from_thr, kind, placement=0.0):
    r = params.rules.replace(r3_window_placement=jnp.float32(placement))
    sw = params.swing
    length = jnp.abs(sw.aep_x_fw - sw.pep_x_fw)
    ipsi, contra = rules.rule3_thresholds(jnp.float32(v), length, r)
    thr = ipsi if kind == "ipsi" else contra
    foot_x = sw.pep_x_fw + thr + offset_from_thr
    return _rule3(params.replace(rules=r), jnp.zeros(6), foot_x, sw.pep_x_fw, sw.aep_x_fw, v)


@pytest.mark.parametrize("v", [0.2, 0.5])
def test_rule3_window_placement(seed_params, v):
    # Placement 0: window [thr − 0.03, thr]; placement 1: [thr, thr + 0.03].
    inside0 = _rule3_at(seed_params, v, -0.01, "ipsi", 0.0)
    outside0 = _rule3_at(seed_params, v, +0.01, "ipsi", 0.0)
    inside1 = _rule3_at(seed_params, v, +0.01, "ipsi", 1.0)
    assert inside0[I("L1"), I("L2")] == pytest.approx(0.125)
    assert outside0[I("L1"), I("L2")] == 0.0
    assert inside1[I("L1"), I("L2")] == pytest.approx(0.125)
    assert _rule3_at(seed_params, v, -0.04, "ipsi", 0.0)[I("L1"), I("L2")] == 0.0


def test_rule3_displacements_and_topology(seed_params):
    ipsi = _rule3_at(seed_params, 0.5, -0.01, "ipsi")
    expected_ipsi = {("L1", "L2"), ("L2", "L3"), ("R1", "R2"), ("R2", "R3")}
    for s in range(6):
        for k in range(6):
            if (legs.LEG_NAMES[s], legs.LEG_NAMES[k]) in expected_ipsi:
                assert ipsi[s, k] == pytest.approx(0.125)
            elif legs.IPSI_ANT_TO_POST[s, k] or legs.IPSI_POST_TO_ANT[s, k]:
                assert ipsi[s, k] == 0.0
    contra = _rule3_at(seed_params, 0.5, -0.01, "contra")
    for s, k, d in [
        ("L1", "R1", 0.03),
        ("R1", "L1", 0.03),
        ("L2", "R2", 0.0),
        ("R2", "L2", 0.0),
        ("L3", "R3", 0.01),
        ("R3", "L3", 0.01),
    ]:
        assert contra[I(s), I(k)] == pytest.approx(d)
    # Rule 3 needs the sender in stance.
    sw = seed_params.swing
    v = jnp.float32(0.5)
    thr = rules.rule3_thresholds(v, jnp.abs(sw.aep_x_fw - sw.pep_x_fw), seed_params.rules)[0]
    swinging = _rule3(
        seed_params, jnp.ones(6), sw.pep_x_fw + thr - 0.01, sw.pep_x_fw, sw.aep_x_fw, v
    )
    assert np.all(np.asarray(swinging) == 0)


def test_contralateral_rule3_off_above_its_speed_limit(seed_params):
    # tuned_coupled: contralateral rule 3 only up to 0.3 m/s (neuroWalknet's 3c); ipsi stays.
    limited = seed_params.replace(
        rules=seed_params.rules.replace(r3_contra_max_speed=jnp.float32(0.3))
    )
    for v, on in [(0.2, True), (0.3, True), (0.5, False)]:
        contra = _rule3_at(limited, v, -0.01, "contra")
        assert contra[I("L1"), I("R1")] == pytest.approx(0.03 if on else 0.0)
        assert contra[I("R3"), I("L3")] == pytest.approx(0.01 if on else 0.0)
        unlimited = _rule3_at(seed_params, v, -0.01, "contra")
        assert unlimited[I("L1"), I("R1")] == pytest.approx(0.03)
        ipsi = _rule3_at(limited, v, -0.01, "ipsi")
        assert ipsi[I("L1"), I("L2")] == pytest.approx(0.125)


def test_rule_topologies(seed_params):
    r = seed_params.rules
    np.testing.assert_array_equal(np.asarray(r.r1_swing_shift) != 0, legs.IPSI_POST_TO_ANT > 0)
    np.testing.assert_array_equal(
        np.asarray(r.r2_shift) != 0, (legs.IPSI_POST_TO_ANT + legs.CONTRA) > 0
    )
    expected3 = (legs.IPSI_ANT_TO_POST + legs.CONTRA * (legs.SEGMENT != 1)[:, None]) > 0
    np.testing.assert_array_equal(np.asarray(r.r3_shift) != 0, expected3)
    np.testing.assert_array_equal(np.asarray(r.r4_weight) != 0, legs.IPSI_ANT_TO_POST > 0)


def test_rule4_target(seed_params):
    sw = seed_params.swing
    aep, pep = sw.aep_x_fw, sw.pep_x_fw
    mid = 0.5 * (aep + pep)
    channel = jnp.ones((6, 6))
    # Senders at mid-stance → every receiver aims at its default AEP.
    np.testing.assert_allclose(_rule4_target(seed_params, mid, aep, pep, channel), aep, atol=1e-6)
    # L1 2 cm ahead of its mid-stance → L2's target 2 cm ahead; L3 follows L2 (still mid).
    foot = mid.at[I("L1")].add(0.02)
    target = np.asarray(_rule4_target(seed_params, foot, aep, pep, channel))
    assert target[I("L2")] == pytest.approx(float(aep[I("L2")]) + 0.02, abs=1e-6)
    assert target[I("L1")] == pytest.approx(float(aep[I("L1")]), abs=1e-6)  # front: default
    assert target[I("L3")] == pytest.approx(float(aep[I("L3")]), abs=1e-6)
    # Large offsets are clipped to r4_max_offset; a closed channel gives the default AEP.
    far = mid.at[I("R1")].add(0.2)
    assert np.asarray(_rule4_target(seed_params, far, aep, pep, channel))[I("R2")] == pytest.approx(
        float(aep[I("R2")]) + 0.05, abs=1e-6
    )
    closed = _rule4_target(seed_params, far, aep, pep, jnp.zeros((6, 6)))
    np.testing.assert_allclose(closed, aep, atol=1e-6)


def test_rule5_load_shifts_own_pep_back_and_coactivates(seed_params):
    from walknet_jax.controller import pep

    r = seed_params.rules
    mask = jnp.ones(6)
    even = jnp.full(6, pep.NOMINAL_WEIGHT / 6)
    np.testing.assert_allclose(pep.relative_load(even, mask), 0.0, atol=1e-6)
    loaded = even.at[I("L2")].set(2 * pep.NOMINAL_WEIGHT / 6)
    rel = pep.relative_load(loaded, mask)
    assert float(rel[I("L2")]) > 0.5
    signal = pep.load_signal(rel, r)
    shift = np.asarray(_table(seed_params, RULE5, jnp.zeros(6), 100, 0.1, rel_load=rel))
    # Only the diagonal: the leg's own PEP; more load → shift to the rear (negative).
    assert np.all(shift[~np.eye(6, dtype=bool)] == 0)
    assert shift[I("L2"), I("L2")] < 0
    # Coactivation: a neighbour's supra-threshold load raises the local signal of L1, L3, R2.
    for k in ("L1", "L3", "R2"):
        assert float(signal[I(k)]) > float(rel[I(k)])
    assert float(signal[I("R1")]) == pytest.approx(float(rel[I("R1")]))
    # No load effect during swing.
    assert np.all(np.asarray(_table(seed_params, RULE5, jnp.ones(6), 100, 0.1, rel_load=rel)) == 0)


def test_pep_threshold_clips_to_minimum_step_and_workspace(seed_params):
    from walknet_jax.controller import pep

    sw, r = seed_params.swing, seed_params.rules
    big_forward = pep.pep_threshold(sw.pep_x_fw, sw.aep_x_fw, jnp.full(6, 1.0), 1.0, r)
    np.testing.assert_allclose(big_forward, sw.aep_x_fw - r.pep_min_length, atol=1e-6)
    big_back = pep.pep_threshold(sw.pep_x_fw, sw.aep_x_fw, jnp.full(6, -1.0), 1.0, r)
    np.testing.assert_allclose(big_back, sw.pep_x_fw - r.pep_max_backshift, atol=1e-6)
    # Backward walking mirrors the direction: a positive shift moves the threshold backward.
    bw = pep.pep_threshold(sw.pep_x_bw, sw.aep_x_bw, jnp.full(6, 0.05), -1.0, r)
    np.testing.assert_allclose(bw, sw.pep_x_bw - 0.05, atol=1e-6)
