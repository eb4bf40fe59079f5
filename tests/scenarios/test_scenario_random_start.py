"""Scenario ``random-start``: a stable pattern from random leg configurations.

Quick version: 64 random starts (16 at each of 0.4, 0.5, 0.6, 0.75 m/s, 30 s each), the same
draws for ``tuned_coupled`` (judged) and ``tuned``. The seed's claim ("converging to a stable
walking pattern when starting from arbitrary leg configurations", judged as ≥ 99 % of the runs
locally stable from step 5 or earlier) needs the full 4,000-run version (slow test); the
stricter reading (the final pattern reached within 5 steps) is reported beside it.
"""

import numpy as np
import pytest

from walknet_jax import scenarios
from walknet_jax.scenarios import pattern, random_start


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return scenarios.run("random-start", tmp_path_factory.mktemp("random_start"), quick=True)


def test_starts_are_random_postures_and_swing_states(result):
    m = result.metrics
    assert m["runs"] == random_start.N_QUICK
    lo, hi = m["start_phase_range"]
    assert lo < 0.0 and hi > 1.0  # feet beyond AEP and PEP
    assert lo >= -random_start.PHASE_BEYOND and hi <= 1.0 + random_start.PHASE_BEYOND
    # 6 legs × P_SWING = 1.5 legs start in swing on average (binomial sd over 64 runs ≈ 0.13).
    assert m["mean_legs_starting_in_swing"] == pytest.approx(6 * random_start.P_SWING, abs=0.4)


def test_every_random_start_converges_to_a_stable_pattern(result):
    # Seed Sect. 4: "converging to a stable walking pattern when starting from arbitrary leg
    # configurations" — every run ends in a repeating pattern and none falls.
    assert result.metrics["fraction_stable_by_end"] >= 0.99
    assert result.metrics["fraction_fell"] == 0.0
    for v in random_start.VELOCITIES:
        assert result.metrics["default_start_stable"][f"{v}"]


def test_coupled_preset_converges_within_five_steps_far_more_often_than_tuned(result):
    # Full version (4,000 runs): tuned_coupled 0.9875, tuned 0.728.
    m = result.metrics
    assert m["preset"] == "tuned_coupled" and m["compare"]["preset"] == "tuned"
    assert m["fraction_within_5_steps"] >= 0.95
    assert 0.5 <= m["compare"]["fraction_within_5_steps"] <= 0.9
    assert m["fraction_within_5_steps"] - m["compare"]["fraction_within_5_steps"] >= 0.1
    lo, hi = m["fraction_within_5_steps_95ci"]
    assert lo <= m["fraction_within_5_steps"] <= hi


def test_local_stability_is_judged_and_at_least_as_common(result):
    # Judged: 5 self-consistent steps from step ≤ 5; the final pattern within 5 is stricter.
    m = result.metrics
    assert random_start.JUDGED == "fraction_locally_stable_within_5_steps"
    lo, hi = m["fraction_locally_stable_within_5_steps_95ci"]
    assert lo <= m["fraction_locally_stable_within_5_steps"] <= hi
    assert m["fraction_locally_stable_within_5_steps"] >= m["fraction_within_5_steps"] - 0.02
    for v in random_start.VELOCITIES:
        assert 0.0 <= m["per_velocity"][f"{v}"]["fraction_locally_stable_within_5_steps"] <= 1.0


def test_quick_version_is_not_a_verdict(result):
    # 64 runs cannot resolve a 99 % claim, whatever they show.
    assert not result.metrics["judged"] and not result.passed


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    return scenarios.run("random-start", tmp_path_factory.mktemp("rs_full"), quick=False)


@pytest.mark.slow
def test_full_version_coupled_within_five_steps_in_98_percent(full):
    m = full.metrics
    assert m["runs"] == random_start.N_FULL and m["judged"]
    assert m["fraction_within_5_steps"] >= 0.98
    assert m["fraction_within_10_steps"] >= 0.999
    assert m["fraction_stable_by_end"] >= 0.999
    assert m["compare"]["fraction_within_5_steps"] <= 0.8


@pytest.mark.slow
def test_full_version_ninety_nine_percent_in_a_stable_pattern_by_step_five(full):
    m = full.metrics
    assert m["fraction_locally_stable_within_5_steps"] >= random_start.MIN_FRACTION
    assert m["fraction_locally_stable_within_5_steps_95ci"][0] >= 0.985
    assert full.passed


def test_histogram_written(result):
    (path,) = result.figures
    assert path.exists() and 10_000 < path.stat().st_size < 300_000


def test_convergence_count_on_a_synthetic_record():
    # L1 reference; R1 starts in phase with L1 and reaches antiphase after 3 steps (period 1 s).
    dt, t = 0.01, np.arange(0, 20, 0.01)
    phases = np.array([0.0, 0.5, 0.0, 0.5, 0.0, 0.5])
    sw = (np.mod(t[:, None] - phases[None, :], 1.0) < 0.25).astype(float)
    drift = np.clip(t - 0.5, 0.0, 3.0) / 3.0 * 0.5  # R1's phase goes 0 → 0.5 over 0.5–3.5 s
    sw[:, 3] = (np.mod(t - drift, 1.0) < 0.25).astype(float)
    r = pattern.steps_to_convergence(sw, dt, 0)
    assert r["stable"]
    assert r["final_phases"][3] == pytest.approx(0.5, abs=0.02)
    assert 3 <= r["steps"] <= 4


def _record(r1_phase_of_time, duration=40.0, dt=0.01):
    """(T, 6) swing record, period 1 s, swing 0.25 s; R1's phase offset a function of time."""
    t = np.arange(0, duration, dt)
    phases = np.array([0.0, 0.5, 0.0, 0.5, 0.0, 0.5])
    sw = (np.mod(t[:, None] - phases[None, :], 1.0) < 0.25).astype(float)
    sw[:, 3] = (np.mod(t - r1_phase_of_time(t), 1.0) < 0.25).astype(float)
    return sw, dt


def test_a_slowly_drifting_walk_is_locally_stable_at_once_but_converges_late():
    # R1 settles at 0.35 cycles at once, then drifts to 0.5 at 0.005 cycles per step.
    sw, dt = _record(lambda t: 0.35 + np.clip(t - 2.0, 0.0, 30.0) / 30.0 * 0.15)
    r = pattern.steps_to_convergence(sw, dt, 0, local=True)
    assert r["local_steps"] == 1
    assert r["stable"] and r["steps"] > random_start.MAX_STEPS  # 0.1 from 0.5 only after ~11 s


def test_an_alternating_walk_is_not_locally_stable_until_it_settles():
    # R1 alternates between 0.3 and 0.6 cycles, step by step, for 10 s, then stays at 0.5.
    sw, dt = _record(lambda t: np.where(t < 10.0, np.where(np.floor(t) % 2 == 0, 0.3, 0.6), 0.5))
    n = pattern.steps_to_convergence(sw, dt, 0, local=True)["local_steps"]
    assert n is not None and 9 <= n <= 11


def test_wilson_interval_hand_values():
    # All of n: lower bound n / (n + z²) (64 of 64: 0.9434); 50 of 100: 0.5 ± 0.0961.
    lo, hi = random_start.wilson_interval(64, 64)
    assert lo == pytest.approx(64 / (64 + 1.96**2), abs=1e-9) and hi == pytest.approx(1.0)
    lo, hi = random_start.wilson_interval(50, 100)
    assert (lo, hi) == pytest.approx((0.4038, 0.5962), abs=1e-4)


def _search_module():
    """``sweeps/research/random_start_search.py`` (a script, loaded by path)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "sweeps" / "research" / "random_start_search.py"
    spec = importlib.util.spec_from_file_location("random_start_search", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_search_variant_at_its_base_point_is_tuned_coupled_and_moves_only_what_it_names():
    import jax

    from walknet_jax import legs, presets

    search = _search_module()
    same = search.variant_params(search.BASE, 0.5)
    for a, b in zip(
        jax.tree_util.tree_leaves(same),
        jax.tree_util.tree_leaves(presets.tuned_coupled(0.5)),
        strict=True,
    ):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # Rule 1 between the middle legs only: the L2↔R2 entries and nothing else.
    moved = search.variant_params({"r1_contra_middle": -0.17}, 0.5).rules.r1_swing_shift
    diff = np.asarray(moved) - np.asarray(same.rules.r1_swing_shift)
    l2, r2 = legs.leg_index("L2"), legs.leg_index("R2")
    assert diff[l2, r2] == pytest.approx(-0.04) and diff[r2, l2] == pytest.approx(-0.04)
    assert np.count_nonzero(np.abs(diff) > 1e-7) == 2


def test_contra_rule2_probe_with_the_ipsilateral_window_changes_nothing():
    import jax.numpy as jnp

    from walknet_jax import presets
    from walknet_jax.controller import channels, coordination
    from walknet_jax.types import Config

    search = _search_module()
    p, cfg = presets.tuned_coupled(0.6), Config()
    r = p.rules
    patched = search.contra_rule2_window(float(r.r2_start), 0.0, float(r.r2_duration))
    swinging = jnp.array([0.0, 1.0, 0.0, 0.0, 1.0, 0.0])
    targets = (jnp.zeros(6), jnp.full(6, -0.1), jnp.full(6, 0.1), 1.0)  # foot, PEP, AEP x; fw
    load = jnp.zeros(6)
    edges = channels.ALL_EDGES
    tables = channels.edge_tables(p, edges)

    def table(rule_shifts, k):  # (N_RULES, 6, 6) shifts, k steps after each leg's last onset
        shifts = rule_shifts(p, cfg, (swinging, jnp.full(6, k)), targets, load, tables)
        return np.asarray(channels.as_table(shifts, edges))

    for k in (10, 26, 29, 40):  # control steps since each leg's last swing/stance onset
        np.testing.assert_allclose(table(patched, k), table(coordination.rule_shifts, k), atol=1e-7)
    # A window at 0.1-0.15 s after stance onset: the contralateral rule-2 shift moves there.
    early = search.contra_rule2_window(0.1, 0.0, 0.05)
    r2 = table(early, 12)[1]
    l1, r1 = 0, 3  # L1, R1
    assert r2[l1, r1] == pytest.approx(float(r.r2_shift[l1, r1]))  # L1 in stance → R1
    assert table(coordination.rule_shifts, 12)[1][l1, r1] == 0.0
