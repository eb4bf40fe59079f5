"""Stance-net on the MJX body (seed Sect. 3.1; Schmitz, Schneider, Schilling & Cruse 2008).

On a physical body the stance legs cannot be driven by a body model that moves the feet
kinematically; Walknet instead lets each stance joint follow the motion imposed by the other legs
(**positive velocity feedback**) and adds a small **propulsive** signal that sets the walking
speed; the levator–depressor joint β does **height control** by negative feedback, each leg acting
as a soft spring along the dorso-ventral axis.

For leg k with foot position ``p`` (body frame, FK of the sensed angles; the FK point is the
sole) and sensed joint velocities ``q̇_s``:

* Propulsion: a grounded foot must move in the body frame with ``v_f = −(v, 0, 0) − ω ẑ × p``
  (``v = params.velocity``, ``ω = params.yaw_rate``).
* Height: the leg's own body-height estimate ``h_k = −p_z`` is driven toward
  ``params.stance.body_height``: the foot's body-frame vertical velocity is
  ``v_z = height_gain·(h_k − h_des + s_k/K)``. The load term ``s_k`` (``leg_spring``;
  ``K = LEG_SPRING_STIFFNESS``) makes each leg the seed's soft spring along the dorso-ventral
  axis, so stiff servos with integral height control do not over-constrain the body: a loaded
  leg settles shorter, an unloaded stance leg extends (by up to ``SEARCH_DEPTH``) toward the
  ground. Only the non-planar part of the load excess is used (a planar height offset merely
  tilts a rigid body): at rest the loads are the least-norm static distribution and the body is
  level, instead of tilting toward its more loaded legs.
* Joint velocities ``q̇_prop`` that realise ``(v_f, v_z)`` exactly: α from the tangential
  component (only α moves the foot out of its leg plane), β and γ from the 2×2 Jacobian of the
  leg plane (radius ρ, height z). β therefore carries the height control and γ the radial
  motion, and γ's vertical side effect is compensated: with γ alone producing the radial
  motion, a foot moving 0.75 m/s along the body axis would also move up or down by up to
  0.1 m/s, which height control (10 /s) can only hold at a 1 cm error — front legs near their
  AEP and hind legs near their PEP then lengthen/shorten and the body pitches nose-up.
* The command is ``q̇ = vf·q̇_s + pg·(q̇_prop − q̇_s)`` for α and γ (positive velocity feedback,
  ``vf = velocity_feedback``, plus the propulsive command, ``pg = propulsion_gain``) and
  ``q̇_prop`` for β. With ``vf = 1`` (the seed's positive feedback of gain 1) the stationary joint
  velocity is exactly ``q̇_prop`` for any ``pg > 0``, and ``pg`` sets how fast a speed error is
  corrected (``pg = 1``: in one control step, i.e. a pure velocity command; small ``pg``:
  compliant legs that mostly follow the body). In general the stationary speed is
  ``pg/(1 − vf + pg)`` of the command, and the loop is stable for ``|vf − pg| < 1``.

The controller multiplies this output by the stance motivation and adds the gated Swing-net.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from walknet_jax import kinematics, legs
from walknet_jax.types import Config, Params, Sensors

#: Smallest |∂x/∂α| (m) and leg-plane Jacobian determinant (m²) used in divisions.
MIN_LEVER = 0.05
#: Stiffness of the emulated leg spring along the dorso-ventral axis, N/m: a leg carrying 30 N more
#: than its static share settles 5 mm shorter. Softer springs (2000 N/m) make the load → height →
#: load loop oscillate at the control rate (50 Hz load chatter of ±20 N at a height gain of 10 /s).
LEG_SPRING_STIFFNESS = 6000.0
#: A stance leg without ground contact extends by up to this much (searching for the ground), m.
SEARCH_DEPTH = 0.015
#: Use only the non-planar part of the load excess (see ``leg_spring``).
PLANAR_SPRING = True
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


def _solve3(m: jax.Array, b: jax.Array) -> jax.Array:
    """3×3 solve by the adjugate (no batched LAPACK call per hexapod)."""
    cof = jnp.cross(m[1], m[2]), jnp.cross(m[2], m[0]), jnp.cross(m[0], m[1])
    det = jnp.dot(m[0], cof[0])
    return jnp.stack(cof, axis=1) @ b / jnp.where(jnp.abs(det) > 1e-12, det, 1e-12)


def leg_spring(load: jax.Array, contact: jax.Array, feet: jax.Array) -> jax.Array:
    """(6,) load excess of each leg that its spring turns into shortening, N.

    Args:
        load: (6,) foot normal forces, N.
        contact: (6,) ground contact 0..1.
        feet: (6, 3) foot positions (x, y used), m.

    Returns:
        For legs in contact ``F_k − F̄`` (``F̄`` their mean) minus its least-squares plane
        ``a + b·x_k + c·y_k`` over the contacting feet (when ``PLANAR_SPRING``). A planar height
        offset only tilts a rigid body and changes no load, so only the non-planar part shares
        load (≥ 4 legs; with 3 or fewer the loads are statically determined and the term is 0);
        its zero is the least-norm static distribution ``F = a + b·x + c·y``, with the body
        level. Legs not in contact get ``−max(F̄, SEARCH_DEPTH·K)``: they extend toward the ground.
    """
    on = contact > 0.5
    n = jnp.maximum(jnp.sum(on), 1.0)
    mean = jnp.sum(jnp.where(on, load, 0.0)) / n
    excess = jnp.where(on, load - mean, -jnp.maximum(mean, SEARCH_DEPTH * LEG_SPRING_STIFFNESS))
    if not PLANAR_SPRING:
        return excess
    basis = jnp.stack([jnp.ones(6), feet[:, 0], feet[:, 1]]) * on[None, :]  # (3, 6)
    gram = basis @ basis.T + 1e-6 * jnp.eye(3)
    coef = _solve3(gram, basis @ excess)
    planar = coef @ jnp.stack([jnp.ones(6), feet[:, 0], feet[:, 1]])
    return jnp.where(on & (jnp.sum(on) >= 4), excess - planar, jnp.where(on, 0.0, excess))


def propulsive_velocities(
    params: Params, sensors: Sensors, body_velocity: jax.Array | None = None
) -> jax.Array:
    """(6, 3) joint velocities moving each grounded foot as the commanded body motion and
    height control require (see module docstring), rad/s.

    ``body_velocity`` (2,) (forward m/s, yaw rate rad/s; the controller's ``o_walk``-gated
    command) overrides ``(params.velocity, params.yaw_rate)`` when given.
    """
    q = sensors.joint_angles
    # Body frame (FK of the angles): the MJX body reports its feet in the levelled frame.
    p = kinematics.forward_kinematics(q)
    jac = leg_jacobian(q)
    if body_velocity is None:
        v, w = params.velocity, params.yaw_rate
    else:
        v, w = body_velocity[0], body_velocity[1]
    v_foot = jnp.stack([-v + w * p[:, 1], -w * p[:, 0]], axis=-1)  # (6, 2) horizontal
    # Height control: each leg a spring along the dorso-ventral axis.
    height_k = -p[:, 2]
    spring = leg_spring(sensors.load, sensors.contact, p) / LEG_SPRING_STIFFNESS
    v_z = params.stance.height_gain * (height_k - params.stance.body_height + spring)
    # α moves the foot tangentially, β and γ move it in the leg plane (radius ρ, height z):
    # α̇ from the tangential component; (β̇, γ̇) from the 2×2 leg-plane Jacobian, so that γ's
    # vertical side effect is compensated (det = −f·t·cos γ, never singular within the limits).
    col_a = jac[:, :2, 0]
    alpha_dot = jnp.sum(v_foot * col_a, -1) / jnp.maximum(jnp.sum(col_a**2, -1), MIN_LEVER**2)
    theta = legs.MOUNT_YAW - legs.SIDE * q[:, 0]
    radial = jnp.stack([jnp.cos(theta), jnp.sin(theta)], axis=-1)
    v_rho = jnp.sum(v_foot * radial, -1)
    drho_b, drho_g = jnp.sum(jac[:, :2, 1] * radial, -1), jnp.sum(jac[:, :2, 2] * radial, -1)
    dz_b, dz_g = jac[:, 2, 1], jac[:, 2, 2]
    det = drho_b * dz_g - drho_g * dz_b
    det = jnp.where(det >= 0, jnp.maximum(det, MIN_LEVER**2), jnp.minimum(det, -(MIN_LEVER**2)))
    beta_dot = (dz_g * v_rho - drho_g * v_z) / det
    gamma_dot = (drho_b * v_z - dz_b * v_rho) / det
    return jnp.stack([alpha_dot, beta_dot, gamma_dot], axis=-1)


def stance_joint_velocities(
    params: Params, cfg: Config, sensors: Sensors, body_velocity: jax.Array | None = None
) -> jax.Array:
    """Stance-net output on the MJX body, (6, 3) rad/s, for every leg (the controller gates it).

    Args:
        params: ``velocity``, ``yaw_rate``, ``stance.velocity_feedback`` (vf),
            ``stance.propulsion_gain`` (pg), ``stance.height_gain`` (1/s), ``stance.body_height``.
        cfg: unused (kept for the controller's calling convention).
        sensors: joint angles and velocities (6, 3), load and contact (6,) (leg-spring load
            sharing); the body-frame foot positions are recomputed by FK of the angles.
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
