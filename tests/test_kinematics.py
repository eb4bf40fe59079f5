"""FK/IK of the Hector-scale legs and the kinematic body's stability and load estimates."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import kinematics, legs
from walknet_jax.bodies import kinematic


def test_ik_inverts_fk_within_limits():
    rng = np.random.default_rng(0)
    lim = legs.JOINT_LIMITS
    for _ in range(20):
        q = rng.uniform(lim[..., 0] * 0.8, lim[..., 1] * 0.8)
        q[:, 1] = rng.uniform(-0.6, 0.6, 6)  # knee-up branch: femur not folded past vertical
        q[:, 2] = rng.uniform(-0.8, 0.8, 6)
        feet = kinematics.forward_kinematics(jnp.asarray(q, jnp.float32))
        q2, err = kinematics.inverse_kinematics(feet)
        np.testing.assert_allclose(kinematics.forward_kinematics(q2), feet, atol=1e-5)
        assert float(err.max()) == 0.0


def test_fk_zero_pose_geometry():
    feet = np.asarray(kinematics.forward_kinematics(jnp.zeros((6, 3))))
    # α = β = γ = 0: femur horizontal, tibia vertical: foot 0.30 m below the coxa, 0.29 m out.
    np.testing.assert_allclose(feet[:, 2], -legs.TIBIA_LENGTH, atol=1e-6)
    radial = np.linalg.norm(feet[:, :2] - legs.COXA_POSITIONS[:, :2], axis=1)
    np.testing.assert_allclose(radial, legs.COXA_LENGTH + legs.FEMUR_LENGTH, atol=1e-6)
    # Middle legs point straight out sideways (mounting 90°).
    assert feet[1, 0] == pytest.approx(legs.COXA_POSITIONS[1, 0], abs=1e-6)
    assert feet[1, 1] > 0 and feet[4, 1] < 0


def test_alpha_positive_protracts_both_sides():
    q = jnp.zeros((6, 3)).at[:, 0].set(0.2)
    moved = (
        kinematics.forward_kinematics(q)[:, 0]
        - kinematics.forward_kinematics(jnp.zeros((6, 3)))[:, 0]
    )
    assert np.all(np.asarray(moved) > 0)


def test_out_of_reach_reports_error():
    far = jnp.asarray(legs.COXA_POSITIONS) + jnp.array([0.0, 0.0, -1.0])
    _, err = kinematics.inverse_kinematics(far)
    assert np.all(np.asarray(err) > 0.4)


def test_stability_margin_square():
    feet = jnp.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0], [0.0, 0.0], [0.0, 0.0]])
    four = jnp.array([1.0, 1, 1, 1, 0, 0])
    assert float(kinematic.stability_margin(feet, four)) == pytest.approx(1.0, abs=1e-6)
    # Shift the polygon so the origin lies 0.5 outside it.
    shifted = feet + jnp.array([1.5, 0.0])
    assert float(kinematic.stability_margin(shifted, four)) == pytest.approx(-0.5, abs=1e-6)
    two = jnp.array([1.0, 1, 0, 0, 0, 0])
    assert float(kinematic.stability_margin(feet, two)) == -1.0


def test_support_test_is_the_sign_of_the_stability_margin():
    # The fall detector's inside/outside test against the margin it replaces in the step:
    # random foot sets around the origin, random contacts (incl. < 3 feet), both sides of 0.
    rng = np.random.default_rng(3)
    n = 4000
    feet = rng.uniform(-0.4, 0.4, (n, 6, 2)).astype(np.float32) + rng.uniform(-0.3, 0.3, (n, 1, 2))
    contact = (rng.uniform(size=(n, 6)) < 0.6).astype(np.float32)
    feet, contact = jnp.asarray(feet, jnp.float32), jnp.asarray(contact)
    margin = np.asarray(jax.vmap(kinematic.stability_margin)(feet, contact))
    inside = np.asarray(jax.vmap(kinematic.supports_origin)(feet[..., 0], feet[..., 1], contact))
    clear = np.abs(margin) > 1e-5  # away from the boundary (float rounding, HULL_TOLERANCE)
    assert clear.mean() > 0.99 and 0.2 < inside.mean() < 0.8  # both cases well represented
    np.testing.assert_array_equal(inside[clear], margin[clear] >= 0)
    assert not inside[np.asarray(contact).sum(1) < 3].any()  # < 3 feet: never supported
    square = jnp.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0], [0, 0], [0, 0]])
    four = jnp.array([1.0, 1, 1, 1, 0, 0])
    assert bool(kinematic.supports_origin(square[:, 0], square[:, 1], four))
    edge = square + jnp.array([1.0, 0.0])  # the origin on the polygon's edge: closed polygon
    assert bool(kinematic.supports_origin(edge[:, 0], edge[:, 1], four))
    assert not bool(kinematic.supports_origin(edge[:, 0] + 1e-3, edge[:, 1], four))


def test_static_load_balances_weight():
    feet = jnp.array(
        [[0.4, 0.3], [0.0, 0.35], [-0.3, 0.3], [0.4, -0.3], [0.0, -0.35], [-0.3, -0.3]]
    )
    tripod = jnp.array([1.0, 0, 1, 0, 1, 0])
    f = np.asarray(kinematic.static_load(feet, tripod, 100.0))
    assert f.sum() == pytest.approx(100.0, rel=1e-5)
    assert np.all(f[[1, 3, 5]] == 0)
    moment = (f[:, None] * np.asarray(feet)).sum(0)
    np.testing.assert_allclose(moment, 0.0, atol=1e-3)


def test_start_posture_feet_on_ground(seed_params):
    state = kinematic.init(seed_params, __import__("walknet_jax").types.Config(), jax.random.key(0))
    sensors = kinematic.sense(seed_params, __import__("walknet_jax").types.Config(), state)
    np.testing.assert_allclose(sensors.foot_positions[:, 2], -0.2, atol=1e-5)
    assert float(sensors.contact.sum()) == 6.0
    assert float(sensors.load.sum()) == pytest.approx(legs.TOTAL_MASS * 9.81, rel=1e-4)
