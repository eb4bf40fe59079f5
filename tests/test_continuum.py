"""The gait continuum emerges on the kinematic body from velocity alone (seed Sect. 4).

16 velocities over the preset's range × 4 random start postures × 60 s, first 10 s discarded:
wave at the slowest velocity, tetrapod in the middle, tripod at the fastest; period falls with
velocity while swing duration stays nearly constant; contralateral partners alternate at the
fastest velocity; delay 3-1 is flat at long periods and approaches the period at the tripod end;
no falls. The sweep runs once for the module.
"""

import numpy as np
import pytest

from walknet_jax import presets, sweep
from walknet_jax.types import Config

N_VELOCITIES, N_SEEDS, DURATION, TRANSIENT = 16, 4, 60.0, 10.0


def _continuum(preset):
    lo, hi = presets.VELOCITY_RANGE[preset]
    params = presets.get_preset(preset)
    velocities = np.linspace(lo, hi, N_VELOCITIES)
    batched, table = sweep.grid(params, velocities, N_SEEDS, seed=0)
    cfg = Config(duration=DURATION)
    record = sweep.run_batched(batched, cfg, progress=False)
    summary = sweep.summarize_record(record, cfg, table, preset, TRANSIENT)
    return summary, record


@pytest.fixture(scope="module", params=["tuned", "tuned_coupled"])
def tuned(request):
    """The default preset and ``tuned_coupled``: the same asserts for both."""
    return _continuum(request.param)


def _at(summary, index):
    v = np.sort(summary["velocity"].unique())[index]
    return summary[summary["velocity"] == v]


def test_wave_gait_at_slowest_velocity(tuned):
    summary, _ = tuned
    slow = _at(summary, 0)
    assert slow["frac_5down"].min() >= 0.8, slow["frac_5down"].tolist()


def test_tetrapod_in_the_middle(tuned):
    summary, _ = tuned
    for index in (N_VELOCITIES // 2 - 1, N_VELOCITIES // 2):
        mid = _at(summary, index)
        assert mid["frac_4down"].min() >= 0.9, (index, mid["frac_4down"].tolist())


def test_tripod_at_fastest_velocity(tuned):
    summary, _ = tuned
    fast = _at(summary, -1)
    assert fast["tcs"].min() >= 0.7, fast["tcs"].tolist()
    assert fast["frac_3down"].min() >= 0.95, fast["frac_3down"].tolist()


def test_contralateral_antiphase_at_fastest(tuned):
    summary, _ = tuned
    fast = _at(summary, -1)
    r1 = fast["phase_R1"].to_numpy()
    r2 = (fast["phase_R2"] - fast["phase_L2"]).to_numpy() % 1.0
    r3 = (fast["phase_R3"] - fast["phase_L3"]).to_numpy() % 1.0
    for name, phase in (("R1-L1", r1), ("R2-L2", r2), ("R3-L3", r3)):
        assert np.all(np.abs(phase - 0.5) <= 0.15), (name, phase.tolist())


def test_period_falls_and_swing_stays_constant(tuned):
    summary, _ = tuned
    by_v = summary.groupby("velocity")
    period = by_v["period_s"].median().to_numpy()
    swing = by_v["swing_s"].median().to_numpy()
    assert np.all(np.diff(period) < 0), period.tolist()
    cv = np.std(swing) / np.mean(swing)
    assert cv <= 0.15, (cv, swing.tolist())


def test_delay31_flat_at_long_periods(tuned):
    summary, _ = tuned
    by_v = summary.groupby("velocity")
    period = by_v["period_s"].median().to_numpy()
    delay = by_v["delay31_chain_s"].median().to_numpy()
    # Long periods (slowest third): delay 3-1 varies far less than the period does.
    slow = slice(0, N_VELOCITIES // 3)
    assert np.ptp(delay[slow]) < 0.25 * np.ptp(period[slow])
    assert np.all(delay[slow] < 0.6 * period[slow])


def test_delay31_approaches_period_at_tripod_end(tuned):
    summary, _ = tuned
    by_v = summary.groupby("velocity")
    period = by_v["period_s"].median().to_numpy()
    delay = by_v["delay31_chain_s"].median().to_numpy()
    assert delay[-1] == pytest.approx(period[-1], rel=0.15)
    # …and from the tetrapod (≈ 2/3 T) towards the tripod (≈ T) the ratio rises.
    ratio = delay / period
    assert ratio[-1] > ratio[N_VELOCITIES // 2]


def test_no_falls_and_body_speed_follows_command(tuned):
    summary, _ = tuned
    assert not summary["fell"].any()
    assert not summary["diverged"].any()
    ratio = summary["speed_mps"] / summary["velocity"]
    # The kinematic body moves at v·(1 + c(4 − n_stance)/4): within ±40 % of the command.
    assert ratio.between(0.6, 1.4).all(), ratio.describe()


def test_gait_class_sequence(tuned):
    summary, _ = tuned
    slow, fast = _at(summary, 0), _at(summary, -1)
    assert (slow["gait_class"] == "wave").mean() >= 0.75
    assert (fast["gait_class"] != "wave").all()
    # Legs-down decreases from slow to fast.
    by_v = summary.groupby("velocity")["legs_down_mean"].median().to_numpy()
    assert by_v[0] > by_v[len(by_v) // 2] > by_v[-1]


def test_seed2013_walks_without_falls():
    """The seed's pseudocode constants walk (their continuum numbers are in the README)."""
    params = presets.get_preset("seed2013")
    batched, table = sweep.grid(params, [0.05, 0.3, 0.6], 2, seed=0)
    cfg = Config(duration=30.0)
    record = sweep.run_batched(batched, cfg, progress=False)
    summary = sweep.summarize_record(record, cfg, table, "seed2013", TRANSIENT)
    assert not summary["fell"].any()
    assert summary[summary["velocity"] == 0.05]["frac_5down"].min() >= 0.8
    assert summary.groupby("velocity")["period_s"].median().is_monotonic_decreasing
