"""Swing-nets 1, 2 and 3 (seed Sect. 3.1): joint-velocity controllers toward the AEP.

All three are negative-feedback controllers of α, β, γ toward the joint angles of the swing
target (AEP x from the Target-net, the default lateral foot position, and a point
``target_depth`` below the ground so that the foot touches down). They differ in how the leg is
lifted:

1. β gets crosstalk from α: lift proportional to the protraction velocity (α̇ > 0). A backward
   swing retracts α, so the foot is not lifted (seed: net 1 "cannot directly be used for
   backward walking"; the ``backward`` scenario shows the dragging foot).
2. β has an antagonistic element: the difference of a fast and a slow low-pass filter of the
   swing motivation (excitation then delayed inhibition) raises the leg first, then lowers it;
   independent of α, so it works backward too.
3. Hector's version: a high-pass filter of the swing motivation drives the β controller.

Velocities saturate at ``max_speed``; the swing duration is then set by the distance to travel
and roughly independent of walking speed (insects: yes).
"""

from __future__ import annotations

import jax.numpy as jnp

from walknet_jax import kinematics
from walknet_jax.types import Config, SwingParams


def _bump_peak(tau_fast: jnp.ndarray, tau_slow: jnp.ndarray) -> jnp.ndarray:
    """Peak of ``exp(−t/τs) − exp(−t/τf)``, the step response of fast-minus-slow low-pass filters."""
    t_peak = jnp.log(tau_slow / tau_fast) * tau_fast * tau_slow / (tau_slow - tau_fast)
    return jnp.exp(-t_peak / tau_slow) - jnp.exp(-t_peak / tau_fast)


def target_angles(
    aep_target_x: jnp.ndarray,
    swing: SwingParams,
    body_height: jnp.ndarray,
    extra_depth: jnp.ndarray | float = 0.0,
):
    """(6, 3) joint angles of the swing target (AEP below the ground by ``target_depth``).

    ``extra_depth`` (() or (6,), m) lowers the target further (searching; < 0 raises it, the
    levator reflex; ``swing_reflexes.py``).
    """
    z = -(body_height + swing.target_depth + extra_depth) * jnp.ones(6)
    target = jnp.stack([aep_target_x, swing.foot_y, z], axis=-1)
    return kinematics.inverse_kinematics(target)[0]


def lift_filters(lift_state: jnp.ndarray, o_swing: jnp.ndarray, swing: SwingParams, dt: float):
    """Advance the two low-pass filters of the swing motivation, (6, 2) → (6, 2)."""
    rate = jnp.minimum(dt / swing.lift_tau, 1.0)
    return lift_state + rate[None, :] * (o_swing[:, None] - lift_state)


def swing_velocities(
    joint_angles: jnp.ndarray,
    aep_target_x: jnp.ndarray,
    o_swing: jnp.ndarray,
    lift_state: jnp.ndarray,
    swing: SwingParams,
    body_height: jnp.ndarray,
    cfg: Config,
    extra_depth: jnp.ndarray | float = 0.0,
) -> jnp.ndarray:
    """Desired joint velocities of a swinging leg (before gating by its swing unit), (6, 3).

    Args:
        joint_angles: (6, 3) current angles, rad.
        aep_target_x: (6,) swing target x, m.
        o_swing: (6,) swing unit outputs (drive the lift elements of nets 2 and 3).
        lift_state: (6, 2) low-pass states of o_swing (fast, slow).
        swing: Swing-net parameters.
        body_height: () desired body height, m.
        cfg: ``cfg.swing_net`` selects the net.
        extra_depth: () or (6,) the target lies this much lower still (``target_angles``), m.

    Returns:
        (6, 3) rad/s.
    """
    error = target_angles(aep_target_x, swing, body_height, extra_depth) - joint_angles
    if cfg.swing_net == 2:
        # Antagonistic element: fast excitation minus slow inhibition of the swing motivation
        # raises the β reference first and lowers it again (peak offset = swing.lift, rad).
        bump = jnp.maximum(lift_state[:, 0] - lift_state[:, 1], 0.0)
        error = error.at[:, 1].add(swing.lift * bump / _bump_peak(*swing.lift_tau))
    elif cfg.swing_net == 3:
        # Hector: a rectified high-pass filter of the swing motivation (τ = lift_tau[1]) in the
        # β controller (offset = swing.lift at swing onset, decaying).
        error = error.at[:, 1].add(swing.lift * jnp.maximum(o_swing - lift_state[:, 1], 0.0))
    qdot = jnp.clip(swing.gain[None, :] * error, -swing.max_speed, swing.max_speed)
    if cfg.swing_net == 1:
        # β crosstalk from α: lifts the leg while α protracts (seed Sect. 3.1, "during the
        # forward directed movement of the α-joint"), so not in a backward swing.
        lift = swing.crosstalk * jnp.maximum(qdot[:, 0], 0.0)
        qdot = qdot.at[:, 1].add(lift)
    return jnp.clip(qdot, -swing.max_speed, swing.max_speed)
