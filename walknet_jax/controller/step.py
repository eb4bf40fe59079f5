"""``walknet_step``: one control step of Walknet for one hexapod (seed Sect. 3, DESIGN §4).

A pipeline of named stages, each a pure function of its inputs (one hexapod, no batch axes):

1. ``motivation.read_units``: the last step's unit outputs (walk/stand, forward/backward, leg,
   swing, stance, targets) and the walking direction;
2. ``sense_stance_end``: Target-net memories (fw/bw AEP and PEP, seed Sect. 3.1), the PEP sensor
   against last step's shifted threshold (the one-step lag of Walknet, reference notes §1.4)
   and ground contact after the minimum swing time, less the levator reflex's obstacles;
3. ``update_units``: the motivation network (low-pass or instantaneous units, WTA, seed Sect.
   3.3) and Hector's swing starters;
4. ``swing_decision``: swing state (swing output > stance output) and its step clock
   (``clock.py``); ``pep_jitter``: a fresh PEP offset at each touchdown;
5. ``coordination.coordinate``: the channel units and rules 1–3, 5 and the middle-leg influence →
   PEP shifts for the next step; rule 4 → swing targets (seed Sect. 3.2);
6. ``movement.swing_target``: rule 6 and the swing reflexes may move the swing target (seed
   Sect. 4.2); ``movement.commands``: Swing-net and Stance-net, each gated by its motivation
   unit (or Hector's motor primitives, ``primitives.py``), summed into joint velocities.

The controller sees the world only through ``Sensors``, so it can be driven open-loop with
scripted sensor streams.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from walknet_jax import types as T
from walknet_jax.controller import (
    channels,
    clock,
    coordination,
    gates,
    motivation,
    movement,
    pep,
    posture,
    primitives,
    rule6,
    target_net,
)
from walknet_jax.controller import swing_reflexes as reflexes
from walknet_jax.types import Commands, Config, ControllerState, Params, Sensors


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
    dt = (cfg if cfg is not None else Config()).ctrl_dt
    return ControllerState(
        activation=activation,
        channel=coordination.init_channels(params, cfg, direction),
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


def prepare(params: Params, cfg: Config) -> dict:
    """Loop-invariant values of ``walknet_step`` that depend on Params only (static Config).

    ``"edges"``: the per-edge rule tables of the Config's edge list (``channels.edge_tables``
    of ``channels.edges_of(cfg)``); ``"swing"``: the Swing-net/Target-net parameters with the
    step ranges adapted to the leg mask (``posture.adapted_swing``; ``params.swing`` itself for
    the intact body); ``"weights"``, where the Config carries a sparse or smaller motivation
    network: its gathered weights. ``rollout.simulate``, ``relax.run`` and ``fit.straight.run``
    compute it once per rollout, outside the time scan, and pass it to every step (gathers
    inside the scan are not hoisted by XLA on CPU).
    """
    out = {"swing": posture.adapted_swing(params)}
    n = T.n_units(cfg)
    out["edges"] = channels.edge_tables(params, channels.edges_of(cfg))
    if cfg.motivation_connections and cfg.motivation_weights is None:
        out["weights"] = motivation.gather_weights(
            params.motivation.weights, cfg.motivation_connections, n
        )
    elif not cfg.motivation_connections and n < T.N_UNITS:
        out["weights"] = params.motivation.weights[:n, :n]
    return out


class StanceEnd(NamedTuple):
    """What the sensors say about the end of each leg's stance and swing (one hexapod).

    Attributes:
        foot_x: (6,) foot x, body frame, m.
        aep_x: (6,) Target-net AEP memory of the walking direction, body frame, m.
        pep_x: (6,) Target-net PEP memory of the walking direction, body frame, m.
        threshold: (6,) PEP threshold shifted by the last step's rules and jitter, m.
        beyond_pep: (6,) PEP sensor, 1 where the foot is beyond its threshold (0..1 soft).
        touchdown: (6,) ground contact that may end a swing, 0..1.
        swing_reflex: searching / levator-reflex state after the levator sense.
    """

    foot_x: jnp.ndarray
    aep_x: jnp.ndarray
    pep_x: jnp.ndarray
    threshold: jnp.ndarray
    beyond_pep: jnp.ndarray
    touchdown: jnp.ndarray
    swing_reflex: T.SwingReflexState


def sense_stance_end(
    params: Params, cfg: Config, state: ControllerState, sensors: Sensors, units: motivation.Units
) -> StanceEnd:
    """PEP sensor and touchdown of one step: the sensory inputs of the swing/stance units.

    Args:
        params: one hexapod's parameters (step ranges adapted, ``posture.adapted_swing``).
        cfg: static configuration (``swing_reflexes`` False compiles the levator sense out).
        state: controller state of the previous step (its PEP shifts, margin, timers).
        sensors: what the body reports now.
        units: the previous step's motivation-unit outputs (``motivation.read_units``).

    Returns:
        ``StanceEnd``.
    """
    # Target-net memories (fw / bw), seed Sect. 3.1.
    aep_x, pep_x = target_net.memories(units.leg[T.TARGET_FW], units.leg[T.TARGET_BW], params.swing)
    foot_x = sensors.foot_positions[:, 0]
    # PEP threshold, seed Sect. 3.2: last step's shifts (the one-step lag of Walknet, reference
    # notes §1.4), rules + step-to-step jitter (pep.py).
    shift = state.pep_shift + state.pep_offset
    threshold = pep.pep_threshold(pep_x, state.aep_target, shift, units.direction, params.rules)
    beyond_pep = pep.pep_sensor(foot_x, threshold, units.direction, cfg, state.pep_margin)
    # Ground contact, ignored in the first steps(min_swing_time) steps of a swing, so a swing
    # lasts at least that many steps (clock.py).
    early = early_swing(state.swinging, state.time_in_state, params.motivation, cfg)
    touchdown = sensors.contact * (1.0 - early)
    # Levator reflex (seed Sect. 4.2): a contact at the front of a swinging leg is an obstacle,
    # not ground, and does not end the swing (swing_reflexes.py; off in the presets).
    reflex = state.swing_reflex
    if cfg.swing_reflexes is not False:
        reflex, obstacle = reflexes.levator_sense(
            params.swing_reflex, reflex, state.swinging, sensors, state.aep_target,
            units.direction, cfg.ctrl_dt,
        )  # fmt: skip
        touchdown = touchdown * (1.0 - obstacle)
    return StanceEnd(foot_x, aep_x, pep_x, threshold, beyond_pep, touchdown, reflex)


def update_units(
    params: Params, cfg: Config, state: ControllerState, sensed: StanceEnd, prepared: dict
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """One update of the motivation-unit network and Hector's swing starters.

    Seed Sect. 3.3: the units (low-pass or instantaneous, ``motivation.py``) receive the
    velocity command, the PEP sensor and touchdown, and rule 6's treading-on-tarsus pulse;
    the phasic swing starters (``primitives.py``) act where the primitive units are compiled in.

    Args:
        params: one hexapod's parameters.
        cfg: static configuration.
        state: controller state of the previous step (activations, starter counters).
        sensed: this step's ``sense_stance_end``.
        prepared: ``prepare(params, cfg)`` (gathered motivation weights).

    Returns:
        ((n,) new unit activations, (6,) int32 swing-starter counters, control steps).
    """
    mp, n, dt = params.motivation, T.n_units(cfg), cfg.ctrl_dt
    inputs = motivation.command_inputs(params.velocity, params.leg_mask, n=n)
    sensor = motivation.sensor_inputs(
        sensed.beyond_pep, sensed.touchdown, mp.sensor_gain, mp.sensor_weights, n
    )
    inputs = inputs + sensor
    if cfg.rule6 is not False:
        inputs = inputs + rule6.motivation_inputs(state.rule6, params.rule6, dt, n)  # TOT pulse
    weights = prepared.get("weights", mp.weights)
    activation = motivation.update(
        state.activation, weights, mp.bias[:n], mp.tau[:n], inputs, dt,
        cfg.motivation_connections, "weights" in prepared, cfg.motivation_weights,
        mp.unit_dynamics,
    )  # fmt: skip
    starter = state.starter
    if n > T.N_BASE_UNITS:
        activation, starter = primitives.starter(activation, starter, mp.starter_window, cfg)
    return activation, starter


def swing_decision(
    params: Params,
    cfg: Config,
    state: ControllerState,
    units: motivation.Units,
    new_units: motivation.Units,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Swing state (swing output > stance output, seed Sect. 3.3) and its step clock.

    Args:
        params: one hexapod's parameters.
        cfg: static configuration (soft: a sigmoid; straight-through: the hard crossing with
            the sub-step event derivative, ``gates.py``).
        state: controller state of the previous step.
        units: the previous step's unit outputs.
        new_units: this step's unit outputs.

    Returns:
        ((6,) swing state 0/1 (0..1 soft), (6,) int32 control steps in that state, 0 at a
        switch, ``clock.py``).
    """
    margin = new_units.leg[T.SWING] - new_units.leg[T.STANCE]
    if cfg.soft and not cfg.straight_through:
        swinging = gates.above(margin, cfg, 0.1)
    else:  # hard, or hard with the sub-step event derivative (straight-through, gates.py)
        was = units.leg[T.SWING] - units.leg[T.STANCE]
        swinging = gates.crossing(margin, was, cfg, 0.1) * params.leg_mask
    changed = jnp.abs(swinging - state.swinging) > 0.5
    time_in_state = jnp.where(changed, 0, state.time_in_state + 1)  # steps (clock.py)
    return swinging, time_in_state


def pep_jitter(
    params: Params, cfg: Config, state: ControllerState, swinging: jnp.ndarray
) -> tuple[jax.Array, jnp.ndarray]:
    """Step-to-step PEP variability: a fresh (6,) offset, m, at each touchdown (``pep.jitter``;
    ``RuleParams.pep_jitter`` 0 in the presets, compiled out by ``Config.pep_jitter`` False).

    Returns:
        (the (2,) uint32 noise key, the (6,) PEP offsets, m).
    """
    if cfg.pep_jitter is False:
        return state.noise_key, state.pep_offset
    return pep.jitter(
        state.noise_key, state.pep_offset, params.rules.pep_jitter, state.swinging, swinging
    )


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
    prepared = prepare(params, cfg) if prepared is None else prepared
    params = params.replace(swing=prepared["swing"])  # posture after amputation (posture.py)
    units = motivation.read_units(state.activation)  # the last step's outputs
    sensed = sense_stance_end(params, cfg, state, sensors, units)
    activation, starter = update_units(params, cfg, state, sensed, prepared)
    new_units = motivation.read_units(activation)
    swinging, time_in_state = swing_decision(params, cfg, state, units, new_units)
    leg_state = (swinging, time_in_state)
    noise_key, pep_offset = pep_jitter(params, cfg, state, swinging)
    targets = (sensed.foot_x, sensed.pep_x, sensed.aep_x, units.direction)
    coord = coordination.coordinate(
        params, cfg, state, new_units, leg_state, targets, sensors.load, prepared
    )
    target = movement.swing_target(
        params, cfg, state, sensors, new_units, leg_state, coord.aep_target,
        sensed.swing_reflex, units.direction,
    )  # fmt: skip
    o_walk = units.o[T.WALK]
    commands = movement.commands(params, cfg, sensors, o_walk, new_units, swinging, target)
    new_state = ControllerState(
        activation=activation,
        channel=coord.channel,
        swinging=swinging,
        time_in_state=time_in_state,
        pep_shift=coord.pep_shift,
        aep_target=coord.aep_target,
        lift_state=target.lift_state,
        swing_reflex=target.swing_reflex,
        rule6=target.rule6,
        noise_key=noise_key,
        pep_offset=pep_offset,
        starter=starter,
        pep_margin=pep.pep_margin(sensed.foot_x, sensed.threshold, units.direction),
    )
    return new_state, commands


def pep_threshold_of(params: Params, state: ControllerState) -> jnp.ndarray:
    """(6,) current shifted PEP thresholds (for recording and plots), m."""
    units = motivation.read_units(state.activation)
    swing = posture.adapted_swing(params)
    _, pep_x = target_net.memories(units.leg[T.TARGET_FW], units.leg[T.TARGET_BW], swing)
    shift = state.pep_shift + state.pep_offset
    return pep.pep_threshold(pep_x, state.aep_target, shift, units.direction, params.rules)
