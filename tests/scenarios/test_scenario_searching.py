"""Searching in a pit and the levator reflex at a bar on the MJX body (seed Sect. 4.2).

The scenarios of ``walknet_jax/scenarios/searching.py`` in their quick versions: one compiled
batch of two runs (reflex off / on) per terrain, each about 50 s with its compilation on the
shared 2-core CPU, so both are marked slow; the flat-ground test (kinematic body, ~6 s) is not.
The flat-ground test checks that the reflexes, switched on, leave an undisturbed walk unchanged.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import presets, rollout
from walknet_jax.scenarios import searching
from walknet_jax.types import Config


@pytest.fixture(scope="module")
def pit(tmp_path_factory):
    return searching.run_searching(tmp_path_factory.mktemp("searching"), quick=True)


@pytest.fixture(scope="module")
def bar(tmp_path_factory):
    return searching.run_levator(tmp_path_factory.mktemp("levator"), quick=True)


@pytest.mark.slow
def test_searching_leg_finds_the_pit_bottom(pit):
    m = pit.metrics
    assert m["search_hole_steps"] >= 1, m
    # Touchdown on the pit's bottom (8 cm below the floor), not on the floor level.
    depth = m["hole_depth_m"]
    assert all(-depth - 0.01 < z < -(depth - 0.015) for z in m["search_touchdown_height_m"]), m
    # The search takes longer than a normal swing (it starts only after search_delay).
    assert min(m["search_hole_swing_s"]) > m["normal_swing_s_median"] + 0.1, m


@pytest.mark.slow
def test_without_searching_the_leg_never_reaches_the_bottom(pit):
    m = pit.metrics
    # The leg hangs at its swing target (3 cm below the floor) until the pit's wall stops it.
    assert m["no_search_R1_touchdown_height_m"] > -(m["hole_depth_m"] - 0.03), m
    assert m["no_search_R1_swing_s"] > 2 * m["normal_swing_s_median"], m


@pytest.mark.slow
def test_walking_goes_on_after_the_pit(pit):
    m = pit.metrics
    assert not m["fell"], m
    assert abs(m["speed_change"]) <= 0.15, m
    assert pit.passed
    assert all(f.exists() and f.stat().st_size < 300_000 for f in pit.figures)


@pytest.mark.slow
def test_levator_reflex_crosses_the_bar(bar):
    m = bar.metrics
    on = m["with_reflex"]
    assert on["all_crossed"] and not on["fell"], on
    # Rigid-bar contact: the feet sink < 1 cm into the bar (no passing through it).
    assert on["max_bar_penetration_m"] < 0.01, on
    # The reflex fired, and each reflex swing lifts the foot ≥ 5 cm above a normal swing's apex
    # and clears the bar (sole above its top); so does every swing that crossed it.
    assert on["reflex_swings"] >= 1, on
    assert m["reflex_extra_lift_min_m"] >= searching.MIN_EXTRA_LIFT, m
    assert min(on["reflex_swing_apex_m"]) > m["bar_height_m"], on
    assert min(on["crossing_apex_m"]) > m["bar_height_m"], on


@pytest.mark.slow
def test_without_the_reflex_the_animal_gets_stuck(bar):
    off, on = bar.metrics["without_reflex"], bar.metrics["with_reflex"]
    assert not off["all_crossed"], off
    assert off["speed_mps"] < 0.5 * on["speed_mps"], (off, on)
    assert off["short_steps_at_bar"] > on["short_steps_at_bar"], (off, on)
    assert bar.passed


def test_reflexes_are_neutral_on_flat_ground():
    """Kinematic body, 0.4 m/s, 4 s: reflexes on and off give the same steps."""
    base = presets.get_preset("tuned").replace(velocity=jnp.asarray(0.4, jnp.float32))
    on = base.replace(
        swing_reflex=base.swing_reflex.replace(
            search_gain=jnp.float32(1), levator_gain=jnp.float32(1)
        )
    )
    batch = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), base, on)
    cfg = Config(body="kinematic", duration=4.0)
    rec = rollout.rollout_batch(batch, cfg, jax.random.split(jax.random.PRNGKey(0), 2))
    swinging = np.asarray(rec.swinging)
    assert swinging[0].sum() > 0
    np.testing.assert_array_equal(swinging[0], swinging[1])
    np.testing.assert_allclose(np.asarray(rec.foot_x[0]), np.asarray(rec.foot_x[1]), atol=1e-5)
