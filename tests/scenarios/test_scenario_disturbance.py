"""Scenario ``disturbance``: stance pushes and a held swing, a stable pattern within 3 steps.

Quick version: leg L2 of ``tuned`` at 0.4 and 0.5 m/s, 8 cm pushes forward / backward / inward /
outward for 0.1 s in mid-stance, and its swing held for 1.5 × the stance duration (seed Sect.
4.3). The seed's claim, "stable reactions to various disturbances", is judged on the walk being
in *a* stable pattern within 3 steps of the disturbed leg after ≥ 95 % of the disturbances. At
0.5 m/s every disturbance of L2 also returns to the undisturbed pattern within 3 steps; at
0.4 m/s (tetrapod) the held swing ends in another stable pattern — a reaction the claim allows.
"""

import numpy as np
import pytest

from walknet_jax import scenarios
from walknet_jax.scenarios import disturbance, pattern


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return scenarios.run("disturbance", tmp_path_factory.mktemp("disturbance"), quick=True)


def _rows(result, v):
    return [r for r in result.metrics["runs"] if r["velocity_mps"] == v]


def _row(result, kind, v=0.5):
    return next(r for r in _rows(result, v) if r["kind"] == kind)


def test_every_disturbance_recovers_within_three_steps_at_half_a_metre_per_second(result):
    rows = _rows(result, 0.5)
    assert len(rows) == len(disturbance.KINDS)
    for r in rows:
        assert r["reference_stable"], "the undisturbed run must walk in a periodic pattern"
        assert r["steps_checked"] >= pattern.N_FINAL + 3  # enough steps after it to judge
        assert r["steps_to_recovery"] is not None and r["steps_to_recovery"] <= 3, r
        assert not r["fell"]


def test_at_0_4_the_pattern_settles_again_but_not_always_the_same(result):
    rows = _rows(result, 0.4)
    assert all(r["reference_stable"] and not r["fell"] for r in rows)
    # Every disturbed walk converges to its final pattern again within 5 steps …
    assert all(r["steps_to_final"] is not None and r["steps_to_final"] <= 5 for r in rows)
    # … and the sideways and backward pushes leave the undisturbed pattern after 1 step.
    for kind in ("backward", "inward", "outward"):
        assert _row(result, kind, 0.4)["steps_to_recovery"] == 1


def test_every_disturbance_is_followed_by_a_stable_pattern_within_three_steps(result):
    # The judged claim: 5 self-consistent steps of L2 from its step 3 or earlier, no fall.
    m = result.metrics
    for r in m["runs"]:
        assert r["steps_to_stable_pattern"] is not None
        assert r["steps_to_stable_pattern"] <= disturbance.MAX_STEPS, r
    assert m["fraction_stable_pattern_within_3_steps"] == 1.0 and result.passed
    # The stricter readings never exceed it: the same (undisturbed) pattern is one stable
    # pattern, and 0.4 m/s's held swing lands in another one.
    assert m["fraction_recovered_within_3_steps"] <= m["fraction_stable_pattern_within_3_steps"]
    assert _row(result, "swing hold", 0.4)["steps_to_recovery"] is None


def test_a_walk_that_ends_in_another_pattern_counts_as_stable_not_as_recovered():
    # Tripod-like record (period 1 s); from 10 s on R1 jumps by 0.3 cycles and stays there.
    dt, t = 0.01, np.arange(0, 30, 0.01)
    phases = np.array([0.0, 0.5, 0.0, 0.5, 0.0, 0.5])
    ref = (np.mod(t[:, None] - phases[None, :], 1.0) < 0.25).astype(float)
    dist = ref.copy()
    dist[:, 3] = (np.mod(t - 0.5 - np.where(t >= 10, 0.3, 0.0), 1.0) < 0.25).astype(float)
    assert pattern.steps_to_recovery(dist, ref, dt, 0, 9.9)["steps"] is None
    conv = pattern.steps_to_convergence(dist, dt, 0, t_min=9.9, local=True)
    assert conv["local_steps"] == 1 and conv["steps"] == 1


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    return scenarios.run("disturbance", tmp_path_factory.mktemp("disturbance_full"), quick=False)


@pytest.mark.slow
def test_full_version_stable_pattern_within_three_steps_after_95_percent(full):
    m = full.metrics
    assert m["n_disturbances"] == 3 * 3 * (4 * len(disturbance.PUSH_M) + 1)
    assert m["fraction_stable_pattern_within_3_steps"] >= disturbance.MIN_FRACTION
    assert full.passed
    assert m["fraction_recovered_within_3_steps"] <= m["fraction_stable_pattern_within_3_steps"]


def test_pushes_move_the_foot_and_the_hold_outlasts_a_stance(result):
    size = disturbance.PUSH_M[-1]
    assert _row(result, "forward")["foot_x_offset_m"] == pytest.approx(size, abs=0.01)
    assert _row(result, "backward")["foot_x_offset_m"] == pytest.approx(-size, abs=0.01)
    for kind in ("inward", "outward"):  # sideways pushes leave x alone
        assert abs(_row(result, kind)["foot_x_offset_m"]) < 0.01
    hold = _row(result, "swing hold")
    assert hold["duration_s"] > hold["reference_stance_s"]
    assert hold["swing_at_start_s"] > hold["duration_s"]  # the swing lasted the whole hold


def test_a_large_push_disturbs_the_pattern_measurably(result):
    # The forward push delays L2's lift-off: its first step after the push deviates from the
    # undisturbed pattern by more than the tolerance, and the pattern then comes back.
    fwd = _row(result, "forward")
    assert fwd["deviation_step1_cycles"] > pattern.PHASE_TOL
    assert fwd["steps_to_recovery"] >= 2


def test_figure_written(result):
    assert len(result.figures) == 2  # one footfall figure per velocity
    for path in result.figures:
        assert path.exists() and 10_000 < path.stat().st_size < 300_000


def test_recovery_count_on_a_synthetic_record():
    # Regular tripod-like record (period 1 s), a phase jump of L1 for two cycles from 10 s on.
    dt, t = 0.01, np.arange(0, 30, 0.01)
    phases = np.array([0.0, 0.5, 0.0, 0.5, 0.0, 0.5])
    ref = (np.mod(t[:, None] - phases[None, :], 1.0) < 0.25).astype(float)
    shift = np.where((t >= 10) & (t < 12), 0.3, 0.0)
    dist = ref.copy()
    dist[:, 0] = (np.mod(t - shift, 1.0) < 0.25).astype(float)
    r = pattern.steps_to_recovery(dist, ref, dt, 1, 9.0)
    assert r["ref_stable"]
    # L2's steps from 9.5 s and 10.5 s see L1 at phase 0.8; from 11.5 s on it is back at 0.5.
    assert r["steps"] == 3
    assert r["deviation"][:2] == pytest.approx([0.3, 0.3], abs=0.011)
