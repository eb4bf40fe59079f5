"""Scenario ``amputation`` : ≤ 2 legs removed and the middle-leg influence.

Quick version: the 22 masks of ``legs.all_masks(2)`` at 0.3 and 0.6 m/s (one start posture, 20
s) and the L2 / R2 amputees with and without the middle-leg influence (``rules.gain[5]``).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import presets, rollout, scenarios
from walknet_jax.scenarios import amputation
from walknet_jax.types import Config


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return scenarios.run("amputation", tmp_path_factory.mktemp("amputation"), quick=True)


def test_front_and_hind_alternate_with_the_middle_leg_influence(result):
    # Seed Sect. 4.2: after middle-leg loss, front and hind legs of that side alternate.
    m = result.metrics
    assert m["with_influence_max_phase_error_cycles"] <= amputation.PHASE_TOL
    assert m["with_influence_fraction_in_tolerance"] == 1.0
    assert m["with_influence_all_walk"]
    assert m["side_unsupported_with"] == 0.0  # one leg of the side is always down


def test_without_it_the_phase_is_not_held_and_the_side_loses_support(result):
    m = result.metrics
    assert m["without_influence_fraction_in_tolerance"] <= 0.5
    assert m["without_influence_max_phase_error_cycles"] > 0.25
    # At 0.6 m/s front and hind legs of the amputated side swing together part of the time.
    assert m["per_velocity"]["0.6"]["side_unsupported_without"] > 0.05
    assert m["side_unsupported_without"] > m["side_unsupported_with"]


def test_intact_and_one_leg_amputees_walk_two_leg_amputees_often_fall(result):
    # Seed Sect. 4.2: the rules suffice "for most configurations". Measured in the full version:
    # intact 100 %, one leg lost 98 %, two legs lost 63 % of the runs (static falls of the
    # kinematic body; see results/scenarios/amputation).
    m = result.metrics
    assert m["masks"] == 22
    assert m["fraction_intact_walk"] == 1.0
    assert m["fraction_one_leg_walk"] >= 0.9
    assert m["fraction_two_legs_walk"] < m["fraction_one_leg_walk"]
    assert m["runs_fell"] + m["runs_too_slow"] == round((1 - m["fraction_runs_walk"]) * 44)


def test_most_configurations_are_overcome(result):
    # Seed Sect. 4.2: "able to overcome the loss of up to two legs … for most configurations".
    # Quick version: 2 runs a mask; full version: 12 of the 15 two-leg masks.
    m = result.metrics
    assert m["one_leg_masks_overcome"] == 6
    assert m["two_leg_masks"] == 15
    assert m["two_leg_masks_overcome"] > m["two_leg_masks"] / 2
    assert m["fraction_walking_by_mask"]["intact"] == 1.0
    assert set(m["masks_not_overcome"]) >= {"L2+L3", "R2+R3"}
    assert result.passed


def test_a_side_with_one_leg_loses_static_support_whenever_it_swings(result):
    # L2+L3 / R2+R3: with the front leg of that side in the air the feet left are all on the
    # other side, so the centre of mass is outside the support polygon (margin well below 0).
    assert result.metrics["single_leg_side_margin_m"] < -0.05
    for mask in amputation.SINGLE_LEG_SIDES:
        assert result.metrics["fraction_walking_by_mask"][mask] == 0.0


def test_middle_leg_influence_leaves_intact_animals_unchanged():
    # The channel is gated by the missing middle leg: gain 0 or 1 gives the same intact walk.
    cfg = Config(duration=4.0)
    base = presets.get_preset("tuned", velocity=0.6)
    p = rollout.batch_params(base, 2)
    gain = jnp.stack([base.rules.gain, base.rules.gain.at[amputation.MIDDLE_GAIN].set(0.0)])
    p = p.replace(rules=p.rules.replace(gain=gain))
    rec = jax.device_get(rollout.rollout_batch(p, cfg, jax.random.split(jax.random.key(0), 2)))
    assert np.array_equal(rec.swinging[0], rec.swinging[1])
    assert np.array_equal(rec.foot_x[0], rec.foot_x[1])
    assert rec.swinging[0].sum() > 0  # it walked


def test_figures_written(result):
    assert len(result.figures) == 2
    for path in result.figures:
        assert path.exists() and 10_000 < path.stat().st_size < 300_000
