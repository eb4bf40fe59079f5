"""Gait metrics on analytically built swing records (ideal tripod, tetrapod, wave, degenerate)."""

import json

import numpy as np
import pandas as pd
import pytest

from walknet_jax.analysis import gait

DT = 0.01
REQUIRED = [
    "period_s",
    "swing_s",
    "stance_s",
    "duty",
    "delay31_s",
    "delay32_s",
    "delay21_s",
    "phase_L2",
    "phase_L3",
    "phase_R1",
    "phase_R2",
    "phase_R3",
    "tcs",
    "frac_3down",
    "frac_4down",
    "frac_5down",
    "speed_mps",
    "fell",
    "diverged",
]


def ideal(phases, period_n, swing_n, t_n=3000):
    """(t_n, 6) record: leg k swings for swing_n samples from every sample i with
    (i − phase_k·period_n) mod period_n == 0 (swing onset phase relative to L1)."""
    i = np.arange(t_n)[:, None]
    off = np.round(np.asarray(phases) * period_n).astype(int)[None, :]
    return (np.mod(i - off, period_n) < swing_n).astype(np.int8)


TRIPOD = ideal(gait.TRIPOD_PATTERN, 100, 50)  # period 1 s, duty 0.5
WAVE = ideal(gait.WAVE_PATTERN, 120, 20)  # period 1.2 s, duty 5/6
TETRAPOD = ideal(gait.TETRAPOD_PATTERNS[0], 90, 30)  # period 0.9 s, duty 2/3


def test_onsets_exact_to_one_sample():
    sw = np.zeros((50, 6), np.int8)
    sw[7:12, 0] = 1
    sw[30:41, 0] = 1
    sw[0:5, 1] = 1  # starts in swing: no onset at 0, stance onset at 5
    on, off = gait.swing_onsets(sw, DT), gait.stance_onsets(sw, DT)
    np.testing.assert_allclose(on[0], [0.07, 0.30])
    np.testing.assert_allclose(off[0], [0.12, 0.41])
    assert on[1].size == 0 and off[1].tolist() == [0.05]
    assert all(o.size == 0 for o in on[2:])
    first = gait.swing_onsets(TRIPOD, DT)
    np.testing.assert_allclose(first[1][:2], [0.5, 1.5], atol=DT / 2)
    np.testing.assert_allclose(first[0][:2], [1.0, 2.0], atol=DT / 2)


def test_ideal_tripod():
    s = gait.summarize(TRIPOD, DT)
    assert s["period_s"] == pytest.approx(1.0)
    assert s["swing_s"] == pytest.approx(0.5) and s["stance_s"] == pytest.approx(0.5)
    assert s["duty"] == pytest.approx(0.5)
    assert s["delay31_s"] == pytest.approx(1.0)  # strictly next front onset: one period
    assert s["delay32_s"] == pytest.approx(0.5) and s["delay21_s"] == pytest.approx(0.5)
    for k, name in enumerate(gait.LEG_NAMES[1:], 1):
        assert gait.circular_distance(s[f"phase_{name}"], gait.TRIPOD_PATTERN[k]) < 1e-9
        assert s[f"phase_R_{name}"] == pytest.approx(1.0)
    assert s["tcs"] == pytest.approx(1.0)
    assert s["frac_3down"] == 1.0 and s["frac_4down"] == 0.0 and s["frac_5down"] == 0.0
    assert s["gait_class"] == "tripod" and s["gait_class_delay"] == "tripod"
    assert s["tripod_distance"] == pytest.approx(0.0, abs=1e-9)
    assert s["tetrapod_distance"] > 0.1


def test_ideal_wave():
    s = gait.summarize(WAVE, DT)
    assert s["period_s"] == pytest.approx(1.2) and s["swing_s"] == pytest.approx(0.2)
    assert s["duty"] == pytest.approx(5 / 6)
    assert s["delay31_s"] == pytest.approx(0.4)  # two ipsilateral steps of one swing each
    assert s["delay32_s"] == pytest.approx(0.2) and s["delay21_s"] == pytest.approx(0.2)
    assert s["frac_5down"] == 1.0 and s["frac_6down"] == 0.0
    assert s["tcs"] < 0.5
    assert s["gait_class"] == "wave" and s["gait_class_delay"] == "wave"
    assert s["wave_distance"] == pytest.approx(0.0, abs=1e-9)
    assert s["phase_R1"] == pytest.approx(0.5)


def test_ideal_tetrapod():
    s = gait.summarize(TETRAPOD, DT)
    assert s["period_s"] == pytest.approx(0.9) and s["duty"] == pytest.approx(2 / 3)
    assert s["delay31_s"] == pytest.approx(0.6)
    assert s["frac_4down"] == 1.0 and s["frac_5down"] == 0.0
    assert s["gait_class"] == "tetrapod" and s["gait_class_delay"] == "tetrapod"
    assert s["tetrapod_distance"] == pytest.approx(0.0, abs=1e-9)
    assert s["tcs"] < 0.5
    np.testing.assert_allclose(gait.legs_down_histogram(TETRAPOD, DT)[4], 1.0)


def test_per_leg_functions_and_transient():
    per = gait.step_periods(TRIPOD, DT, transient=0.0)
    assert len(per) == 6 and all(np.allclose(p, 1.0) for p in per)
    assert per[0].size == 28  # onsets at 1..29 s → 28 complete cycles
    assert gait.step_periods(TRIPOD, DT)[0].size == 19  # lift-offs ≥ 10 s only
    slow = ideal(gait.TRIPOD_PATTERN, 200, 100, 1000)
    fast = ideal(gait.TRIPOD_PATTERN, 50, 25, 2000)
    both = np.concatenate([slow, fast])  # 10 s of 2 s period, then 20 s of 0.5 s period
    assert gait.summarize(both, DT)["period_s"] == pytest.approx(0.5)
    np.testing.assert_allclose(np.concatenate(gait.duty_factors(TRIPOD, DT)), 0.5)


def test_delay_helpers():
    d = gait.delays(WAVE, DT, "L3", "L1")
    np.testing.assert_allclose(d, 0.4)
    pooled = gait.pooled_delays(WAVE, DT, "31")
    assert pooled.size == 2 * d.size
    np.testing.assert_allclose(gait.pooled_delays(WAVE, DT, "31", chain=True), 0.4)
    np.testing.assert_allclose(gait.delays(TRIPOD, DT, 2, 0, via=[1]), 1.0)
    np.testing.assert_allclose(gait.pooled_delays(WAVE, DT, "32", chain=True), 0.2)


def test_chained_delay31_is_robust_for_a_jittered_tripod():
    sw = TRIPOD.copy()
    sw[:, 0] = np.roll(sw[:, 0], -2)  # L1 lifts 20 ms before L3: direct delay 3-1 ≈ 0.98 s
    sw[:, 3] = np.roll(sw[:, 3], 2)  # R1 lifts 20 ms after R3: direct delay 3-1 ≈ 0.02 s
    direct = gait.pooled_delays(sw, DT, "31")
    assert set(np.round(direct, 2)) == {0.02, 0.98}
    s = gait.summarize(sw, DT)
    assert s["delay31_chain_s"] == pytest.approx(1.0, abs=0.03)


def test_all_stance_and_degenerate_records_return_nan():
    for sw in (np.zeros((3000, 6)), np.zeros((0, 6)), np.zeros((5, 6)), np.ones((3000, 6))):
        s = gait.summarize(sw, DT)
        for k in ("period_s", "swing_s", "duty", "delay31_s", "phase_L2", "tcs"):
            assert np.isnan(s[k]), k
    s = gait.summarize(np.zeros((3000, 6)), DT)
    assert s["frac_3down"] == s["frac_5down"] == 1.0 and s["gait_class"] == "standing"
    assert s["n_steps"] == 0 and s["fell"] is False and s["diverged"] is False
    s = gait.summarize(np.zeros((500, 6)), DT)  # shorter than the transient
    assert np.isnan(s["frac_3down"]) and s["gait_class"] == "undefined"
    json.dumps(s)  # JSON-serialisable (NaN allowed)


def test_amputated_leg():
    mask = np.ones(6)
    mask[1] = 0  # L2 amputated
    sw = TRIPOD.copy()
    sw[:, 1] = 0
    s = gait.summarize(sw, DT, leg_mask=mask)
    assert np.isnan(s["phase_L2"]) and np.isnan(s["phase_R_L2"])
    assert s["delay32_s"] == pytest.approx(0.5)  # right side only
    assert s["period_s"] == pytest.approx(1.0)
    assert s["tcs"] == pytest.approx(1.0)  # only the intact group {L1, R2, L3}
    assert s["frac_3down"] == pytest.approx(0.5)  # 3 or 2 of the 5 legs down
    assert gait.delays(sw, DT, "L3", "L2", leg_mask=mask).size == 0
    # A mask zeroes a leg even if the record says it swings.
    assert np.isnan(gait.summarize(TRIPOD, DT, leg_mask=mask)["phase_L2"])
    mask_l1 = np.ones(6)
    mask_l1[0] = 0
    s = gait.summarize(TRIPOD, DT, leg_mask=mask_l1)  # reference leg missing: phases NaN
    assert all(np.isnan(s[f"phase_{n}"]) for n in gait.LEG_NAMES[1:])
    assert np.isnan(s["tripod_distance"])


def test_tcs_partial_overlap_and_episodes():
    # Group {L1, R2, L3}: L1 swings 0.0–0.5, R2 0.1–0.5, L3 0.2–0.6 s of each 1 s cycle.
    sw = np.zeros((3000, 6), np.int8)
    i = np.mod(np.arange(3000), 100)
    sw[:, 0], sw[:, 4], sw[:, 2] = i < 50, (i >= 10) & (i < 50), (i >= 20) & (i < 60)
    ep = gait.tcs_episodes(sw, DT)
    assert ep.shape[1] == 4 and set(ep[:, 0]) == {0.0}
    np.testing.assert_allclose(ep[:, 2] - ep[:, 1], 0.6)
    assert gait.tcs(sw, DT) == pytest.approx(0.3 / 0.6)


def test_phases_and_circular_stats():
    ph = gait.relative_phases(TRIPOD, DT)
    np.testing.assert_allclose(ph[1], 0.5)
    m, r = gait.circular_stats([0.98, 0.02])
    assert gait.circular_distance(m, 0.0) < 1e-9 and r == pytest.approx(np.cos(0.04 * np.pi))
    assert np.isnan(gait.circular_stats([])[0])
    assert gait.circular_distance(0.9, 0.1) == pytest.approx(0.2)


def test_jittered_tripod_is_between():
    rng = np.random.default_rng(1)
    sw = TRIPOD.copy()
    for k in range(6):
        sw[:, k] = np.roll(sw[:, k], rng.integers(-8, 9))
    s = gait.summarize(sw, DT)
    assert 0.5 < s["tcs"] < 1.0 and s["tripod_distance"] < 0.1
    assert s["period_s"] == pytest.approx(1.0)


def test_coupling_efficacy():
    # Wave: L3 touchdown at onset + 0.2 s = L2 lift-off → strong coupling at lag 0.
    e = gait.coupling_efficacy(WAVE, DT, "L3", "L2", window=(0.0, 0.05))
    assert e > 0.8
    assert gait.coupling_efficacy(WAVE, DT, "L3", "L2", window=(0.5, 0.55)) <= 0.0
    again = gait.coupling_efficacy(WAVE, DT, "L3", "L2", window=(0.0, 0.05))
    assert again == e  # fixed seed
    m = gait.coupling_matrix(WAVE, DT, window=(0.0, 0.05), n_shuffle=20)
    assert m.shape == (6, 6) and np.isnan(np.diag(m)).all() and m[2, 1] > 0.8
    mask = np.ones(6)
    mask[1] = 0
    assert np.isnan(gait.coupling_efficacy(WAVE, DT, 2, 1, leg_mask=mask))
    with pytest.raises(ValueError):
        gait.coupling_efficacy(WAVE, DT, 2, 1, sender_event="lift")


def test_speed_stability_flags():
    t = np.arange(3000) * DT
    margin = 0.05 - 0.1 * (t > 29.0)
    fell = t > 29.5
    s = gait.summarize(TRIPOD, DT, body_x=0.1 * t, stability_margin=margin, fell=fell)
    assert s["speed_mps"] == pytest.approx(0.1)
    assert s["stability_min_m"] == pytest.approx(-0.05) and s["fell"] is True
    assert s["frac_unstable"] == pytest.approx(99 / 2000)
    assert np.isnan(gait.summarize(TRIPOD, DT)["speed_mps"])


def test_summary_keys_and_batch():
    s = gait.summarize(TRIPOD, DT)
    assert all(k in s for k in REQUIRED)
    assert all(isinstance(s[k], float) for k in REQUIRED if k not in ("fell", "diverged"))
    masks = np.ones((3, 6))
    masks[2, 1] = 0
    batch = np.stack([TRIPOD, WAVE, TRIPOD * (masks[2] > 0)])
    df = gait.summarize_batch(
        batch, DT, leg_mask=masks, body_x=np.zeros((3, 3000)), diverged=[False, True, False]
    )
    assert isinstance(df, pd.DataFrame) and len(df) == 3 and df.index.name == "run"
    assert set(REQUIRED) <= set(df.columns)
    assert df["gait_class"].tolist() == ["tripod", "wave", "irregular"]
    assert df["diverged"].tolist() == [False, True, False]
    assert np.isnan(df.loc[2, "phase_L2"]) and df.loc[0, "speed_mps"] == 0.0
    with pytest.raises(ValueError):
        gait.summarize_batch(TRIPOD, DT)
