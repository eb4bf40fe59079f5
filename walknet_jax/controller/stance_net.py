"""Stance-net and height control (seed Sect. 3.1, DESIGN §4.4).

Kinematic body: the stance feet stay fixed on the ground while the body moves with the commanded
velocity and yaw rate — the kinematic body model of Walknet (reference notes §1.7), optionally
slower with more legs on the ground (``leg_speed_coupling``). The joint velocities that keep a
foot fixed follow from inverse kinematics of the foot's next body-frame position,
``q̇ = (IK(p′) − q) / dt`` (as Hector's stance primitive). Height control is a negative-feedback
term on the foot's z (each leg a soft spring along the dorso-ventral axis keeping body height).

MJX body: α and γ by positive velocity feedback plus a propulsive command, β by height control;
implemented with the physics body in ``bodies/mjx_stance.py``.
"""

from __future__ import annotations

import jax.numpy as jnp

from walknet_jax import kinematics
from walknet_jax.types import Config, Params, Sensors


def body_velocity_command(params: Params, o_walk: jnp.ndarray, n_stance: jnp.ndarray):
    """(2,) forward speed (m/s) and yaw rate (rad/s) the stance legs should produce.

    With ``leg_speed_coupling = c`` the speed is ``v·(1 + c·(4 − n_stance)/4)``, a first-order
    model of Walknet's body model, which moves faster with fewer legs on the ground (reference
    notes §1.7: 0.34 mm/iteration with 6 legs vs 0.50 with 3–4). The factor scales the yaw rate
    as well (the whole body motion), so that the turning radius ``v/ω`` of curve walking does
    not depend on how many legs are on the ground.
    """
    factor = 1.0 + params.stance.leg_speed_coupling * (4.0 - n_stance) / 4.0
    return o_walk * jnp.stack([params.velocity * factor, params.yaw_rate * factor])


def kinematic_stance_velocities(
    sensors: Sensors, body_velocity: jnp.ndarray, params: Params, cfg: Config
) -> jnp.ndarray:
    """Joint velocities that keep each foot fixed in the world while the body moves, (6, 3).

    Args:
        sensors: current joint angles and body-frame foot positions.
        body_velocity: (2,) commanded forward speed (m/s) and yaw rate (rad/s).
        params: ``stance.body_height`` and ``stance.height_gain`` (height control).
        cfg: ``cfg.ctrl_dt``.

    Returns:
        (6, 3) rad/s, for every leg (the controller gates it by the stance unit).
    """
    dt = cfg.ctrl_dt
    dx, dyaw = body_velocity[0] * dt, body_velocity[1] * dt
    p = sensors.foot_positions
    # The body translates by dx along its x and turns by dyaw: feet move the opposite way.
    # (Column by column, without (6, 3) stacks: those are slow loops on a CPU batch.)
    shifted_x, shifted_y = p[:, 0] - dx, p[:, 1]
    c, s = jnp.cos(-dyaw), jnp.sin(-dyaw)
    x = c * shifted_x - s * shifted_y
    y = s * shifted_x + c * shifted_y
    # Height control: negative feedback of foot z toward −body_height.
    z_error = -params.stance.body_height - p[:, 2]
    z = p[:, 2] + jnp.minimum(params.stance.height_gain * dt, 1.0) * z_error
    alpha, beta, gamma, _ = kinematics.joint_coordinates(x, y, z)
    return (jnp.stack([alpha, beta, gamma], axis=-1) - sensors.joint_angles) / dt


def stance_velocities(
    sensors: Sensors, body_velocity: jnp.ndarray, params: Params, cfg: Config
) -> jnp.ndarray:
    """Stance-net output for the configured body, (6, 3) rad/s."""
    if cfg.body == "mjx":
        from walknet_jax.bodies import mjx_stance

        return mjx_stance.stance_joint_velocities(params, cfg, sensors, body_velocity)
    return kinematic_stance_velocities(sensors, body_velocity, params, cfg)
