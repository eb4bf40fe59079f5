"""Posture adaptation after amputation (``posture.py``): the identity for the intact body, the
documented shifts for amputees, always within reach (fast, kinematic body)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import kinematics, legs, presets, rollout, sweep
from walknet_jax.controller import posture
from walknet_jax.types import Config


def _leaves_equal(a, b) -> bool:
    return all(
        np.array_equal(np.asarray(x), np.asarray(y))
        for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b))
    )


@pytest.mark.parametrize("name", presets.PRESETS)
def test_identity_for_the_intact_body(name):
    params = presets.get_preset(name)
    assert _leaves_equal(posture.adapt(params), params)


@pytest.mark.parametrize("name", [p for p in presets.PRESETS if p != "tuned_mjx"])
def test_kinematic_presets_have_no_adaptation(name):
    """Every preset but tuned_mjx has zero shifts: no mask changes its Params."""
    params = presets.get_preset(name)
    for mask in legs.all_masks(2):
        p = params.replace(leg_mask=jnp.asarray(mask, jnp.float32))
        assert _leaves_equal(posture.adapt(p), p), legs.mask_name(mask)


def test_tuned_mjx_shifts_after_a_hind_leg_loss():
    """L3 lost: the remaining legs step further back, the ipsilateral middle leg most; the step
    length is kept (unless clipped at the reach) and R-side feet move by the same amount."""
    base = presets.get_preset("tuned_mjx")
    p = base.replace(leg_mask=jnp.asarray(legs.parse_mask("L3"), jnp.float32))
    dx, _ = posture.foot_shifts(p)
    np.testing.assert_allclose(dx, np.asarray(base.swing.amputation_shift_x)[2] * p.leg_mask)
    assert float(dx[1]) < float(dx[4]) < 0.0  # L2 further back than R2
    sw = posture.adapted_swing(p)
    moved = np.asarray(sw.pep_x_fw) - np.asarray(base.swing.pep_x_fw)
    np.testing.assert_allclose(moved[[1, 4, 5]], np.asarray(dx)[[1, 4, 5]], atol=1e-6)
    np.testing.assert_array_equal(np.asarray(sw.aep_x_fw)[2], np.asarray(base.swing.aep_x_fw)[2])


def test_shifted_step_ranges_stay_within_reach():
    """For every mask with ≤ 2 legs lost, the adapted AEPs and PEPs of the present legs are
    reachable on the ground within the joint limits (IK, ``legs.JOINT_LIMITS``)."""
    base = presets.get_preset("tuned_mjx")
    h = float(base.stance.body_height)
    for mask in legs.all_masks(2):
        p = base.replace(leg_mask=jnp.asarray(mask, jnp.float32))
        sw = posture.adapted_swing(p)
        for x in (sw.aep_x_fw, sw.pep_x_fw):
            feet = jnp.stack([x, sw.foot_y, jnp.full(6, -h)], axis=-1)
            q, err = kinematics.inverse_kinematics(feet)
            q, present = np.asarray(q), mask > 0.5
            assert np.all(np.asarray(err)[present] < 1e-6), legs.mask_name(mask)
            lo, hi = legs.JOINT_LIMITS[..., 0], legs.JOINT_LIMITS[..., 1]
            assert np.all((q >= lo - 1e-6)[present] & (q <= hi + 1e-6)[present])


def test_intact_kinematic_records_are_bit_identical_with_the_shifts():
    """The tuned preset with tuned_mjx's shift matrices: intact runs are the same bit for bit,
    an L3 amputee is not (the shifts act only through the mask)."""
    base = presets.get_preset("tuned")
    shifted = base.replace(swing=base.swing.replace(
        amputation_shift_x=presets.get_preset("tuned_mjx").swing.amputation_shift_x,
        amputation_shift_y=presets.get_preset("tuned_mjx").swing.amputation_shift_y,
    ))  # fmt: skip
    cfg = Config(duration=3.0)
    masks = np.stack([np.ones(6), legs.parse_mask("L3")])
    batch = [rollout.batch_params(b, 2) for b in (base, shifted)]
    batch = [
        b.replace(
            leg_mask=jnp.asarray(masks, jnp.float32), start_phase=sweep.start_phases(0, [0, 0])
        )
        for b in batch
    ]
    keys = jax.random.split(jax.random.key(0), 2)
    plain, adapted = (jax.device_get(rollout.rollout_batch(b, cfg, keys)) for b in batch)
    for field in ("swinging", "foot_x", "foot_z", "load", "pep_threshold", "x", "y"):
        a, b = np.asarray(getattr(plain, field)), np.asarray(getattr(adapted, field))
        np.testing.assert_array_equal(a[0], b[0], err_msg=field)
    assert not np.array_equal(np.asarray(plain.foot_x[1]), np.asarray(adapted.foot_x[1]))
