"""Forward and inverse kinematics of the six 3-joint legs (pure JAX, differentiable).

Chain of leg k (see ``legs.py``): the α joint sits at ``COXA_POSITIONS[k]`` with a vertical axis;
the leg plane points at horizontal angle ``θ = MOUNT_YAW[k] − SIDE[k]·α`` (so α > 0 moves the foot
forward on both sides). In the leg plane, with radial coordinate ρ and height z relative to the
coxa: the coxa segment has length c (horizontal), the femur rises at angle β, the tibia points at
``β − π/2 + γ`` (γ = 0: tibia perpendicular to femur; γ > 0 extends).

All functions take arrays whose leading axis is the leg axis (6,), so they serve one hexapod;
vmap them for batches.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from walknet_jax import fastmath, legs

_EPS = 1e-6
_COS_MOUNT, _SIN_MOUNT = np.cos(legs.MOUNT_YAW), np.sin(legs.MOUNT_YAW)


def forward_kinematics(joint_angles: jnp.ndarray) -> jnp.ndarray:
    """Foot positions in the body frame.

    Args:
        joint_angles: (6, 3) α, β, γ per leg, rad.

    Returns:
        (6, 3) foot (tarsus tip) positions in the body frame, m.
    """
    alpha, beta, gamma = joint_angles[:, 0], joint_angles[:, 1], joint_angles[:, 2]
    c, f, t = legs.SEGMENT_LENGTHS
    tibia_angle = beta - jnp.pi / 2 + gamma
    heading = legs.MOUNT_YAW - legs.SIDE * alpha
    # cos / sin of the three angles as one (3, 6) array: batched on a CPU, XLA then computes
    # them in a vectorised loop of their own instead of per element of the (6, 3) stack below
    # (10 % of a kinematic control step; the same values bit for bit).
    angles = jnp.stack([beta, tibia_angle, heading])
    cos, sin = jnp.cos(angles), jnp.sin(angles)
    radial = c + f * cos[0] + t * cos[1]
    height = f * sin[0] + t * sin[1]
    offset = jnp.stack([radial * cos[2], radial * sin[2], height], axis=-1)
    return jnp.asarray(legs.COXA_POSITIONS) + offset


def knee_positions(joint_angles: jnp.ndarray) -> jnp.ndarray:
    """(6, 3) femur–tibia joint positions in the body frame, m (for drawing stick figures)."""
    alpha, beta = joint_angles[:, 0], joint_angles[:, 1]
    c, f, _ = legs.SEGMENT_LENGTHS
    radial = c + f * jnp.cos(beta)
    heading = legs.MOUNT_YAW - legs.SIDE * alpha
    offset = jnp.stack(
        [radial * jnp.cos(heading), radial * jnp.sin(heading), f * jnp.sin(beta)], axis=-1
    )
    return jnp.asarray(legs.COXA_POSITIONS) + offset


def inverse_kinematics(foot_positions: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Joint angles that put each foot at a body-frame position (knee-up solution).

    Targets out of reach are projected onto the reachable shell (femur–tibia distance clipped to
    [|f − t| + 1 mm, f + t − 1 mm]); the second output says by how much.

    Args:
        foot_positions: (6, 3) desired foot positions in the body frame, m.

    Returns:
        joint_angles: (6, 3) α, β, γ, rad.
        reach_error: (6,) distance the target lies outside the reachable shell, m (0 if reachable).
    """
    rel = foot_positions - jnp.asarray(legs.COXA_POSITIONS)
    alpha, beta, gamma, reach_error = _leg_angles(rel[:, 0], rel[:, 1], rel[:, 2])
    return jnp.stack([alpha, beta, gamma], axis=-1), reach_error


def joint_coordinates(x, y, z) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """``inverse_kinematics`` of feet at columns x, y, z ((6,) each): α, β, γ and the reach
    error, (6,) each — the same operations without a (6, 3) stack in or out.

    For the hot path (the kinematic body's ground constraint, the Stance-net), whose feet are
    columns already: on a CPU batch a (6, 3) stack and its column slices are element-by-element
    loops of their own. ``inverse_kinematics`` subtracts the coxa positions as one (6, 3) array
    and this function column by column: written as a call of this function it compiled, in
    some controller configurations, to other fused multiply-adds (Records 1 ulp apart between
    dense and specialised Configs, ``tests/controller/test_specialize.py``); both share
    ``_leg_angles``.
    """
    coxa = legs.COXA_POSITIONS
    return _leg_angles(x - coxa[:, 0], y - coxa[:, 1], z - coxa[:, 2])


def _leg_angles(rel_x, rel_y, height):
    """α, β, γ (rad) and reach error (m), (6,) each, of feet at (6,) coxa-relative x, y, z."""
    c, f, t = legs.SEGMENT_LENGTHS
    radial = jnp.sqrt(rel_x**2 + rel_y**2 + _EPS**2) - c
    dist = jnp.sqrt(radial**2 + height**2 + _EPS**2)
    lo, hi = abs(f - t) + 1e-3, f + t - 1e-3
    dist_c = jnp.clip(dist, lo, hi)
    reach_error = jnp.maximum(dist - hi, 0.0) + jnp.maximum(lo - dist, 0.0)
    cos_hip = jnp.clip((f**2 + dist_c**2 - t**2) / (2 * f * dist_c), -1 + 1e-7, 1 - 1e-7)
    cos_knee = jnp.clip((f**2 + t**2 - dist_c**2) / (2 * f * t), -1 + 1e-7, 1 - 1e-7)
    # The four angles as one atan2 of (4, 6) arrays (arccos x = atan2(√(1 − x²), x), as
    # fastmath.arccos): batched on a CPU, a vectorised loop of its own instead of per element
    # of a (6, 3) stack; the same values bit for bit. Rows: α / SIDE, the angle of the
    # foot direction rotated by −heading into the leg's mounting frame (= MOUNT_YAW − heading
    # wrapped to (−π, π], no explicit wrap needed); the femur's elevation; the hip angle; the
    # interior femur–tibia angle.
    ys = [_SIN_MOUNT * rel_x - _COS_MOUNT * rel_y, height]
    xs = [_COS_MOUNT * rel_x + _SIN_MOUNT * rel_y, radial]
    for v in (cos_hip, cos_knee):
        ys.append(jnp.sqrt(jnp.maximum((1.0 - v) * (1.0 + v), 0.0)))
        xs.append(v)
    angle = fastmath.atan2(jnp.stack(ys), jnp.stack(xs))
    alpha = legs.SIDE * angle[0]
    beta = angle[1] + angle[2]
    gamma = angle[3] - jnp.pi / 2
    return alpha, beta, gamma, reach_error


def default_stance_posture(foot_x: jnp.ndarray, foot_y: jnp.ndarray, height: float) -> jnp.ndarray:
    """(6, 3) joint angles with every foot on the ground at body-frame (x, y, −height)."""
    feet = jnp.stack([foot_x, foot_y, -height * jnp.ones_like(foot_x)], axis=-1)
    return inverse_kinematics(feet)[0]
