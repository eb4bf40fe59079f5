"""Scenario ``standing``: the walk/stand units stop and restart walking (seed Sect.
3.3, 4; DESIGN §4.4). ``test_standing.py`` covers standing from the start posture (v = 0)."""

import pytest

from walknet_jax.scenarios import standing

pytestmark = pytest.mark.slow  # the standing scenario's stop-and-restart rollouts


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return standing.run(tmp_path_factory.mktemp("standing"), quick=True)


def test_stops_at_different_postures(result):
    runs = result.metrics["runs"]
    assert len(runs) >= 3
    assert any(m["legs_swinging_at_stop"] > 0 for m in runs)  # some stop catches a leg in air
    assert result.metrics["stopped_foot_x_spread_m"] > 0.05  # different stopped postures


def test_all_legs_in_stance_and_feet_fixed_while_standing(result):
    for m in result.metrics["runs"]:
        assert m["time_to_all_stance_s"] <= standing.STANCE_WITHIN, m
        assert m["foot_drift_mm"] < 1.0, m  # world-frame foot drift after the settling time
        assert m["body_drift_mm"] < 1e-3, m


def test_walking_restarts_from_every_stopped_posture(result):
    for m in result.metrics["runs"]:
        assert not m["fell"]
        assert min(m["steps_after_restart"]) >= standing.MIN_STEPS, m
        assert m["first_step_after_restart_s"] < 1.0, m
        ratio = m["speed_after_restart_m_s"] / m["speed_before_stop_m_s"]
        assert abs(ratio - 1.0) <= standing.SPEED_TOLERANCE, m
    assert result.passed
