"""Scenario ``curve``: curve walking with the kinematic body model (seed Sect. 3.1)
and rule 4 gated off through its channel units (seed Sect. 3.3, 4)."""

import itertools

import numpy as np
import pytest

from walknet_jax.scenarios import curve


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return curve.run(tmp_path_factory.mktemp("curve"), quick=True)


def test_radius_follows_command(result):
    runs = result.metrics["runs"]
    assert len(runs) >= 3
    assert {np.sign(m["radius_commanded_m"]) for m in runs} == {-1.0, 1.0}  # both directions
    for m in runs:
        assert m["radius_error"] <= curve.RADIUS_TOLERANCE, m
        assert m["radius_fit_m"] * m["radius_commanded_m"] > 0  # turns the commanded way
        assert not m["fell"] and m["min_steps"] >= curve.MIN_STEPS, m


def test_inner_and_outer_stance_velocities_differ_as_the_body_model(result):
    ratios = []
    for m in result.metrics["runs"]:
        assert m["inner_outer_ratio"] == pytest.approx(
            m["inner_outer_ratio_model"], rel=curve.RATIO_TOLERANCE
        )
        ratios.append((abs(m["radius_commanded_m"]), m["inner_outer_ratio"]))
    ratios.sort()
    assert all(a[1] < b[1] < 1.0 for a, b in itertools.pairwise(ratios))  # tighter: more unequal


def test_rule4_gated_off_keeps_default_aep(result):
    gate = result.metrics["rule4_gate"]
    assert gate["target_deviation_rule4_off_m"] == 0.0
    assert gate["target_deviation_rule4_on_m"] > curve.TARGET_MOVES
    assert gate["passed"] and result.passed
