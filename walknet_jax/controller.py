"""``walknet_step``: one control step of Walknet for one hexapod (seed Sect. 3, DESIGN §4).

A readable pipeline of stages, each a pure function of its inputs:

1. read the motivation units (walk/stand, forward/backward, leg, swing, stance, targets);
2. Target-net memories (fw/bw AEP and PEP) and the walking direction;
3. PEP sensor against last step's shifted threshold (the one-step lag of Walknet, reference
   notes §1.4) and ground contact after the minimum swing time;
4. motivation-unit update (low-pass or instantaneous units, WTA, Hector's swing starters) →
   new swing/stance state and timers (control steps, ``clock.py``);
5. coordination rules 1–3, 5, middle-leg influence → PEP shifts for the next step, gated by
   their channel units; rule 4 → swing targets;
6. Swing-net and Stance-net, each gated by its motivation unit (or Hector's motor primitives,
   ``primitives.py``), summed into joint velocities.

The controller sees the world only through ``Sensors``, so it can be driven open-loop with
scripted sensor streams.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import (
    channels,
    clock,
    gates,
    motivation,
    pep,
    posture,
    primitives,
    rule6,
    rules,
    stance_net,
    swing_net,
    target_net,
)
from walknet_jax import swing_reflexes as reflexes
from walknet_jax import types as T
from walknet_jax.types import Commands, Config, ControllerState, Params, Sensors

#: (N_RULES, 1, 1) masks of the rule-4 and middle-leg rows of the channel arrays.
_RULE4_ROW = (np.asarray(T.RULE_NAMES) == "rule4")[:, None, None]
_MIDDLE_LEG_ROW = (np.asarray(T.RULE_NAMES) == "middle_leg")[:, None, None]


def init_controller(params: Params, cfg: Config, key: jax.Array | None = None) -> ControllerState:
    """Controller state of a walking hexapod with every leg in stance at its start posture.

    ``key`` (a raw (2,) uint32 PRNG key; default ``jax.random.PRNGKey(0)``) seeds the PEP
    jitter (``RuleParams.pep_jitter``; unused while it is 0).

    A negative velocity command starts it walking backward: backward and target_bw units on,
    the backward rules' channels open and the swing targets at the bw AEPs.
    """
    params = posture.adapt(params)  # step ranges of the remaining legs (amputation)
    n = T.n_units(cfg)
    activation = jnp.asarray(motivation.initial_activation(n=n), dtype=jnp.float32)
    present = params.leg_mask
    leg_idx = T.N_GLOBAL_UNITS + T.LEG * 6 + jnp.arange(6)
    activation = activation.at[leg_idx].set(present)
    backward = params.velocity < 0
    swapped = jnp.asarray(motivation.initial_activation(backward=True, n=n), dtype=jnp.float32)
    activation = jnp.where(backward, swapped.at[leg_idx].set(present), activation)
    direction = jnp.where(backward, -1.0, 1.0)
    if cfg is not None and cfg.rule_edges:  # sparse channels (channels.py)
        channel = channels.init_channels(params.rules, direction, cfg.rule_edges)
    else:
        masks = rules.edge_masks(rules.rules_for_direction(params.rules, direction))
        channel = masks * (1.0 - params.rules.channel_inhibition[:, None, None])
    dt = (cfg if cfg is not None else Config()).ctrl_dt
    return ControllerState(
        activation=activation,
        channel=channel.astype(jnp.float32),
        swinging=jnp.zeros(6),
        time_in_state=jnp.asarray(clock.long_ago(dt)),
        pep_shift=jnp.zeros(6),
        aep_target=jnp.where(backward, params.swing.aep_x_bw, params.swing.aep_x_fw),
        lift_state=jnp.zeros((6, 2)),
        swing_reflex=reflexes.init_state(),
        rule6=rule6.init_state(params.rule6, present, dt),
        noise_key=jax.random.PRNGKey(0) if key is None else key,
        pep_offset=jnp.zeros(6),
        starter=jnp.zeros(6, jnp.int32),
        pep_margin=jnp.full(6, -1.0),
    )


def as_step_counts(state: ControllerState) -> ControllerState:
    """``state`` with every timer as int32 control steps (``clock.py``).

    A start state built outside ``init_controller`` may hold whole step counts as floats (a
    ``jnp.where(swing, 0.0, timer)`` promotes the int32 timer to float32); the scan carry needs
    the controller's own dtype.
    """
    steps = lambda x: jnp.round(x).astype(jnp.int32)
    return state.replace(
        time_in_state=steps(state.time_in_state),
        rule6=state.rule6.replace(timer=steps(state.rule6.timer)),
        swing_reflex=state.swing_reflex.replace(timer=steps(state.swing_reflex.timer)),
        starter=steps(state.starter),
    )


def early_swing(swinging, time_in_state, mp: T.MotivationParams, cfg: Config) -> jnp.ndarray:
    """(6,) 1 where a leg is in the first ``steps(min_swing_time)`` steps of its swing.

    Ground contact is ignored there, so a swing lasts at least ``min_swing_time``. Read from the
    previous step's state: this step is swing step ``time_in_state + 1`` if the swing goes on
    (the onset step is step 0); 0.2 s: contact is ignored in swing steps 1 … 19 and may end the
    swing from step 20.
    """
    step = time_in_state + 1
    return swinging * clock.before(step, mp.min_swing_time, cfg.ctrl_dt, cfg)


def _channel_drive(masks, o_direction, o_target, both, missing_middle) -> jnp.ndarray:
    """(N_RULES, 6, 6) drive of one walking direction's channels (its edges ``masks``)."""
    drive = o_direction * both
    # Channel order: rules 1, 2, 3, 4, 5, middle-leg influence (types.RULE_NAMES). Rows chosen
    # by constant masks, not stacked: a stack in this (batch, 6, 6, 6) fusion is slow on CPU.
    base = jnp.where(_RULE4_ROW, o_target[None, :] * both, drive)
    base = jnp.where(_MIDDLE_LEG_ROW, drive * missing_middle[None, :], base)
    return masks * base


def channel_inputs(o_forward, o_backward, o_leg, o_target_fw, o_target_bw, params: Params):
    """Inputs of the coordination-channel units, (N_RULES, 6, 6).

    The channels of the forward rules' edges are driven by the forward unit, those of the
    backward rules' edges (front↔hind mirrored, ``rules.backward_rules``) by the backward unit
    (seed Sect. 3.3, Fig. 4: the fw/bw units select the coordination influences). A channel
    requires both legs' leg units; rule 4 channels are driven by the receiver's target_fw
    (target_bw) unit; the middle-leg channel opens only when the middle leg of that side is
    missing. ``rules.channel_inhibition`` is an inhibitory input per rule (curve walking
    silences rule 4 this way, seed Sect. 4). In forward walking the backward terms are exactly
    0, so the inputs equal those of the forward-only network.
    """
    both = o_leg[:, None] * o_leg[None, :]
    missing_middle = pep.middle_leg_missing(params.leg_mask)
    masks_fw = rules.edge_masks(params.rules)
    masks_bw = rules.edge_masks(rules.backward_rules(params.rules))
    fw = _channel_drive(masks_fw, o_forward, o_target_fw, both, missing_middle)
    bw = _channel_drive(masks_bw, o_backward, o_target_bw, both, missing_middle)
    return fw + bw - params.rules.channel_inhibition[:, None, None]


def prepare(params: Params, cfg: Config) -> dict:
    """Loop-invariant values of ``walknet_step`` that depend on Params only (static Config).

    The per-edge rule tables of ``Config.rule_edges`` (``channels.edge_tables``) and the
    gathered motivation weights of ``Config.motivation_connections``; empty for the dense
    Config. ``rollout.simulate`` computes it once per rollout, outside the time scan, and
    passes it to every step (gathers inside the scan are not hoisted by XLA on CPU). Always
    holds ``"swing"``, the Swing-net/Target-net parameters with the step ranges adapted to the
    leg mask (``posture.adapted_swing``; ``params.swing`` itself for the intact body).
    """
    out = {"swing": posture.adapted_swing(params)}
    n = T.n_units(cfg)
    if cfg.rule_edges:
        out["edges"] = channels.edge_tables(params, cfg.rule_edges)
    if cfg.motivation_connections and cfg.motivation_weights is None:
        out["weights"] = motivation.gather_weights(
            params.motivation.weights, cfg.motivation_connections, n
        )
    elif not cfg.motivation_connections and n < T.N_UNITS:
        out["weights"] = params.motivation.weights[:n, :n]
    return out


def walknet_step(
    params: Params,
    cfg: Config,
    state: ControllerState,
    sensors: Sensors,
    prepared: dict | None = None,
) -> tuple[ControllerState, Commands]:
    """One control step (``cfg.ctrl_dt``) of the Walknet controller.

    Args:
        params: one hexapod's parameters (no batch axes).
        cfg: static configuration.
        state: controller state of the previous step.
        sensors: what the body reports now.
        prepared: ``prepare(params, cfg)``, if already computed (else computed here).

    Returns:
        (new controller state, commands to the body).
    """
    dt = cfg.ctrl_dt
    prepared = prepare(params, cfg) if prepared is None else prepared
    params = params.replace(swing=prepared["swing"])  # posture after amputation (posture.py)
    mp = params.motivation

    # 1. Motivation-unit outputs.
    o = motivation.outputs(state.activation)
    o_walk, o_forward, o_backward = o[T.WALK], o[T.FORWARD], o[T.BACKWARD]
    leg_o = motivation.leg_outputs(state.activation)
    direction = jnp.where(o_forward >= o_backward, 1.0, -1.0)

    # 2. Target-net memories (fw / bw), seed Sect. 3.1.
    aep_x, pep_x = target_net.memories(leg_o[T.TARGET_FW], leg_o[T.TARGET_BW], params.swing)
    foot_x = sensors.foot_positions[:, 0]

    # 3. Sensors into the swing/stance units: PEP threshold (last step's shifts, one-step lag)
    #    and ground contact, ignored in the first steps(min_swing_time) steps of a swing, so a
    #    swing lasts at least that many steps (clock.py).
    shift = state.pep_shift + state.pep_offset  # rules + step-to-step jitter (pep.py)
    threshold = pep.pep_threshold(pep_x, state.aep_target, shift, direction, params.rules)
    beyond_pep = pep.pep_sensor(foot_x, threshold, direction, cfg, state.pep_margin)
    touchdown = sensors.contact * (1.0 - early_swing(state.swinging, state.time_in_state, mp, cfg))
    # Levator reflex (seed Sect. 4.2): a contact at the front of a swinging leg is an obstacle,
    # not ground, and does not end the swing (swing_reflexes.py; off in the presets).
    # Config.swing_reflexes / Config.rule6 = False compile them out (specialize.py: only where
    # their gains are 0, which switches them off exactly).
    reflex = state.swing_reflex
    if cfg.swing_reflexes is not False:
        reflex, obstacle = reflexes.levator_sense(
            params.swing_reflex, reflex, state.swinging, sensors, state.aep_target, direction, dt
        )
        touchdown = touchdown * (1.0 - obstacle)
    n = T.n_units(cfg)
    inputs = motivation.command_inputs(params.velocity, params.leg_mask, n=n)
    sensor = motivation.sensor_inputs(beyond_pep, touchdown, mp.sensor_gain, mp.sensor_weights, n)
    inputs = inputs + sensor
    if cfg.rule6 is not False:
        inputs = inputs + rule6.motivation_inputs(state.rule6, params.rule6, dt, n)  # TOT pulse

    # 4. Update of the whole network (low-pass or instantaneous units, motivation.py) and the
    #    phasic swing starters (primitives.py); swing state = swing output > stance output.
    weights = prepared.get("weights", mp.weights)
    connections = cfg.motivation_connections
    activation = motivation.update(
        state.activation, weights, mp.bias[:n], mp.tau[:n], inputs, dt, connections,
        "weights" in prepared, cfg.motivation_weights, mp.unit_dynamics,
    )  # fmt: skip
    starter = state.starter
    if n > T.N_BASE_UNITS:
        activation, starter = primitives.starter(activation, starter, mp.starter_window, cfg)
    new_leg_o = motivation.leg_outputs(activation)
    o_swing, o_stance, o_leg = new_leg_o[T.SWING], new_leg_o[T.STANCE], new_leg_o[T.LEG]
    if cfg.soft and not cfg.straight_through:
        swinging = gates.above(o_swing - o_stance, cfg, 0.1)
    else:  # hard, or hard with the sub-step event derivative (straight-through, gates.py)
        was = leg_o[T.SWING] - leg_o[T.STANCE]
        swinging = gates.crossing(o_swing - o_stance, was, cfg, 0.1) * params.leg_mask
    changed = jnp.abs(swinging - state.swinging) > 0.5
    time_in_state = jnp.where(changed, 0, state.time_in_state + 1)  # steps (clock.py)
    noise_key, pep_offset = state.noise_key, state.pep_offset
    if cfg.pep_jitter is not False:  # step-to-step variability (pep.py; 0 in the presets)
        noise_key, pep_offset = pep.jitter(
            noise_key, pep_offset, params.rules.pep_jitter, state.swinging, swinging
        )

    # 5. Coordination channels (seed Sect. 3.3) and rules (Sect. 3.2): dense (N_RULES, 6, 6),
    #    or only the edges of Config.rule_edges (channels.py; same shifts, fewer units).
    channel_rate = motivation.rate(dt, mp.channel_tau, mp.unit_dynamics)
    new_o = motivation.outputs(activation)
    o_fw, o_bw = new_o[T.FORWARD], new_o[T.BACKWARD]
    o_tfw, o_tbw = new_leg_o[T.TARGET_FW], new_leg_o[T.TARGET_BW]
    rel_load = pep.relative_load(sensors.load, params.leg_mask)
    if cfg.rule_edges:
        edges, tables = cfg.rule_edges, prepared["edges"]
        drive = channels.channel_inputs(o_fw, o_bw, o_leg, o_tfw, o_tbw, tables, edges)
        channel = motivation.step(state.channel, drive, channel_rate)
        gated = motivation.outputs(channel) * tables["gain"]
        coact = channels.coactivation(tables, direction)
        load_signal = pep.load_signal(rel_load, params.rules.replace(r5_coactivation=coact))
        activity = rules.activities(
            swinging, time_in_state, foot_x, pep_x, aep_x, direction, params.velocity,
            load_signal, params.rules, cfg,
        )  # fmt: skip
        edge_shifts = channels.shifts(activity, tables, direction, edges)
        pep_shift = channels.pep_shift(edge_shifts, gated, edges)
        new_target = channels.rule4_target(
            foot_x, aep_x, pep_x, gated, tables, params.rules, direction, edges
        )
    else:
        drive = channel_inputs(o_fw, o_bw, o_leg, o_tfw, o_tbw, params)
        channel = motivation.step(state.channel, drive, channel_rate)
        gated = motivation.outputs(channel) * params.rules.gain[:, None, None]
        # Backward walking: the rules with front↔hind mirrored edges (rules.backward_rules).
        rule_params = rules.rules_for_direction(params.rules, direction)
        load_signal = pep.load_signal(rel_load, rule_params)
        shifts = rules.all_shifts(
            swinging, time_in_state, foot_x, pep_x, aep_x, direction, params.velocity,
            load_signal, rule_params, cfg,
        )  # fmt: skip
        pep_shift = jnp.sum(shifts * gated, axis=(0, 1))
        new_target = target_net.rule4_target(foot_x, aep_x, pep_x, gated[3], rule_params)
    # Rule 4: the swing target is set while the leg is in stance and kept during its swing.
    aep_target = jnp.where(swinging > 0.5, state.aep_target, new_target)
    # 6. Swing-net and Stance-net, gated by their motivation units and summed.
    lift_state = swing_net.lift_filters(state.lift_state, o_swing, params.swing, dt)
    swing_x, extra_depth = aep_target, 0.0
    r6_state = state.rule6
    if cfg.rule6 is not False:
        # Rule 6 (treading-on-tarsus, seed Sect. 4.2): at the end of a swing on the anterior
        # neighbour's tarsus, a short step opposite to the walking direction (rule6.py).
        stimulus = rule6.tarsus_stimulus(
            sensors.foot_positions, sensors.contact, sensors.time, params.rule6, cfg
        )
        r6_in = rule6.channel_inputs(o_fw, o_bw, o_leg, params.rule6)
        r6_state, r6_trigger = rule6.update(
            state.rule6, params.rule6, state.swinging, swinging, stimulus, r6_in,
            channel_rate, foot_x, sensors.body_velocity[0], o_tfw, o_tbw, cfg,
        )  # fmt: skip
        lift_state = rule6.fresh_lift(lift_state, r6_trigger, params.rule6)  # TOT step lifts
        swing_x = rule6.swing_target(r6_state, aep_target)
    if cfg.swing_reflexes is not False:
        # Searching and the levator reflex move the swing target (seed Sect. 3.1, 4.2); when
        # on they replace the rule-6 target. One Swing-net call on the selected
        # inputs (the same as selecting between two calls, at half the cost).
        reflex, reflex_x, reflex_depth = reflexes.swing_target(
            params.swing_reflex, reflex, swinging, time_in_state, foot_x, aep_target,
            direction, -(params.stance.body_height + params.swing.target_depth), dt,
        )  # fmt: skip
        reflexing = (params.swing_reflex.search_gain + params.swing_reflex.levator_gain) > 0
        swing_x = jnp.where(reflexing, reflex_x, swing_x)
        extra_depth = jnp.where(reflexing, reflex_depth, 0.0)
    qdot_swing = swing_net.swing_velocities(
        sensors.joint_angles, swing_x, o_swing, lift_state, params.swing,
        params.stance.body_height, cfg, extra_depth=extra_depth,
    )  # fmt: skip
    n_stance = jnp.sum((1.0 - swinging) * params.leg_mask)
    body_velocity = stance_net.body_velocity_command(params, o_walk, n_stance)
    qdot_stance = stance_net.stance_velocities(sensors, body_velocity, params, cfg)
    # Each procedure runs with its motivation unit (seed Sect. 3.3) or its motor primitives.
    run_swing, run_stance = o_swing, o_stance
    if n > T.N_BASE_UNITS:
        run_swing, run_stance = primitives.movement_gates(new_leg_o, mp.primitive_gating, cfg)
    gate_swing = (run_swing * o_leg)[:, None]
    gate_stance = (run_stance * o_leg)[:, None]
    joint_velocities = gate_swing * qdot_swing + gate_stance * qdot_stance

    new_state = ControllerState(
        activation=activation,
        channel=channel,
        swinging=swinging,
        time_in_state=time_in_state,
        pep_shift=pep_shift,
        aep_target=aep_target,
        lift_state=lift_state,
        swing_reflex=reflex,
        rule6=r6_state,
        noise_key=noise_key,
        pep_offset=pep_offset,
        starter=starter,
        pep_margin=pep.pep_margin(foot_x, threshold, direction),
    )
    commands = Commands(
        joint_velocities=joint_velocities,
        swing=o_swing * o_leg,
        stance=o_stance * o_leg,
        body_velocity=body_velocity,
    )
    return new_state, commands


def pep_threshold_of(params: Params, state: ControllerState) -> jnp.ndarray:
    """(6,) current shifted PEP thresholds (for recording and plots), m."""
    leg_o = motivation.leg_outputs(state.activation)
    o = motivation.outputs(state.activation)
    direction = jnp.where(o[T.FORWARD] >= o[T.BACKWARD], 1.0, -1.0)
    swing = posture.adapted_swing(params)
    _, pep_x = target_net.memories(leg_o[T.TARGET_FW], leg_o[T.TARGET_BW], swing)
    shift = state.pep_shift + state.pep_offset
    return pep.pep_threshold(pep_x, state.aep_target, shift, direction, params.rules)
