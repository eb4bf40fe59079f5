"""Movement stage of ``walknet_step``: swing targets, Swing-/Stance-net commands, gating.

After the motivation units and the coordination rules have decided each leg's state and swing
target, this stage turns them into joint velocities (seed Sect. 3.1, 3.3, 4.2):

1. ``swing_target``: the Swing-net's target, the rule-4 AEP, replaced by the target of a
   treading-on-tarsus step (rule 6) while one runs, and by searching and the levator reflex
   where those are switched on (``rule6.py``, ``swing_reflexes.py``; off in the presets and
   compiled out for such Params, ``specialize.py``);
2. ``commands``: Swing-net and Stance-net velocities, each gated by its motivation unit (or by
   Hector's motor primitives, ``primitives.py``) and the leg unit, summed.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from walknet_jax import types as T
from walknet_jax.controller import motivation, primitives, rule6, stance_net, swing_net
from walknet_jax.controller import swing_reflexes as reflexes
from walknet_jax.types import Commands, Config, ControllerState, Params, Sensors


class SwingTarget(NamedTuple):
    """Where each swinging leg is driven, and the state of the reflexes that move it.

    Attributes:
        x: (6,) target x of the Swing-net, body frame, m.
        extra_depth: (6,) target depth below the usual swing target, m (< 0 lifts), or 0.
        lift_state: (6, 2) Swing-net 2/3 lift filters.
        swing_reflex: searching / levator-reflex state.
        rule6: rule-6 (treading-on-tarsus) state.
    """

    x: jnp.ndarray
    extra_depth: jnp.ndarray | float
    lift_state: jnp.ndarray
    swing_reflex: T.SwingReflexState
    rule6: T.Rule6State


def swing_target(
    params: Params,
    cfg: Config,
    state: ControllerState,
    sensors: Sensors,
    units: motivation.Units,
    leg_state: tuple,
    aep_target: jnp.ndarray,
    reflex: T.SwingReflexState,
    direction: jnp.ndarray,
) -> SwingTarget:
    """Swing-net target of each leg: the rule-4 AEP, a rule-6 step's, or a reflex's.

    Args:
        params: one hexapod's parameters (step ranges adapted, ``posture.adapted_swing``).
        cfg: static configuration (``rule6`` / ``swing_reflexes`` False compile them out).
        state: controller state of the previous step.
        sensors: what the body reports now.
        units: this step's updated motivation-unit outputs.
        leg_state: ``(swinging, time_in_state)``: (6,) new swing state 0/1 and (6,) int32
            control steps in it.
        aep_target: (6,) rule-4 swing target x, body frame, m.
        reflex: swing-reflex state after this step's levator sense.
        direction: () walking direction ±1 of the previous step's units.

    Returns:
        ``SwingTarget``.
    """
    swinging, time_in_state = leg_state
    dt = cfg.ctrl_dt
    foot_x = sensors.foot_positions[:, 0]
    o_swing = units.leg[T.SWING]
    lift_state = swing_net.lift_filters(state.lift_state, o_swing, params.swing, dt)
    x, extra_depth, r6_state = aep_target, 0.0, state.rule6
    if cfg.rule6 is not False:
        # Rule 6 (treading-on-tarsus, seed Sect. 4.2): at the end of a swing on the anterior
        # neighbour's tarsus, a short step opposite to the walking direction (rule6.py).
        o_fw, o_bw = units.o[T.FORWARD], units.o[T.BACKWARD]
        o_leg, o_tfw, o_tbw = units.leg[T.LEG], units.leg[T.TARGET_FW], units.leg[T.TARGET_BW]
        mp = params.motivation
        channel_rate = motivation.rate(dt, mp.channel_tau, mp.unit_dynamics)
        stimulus = rule6.tarsus_stimulus(
            sensors.foot_positions, sensors.contact, sensors.time, params.rule6, cfg
        )
        r6_in = rule6.channel_inputs(o_fw, o_bw, o_leg, params.rule6)
        r6_state, r6_trigger = rule6.update(
            state.rule6, params.rule6, state.swinging, swinging, stimulus, r6_in,
            channel_rate, foot_x, sensors.body_velocity[0], o_tfw, o_tbw, cfg,
        )  # fmt: skip
        lift_state = rule6.fresh_lift(lift_state, r6_trigger, params.rule6)  # TOT step lifts
        x = rule6.swing_target(r6_state, aep_target)
    if cfg.swing_reflexes is not False:
        # Searching and the levator reflex move the swing target (seed Sect. 3.1, 4.2); when
        # on they replace the rule-6 target. One Swing-net call on the selected
        # inputs (the same as selecting between two calls, at half the cost).
        reflex, reflex_x, reflex_depth = reflexes.swing_target(
            params.swing_reflex, reflex, swinging, time_in_state, foot_x, aep_target,
            direction, -(params.stance.body_height + params.swing.target_depth), dt,
        )  # fmt: skip
        reflexing = (params.swing_reflex.search_gain + params.swing_reflex.levator_gain) > 0
        x = jnp.where(reflexing, reflex_x, x)
        extra_depth = jnp.where(reflexing, reflex_depth, 0.0)
    return SwingTarget(x, extra_depth, lift_state, reflex, r6_state)


def commands(
    params: Params,
    cfg: Config,
    sensors: Sensors,
    o_walk: jnp.ndarray,
    units: motivation.Units,
    swinging: jnp.ndarray,
    target: SwingTarget,
) -> Commands:
    """Swing-net and Stance-net joint velocities, gated and summed (seed Sect. 3.1, 3.3).

    Args:
        params: one hexapod's parameters (step ranges adapted, ``posture.adapted_swing``).
        cfg: static configuration.
        sensors: what the body reports now.
        o_walk: () walk unit output of the previous step (scales the Stance-net's speed).
        units: this step's updated motivation-unit outputs.
        swinging: (6,) new swing state 0/1 (legs in stance share the body's propulsion).
        target: ``swing_target``.

    Returns:
        ``Commands``: (6, 3) joint velocities, rad/s; (6,) swing and stance gates; (3,) body
        velocity command, m/s and rad/s.
    """
    o_swing, o_stance, o_leg = units.leg[T.SWING], units.leg[T.STANCE], units.leg[T.LEG]
    qdot_swing = swing_net.swing_velocities(
        sensors.joint_angles, target.x, o_swing, target.lift_state, params.swing,
        params.stance.body_height, cfg, extra_depth=target.extra_depth,
    )  # fmt: skip
    n_stance = jnp.sum((1.0 - swinging) * params.leg_mask)
    body_velocity = stance_net.body_velocity_command(params, o_walk, n_stance)
    qdot_stance = stance_net.stance_velocities(sensors, body_velocity, params, cfg)
    # Each procedure runs with its motivation unit (seed Sect. 3.3) or its motor primitives.
    run_swing, run_stance = o_swing, o_stance
    if T.n_units(cfg) > T.N_BASE_UNITS:
        run_swing, run_stance = primitives.movement_gates(
            units.leg, params.motivation.primitive_gating, cfg
        )
    gate_swing = (run_swing * o_leg)[:, None]
    gate_stance = (run_stance * o_leg)[:, None]
    return Commands(
        joint_velocities=gate_swing * qdot_swing + gate_stance * qdot_stance,
        swing=o_swing * o_leg,
        stance=o_stance * o_leg,
        body_velocity=body_velocity,
    )
