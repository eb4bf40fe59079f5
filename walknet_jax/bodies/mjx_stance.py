"""Stance-net on the MJX body (seed Sect. 3.1; Schmitz, Schneider, Schilling & Cruse 2008).

On a physical body the stance legs cannot be driven by a body model that moves the feet
kinematically; Walknet instead lets each stance joint follow the motion imposed by the other legs
(**positive velocity feedback**) and adds a small **propulsive** signal that sets the walking
speed; the levator–depressor joint β does **height control** by negative feedback, each leg acting
as a soft spring along the dorso-ventral axis.

For leg k with foot position ``p`` (body frame) and sensed joint velocities ``q̇_s``:

* Propulsion: a grounded foot must move in the body frame with ``v_f = −(v, 0, 0) − ω ẑ × p``
  (``v = params.velocity``, ``ω = params.yaw_rate``).
* Height (β): the leg's own body-height estimate ``h_k = −p_z + r_foot`` is driven toward
  ``params.stance.body_height``: the foot's body-frame vertical velocity
  ``v_z = height_gain·(h_k − h_des + (F_k − F̄)/K)`` is produced by β alone,
  ``β̇ = v_z / (∂z/∂β)``. The load term (``F_k`` the leg's load, ``F̄`` the mean load of the
  legs in contact, ``K = LEG_SPRING_STIFFNESS``) makes each leg the seed's soft spring: at rest a
  leg is ``(F_k − F̄)/K`` shorter than the set point, so stiff servos with integral height
  control do not over-constrain the body (an unloaded stance leg extends until it bears load).
* α and γ produce the horizontal foot velocity ``v_f − (∂p_xy/∂β)·β̇`` (the β motion's radial
  side effect is compensated): α moves the foot tangentially, γ radially (their Jacobian
  columns are orthogonal in the horizontal plane), giving ``q̇_prop``. The command is

  ``q̇ = vf·q̇_s + pg·(q̇_prop − q̇_s)``  with ``vf = velocity_feedback``, ``pg = propulsion_gain``.

  With ``vf = 1`` (the seed's positive feedback of gain 1) the stationary joint velocity is
  exactly ``q̇_prop`` for any ``pg > 0``, and ``pg`` sets how fast a speed error is corrected
  (``pg = 1``: in one control step, i.e. a pure velocity command; small ``pg``: compliant legs
  that mostly follow the body). In general the stationary speed is ``pg/(1 − vf + pg)`` of the
  command, and the loop is stable for ``|vf − pg| < 1``.

The controller multiplies this output by the stance motivation and adds the gated Swing-net.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from walknet_jax import legs
from walknet_jax.bodies.mjx_body import FOOT_RADIUS
from walknet_jax.types import Config, Params, Sensors

#: Smallest |∂z/∂β| and |∂ρ/∂γ| used in the divisions (avoids singular postures), m.
MIN_LEVER = 0.05
#: Stiffness of the emulated leg spring along the dorso-ventral axis, N/m: a leg carrying 20 N more
#: than the mean of the loaded legs settles 1 cm shorter, an unloaded one 1 cm longer.
LEG_SPRING_STIFFNESS = 2000.0
#: Saturation of the stance joint velocities, rad/s.
MAX_STANCE_SPEED = 4.0


def leg_jacobian(joint_angles: jax.Array) -> jax.Array:
    """Analytic Jacobian of ``kinematics.forward_kinematics`` per leg.

    Args:
        joint_angles: (6, 3) α, β, γ, rad.

    Returns:
        (6, 3, 3) ``J[k, i, j] = ∂p_i/∂q_j`` (foot position i = x, y, z; joint j = α, β, γ), m/rad.
    """
    alpha, beta, gamma = joint_angles[:, 0], joint_angles[:, 1], joint_angles[:, 2]
    c, f, t = legs.SEGMENT_LENGTHS
    phi = beta - jnp.pi / 2 + gamma  # tibia angle in the leg plane
    rho = c + f * jnp.cos(beta) + t * jnp.cos(phi)  # radial foot distance from the α axis
    theta = legs.MOUNT_YAW - legs.SIDE * alpha  # leg-plane heading
    ct, st = jnp.cos(theta), jnp.sin(theta)
    zero = jnp.zeros_like(rho)
    # α turns the leg plane: dθ/dα = −SIDE.
    d_alpha = jnp.stack([legs.SIDE * rho * st, -legs.SIDE * rho * ct, zero], axis=-1)
    drho_b = -f * jnp.sin(beta) - t * jnp.sin(phi)
    d_beta = jnp.stack([drho_b * ct, drho_b * st, f * jnp.cos(beta) + t * jnp.cos(phi)], axis=-1)
    drho_g = -t * jnp.sin(phi)
    d_gamma = jnp.stack([drho_g * ct, drho_g * st, t * jnp.cos(phi)], axis=-1)
    return jnp.stack([d_alpha, d_beta, d_gamma], axis=-1)


def _safe(x: jax.Array) -> jax.Array:
    return jnp.where(x >= 0, jnp.maximum(x, MIN_LEVER), jnp.minimum(x, -MIN_LEVER))


def propulsive_velocities(
    params: Params, sensors: Sensors, body_velocity: jax.Array | None = None
) -> jax.Array:
    """(6, 3) joint velocities moving each grounded foot as the commanded body motion requires,
    with β doing height control only (see module docstring), rad/s.

    ``body_velocity`` (2,) (forward m/s, yaw rate rad/s; the controller's ``o_walk``-gated
    command) overrides ``(params.velocity, params.yaw_rate)`` when given.
    """
    q, p = sensors.joint_angles, sensors.foot_positions
    jac = leg_jacobian(q)
    if body_velocity is None:
        v, w = params.velocity, params.yaw_rate
    else:
        v, w = body_velocity[0], body_velocity[1]
    v_foot = jnp.stack([-v + w * p[:, 1], -w * p[:, 0]], axis=-1)  # (6, 2) horizontal
    # Height control (β): each leg a spring along the dorso-ventral axis.
    height_k = -p[:, 2] + FOOT_RADIUS
    mean_load = jnp.sum(sensors.load) / jnp.maximum(jnp.sum(sensors.contact), 1.0)
    spring = (sensors.load - mean_load) / LEG_SPRING_STIFFNESS
    v_z = params.stance.height_gain * (height_k - params.stance.body_height + spring)
    beta_dot = v_z / _safe(jac[:, 2, 1])
    v_xy = v_foot - jac[:, :2, 1] * beta_dot[:, None]
    # α: tangential, γ: radial (orthogonal Jacobian columns in the horizontal plane), so each
    # is the projection of the wanted velocity on its own column.
    col_a, col_g = jac[:, :2, 0], jac[:, :2, 2]
    alpha_dot = jnp.sum(v_xy * col_a, -1) / jnp.maximum(jnp.sum(col_a**2, -1), MIN_LEVER**2)
    gamma_dot = jnp.sum(v_xy * col_g, -1) / jnp.maximum(jnp.sum(col_g**2, -1), MIN_LEVER**2)
    return jnp.stack([alpha_dot, beta_dot, gamma_dot], axis=-1)


def stance_joint_velocities(
    params: Params, cfg: Config, sensors: Sensors, body_velocity: jax.Array | None = None
) -> jax.Array:
    """Stance-net output on the MJX body, (6, 3) rad/s, for every leg (the controller gates it).

    Args:
        params: ``velocity``, ``yaw_rate``, ``stance.velocity_feedback`` (vf),
            ``stance.propulsion_gain`` (pg), ``stance.height_gain`` (1/s), ``stance.body_height``.
        cfg: unused (kept for the controller's calling convention).
        sensors: joint angles and velocities (6, 3), foot positions (6, 3), load and contact (6,)
            (leg-spring load sharing).
        body_velocity: optional (2,) commanded forward speed (m/s) and yaw rate (rad/s), e.g. the
            controller's ``stance_net.body_velocity_command`` (gated by the walk unit); default
            ``(params.velocity, params.yaw_rate)``.

    Returns:
        (6, 3) α̇, β̇, γ̇: α and γ ``vf·q̇_s + pg·(q̇_prop − q̇_s)``; β height control.
    """
    del cfg
    prop = propulsive_velocities(params, sensors, body_velocity)
    vf, pg = params.stance.velocity_feedback, params.stance.propulsion_gain
    measured = sensors.joint_velocities
    feedback = vf * measured + pg * (prop - measured)
    out = jnp.stack([feedback[:, 0], prop[:, 1], feedback[:, 2]], axis=-1)
    return jnp.clip(out, -MAX_STANCE_SPEED, MAX_STANCE_SPEED)
