"""Rule 6, the treading-on-tarsus (TOT) reflex (Graham 1979; seed Sect. 4.2, DESIGN §4.3).

Seed Sect. 4.2: "If, at the end of the swing movement of, for example, the middle leg, the
tarsus of the ipsilateral front leg has received a tactile stimulus, the ipsilateral middle leg
performs a short back step." In backward walking the reflex is active too and produces an
"unreasonable" forward step, because "whether walking forward or backward, a brief swing is
elicited opposite to the direction of the actually executed swing movement". The stimulus is
"gated by the actual state of the higher level of the step generator which determines swing and
stance" (here: it only counts at the receiver's swing → stance transition, and not at the end of
a TOT step itself); "the lower level of the step generator then decides, depending on the
walking direction, forward or backward, which motoneuron pools have to be addressed" (here: the
receiver's ``target_fw`` / ``target_bw`` units, a WTA pair by mutual inhibition, set the sign
of the step — the dotted lines of the seed's Fig. 4). "It is not possible to elicit TOT
reflexes in the backward walking middle leg by stimulation of the hind leg tarsus": the edges
are anatomical, anterior sender → posterior receiver, in either walking direction.

The reflex as implemented, per receiver leg k and ipsilateral anterior sender s:

* stimulus ``S[s, k]``: k's foot within ``radius`` (horizontal distance, body frame) of s's foot
  while s's foot is on the ground (k treads on s's tarsus), or an external tactile stimulus on
  s's tarsus during ``stimulus_window`` (the experimenter's brush of Schmitz and Hassfeld 1989);
* one coordination-channel unit per edge (seed Sect. 3.3), driven by the walk direction units
  (forward or backward) and both leg units, with ``motivation.channel_tau`` (low-pass or
  instantaneous as the other units, ``unit_dynamics``);
* trigger at k's swing → stance transition when ``gain · Σ_s channel[s, k] · S[s, k] ≥ 0.5``;
* the TOT step: for ``pulse_duration`` the reflex drives k's swing unit (+``drive``) and
  inhibits its stance unit (−``drive``); the swing goes to the ground point
  ``x_touchdown − d · step_length`` with ``d = o_target_fw − o_target_bw`` (+1 forward: a back
  step; −1 backward: a forward step) — a point fixed to the substrate, so it moves in the body
  frame as the body walks — and Swing-net 2/3's lift filters restart (``fresh_lift``), so the
  foot is lifted (Swing-net 1 lifts only while α protracts, seed Sect. 3.1: a back step is not
  lifted, so use net 2 or 3 with rule 6, as the ``rule6`` scenario does). It ends at the next
  touchdown (after the minimum swing time, as every swing). A TOT step not down after
  ``max_duration`` (e.g. while the foot chases a ground point that recedes fast) gives up and
  the swing goes on to the normal target.

The rule has its own Params (``types.Rule6Params``) and state (``types.Rule6State``); it does
not change ``types.N_RULES``. ``gain = 0`` (the presets' default) switches it off exactly.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from walknet_jax import legs
from walknet_jax import types as T
from walknet_jax.controller import clock, gates, motivation
from walknet_jax.types import Config, Rule6Params, Rule6State

#: Trigger threshold on the gated stimulus (a motivation-unit output, 0..1).
TRIGGER_LEVEL = 0.5


def default_params(gain: float = 0.0) -> dict:
    """Rule-6 constants (keyword dict of ``Rule6Params``); the seed gives no numbers.

    Hector scale (×20): a 0.04 m radius is 2 mm around the insect's tarsus; the 0.10 m step
    (a third of the 0.3 m stance, a "short back step") exceeds the radius' diameter, so a foot
    that landed anywhere on the tarsus can leave it; the TOT swing lifts the foot with 0.3 of
    a normal swing's lift (Swing-net 2: ≈ 0.015 m instead of 0.13 m) and lasts ≈ 0.2 s.

    Args:
        gain: 0 = rule off (presets), 1 = on (scenario ``rule6``).
    """
    return dict(  # noqa: C408 - keyword form mirrors the Rule6Params fields
        gain=np.array(gain),
        edges=legs.IPSI_ANT_TO_POST.copy(),
        radius=np.array(0.04),
        step_length=np.array(0.10),
        lift_scale=np.array(0.3),
        drive=np.array(5.0),
        pulse_duration=np.array(0.05),
        max_duration=np.array(0.5),
        stimulus=np.zeros(6),
        stimulus_window=np.array([0.0, 0.0]),
    )


def init_state(r6: Rule6Params, leg_mask: jnp.ndarray, dt: float) -> Rule6State:
    """Rule-6 state of a walking hexapod: channels open on present edges, no TOT step running
    (the timers as if the last trigger were ``clock.LONG_AGO``; ``dt`` the control period, s)."""
    both = leg_mask[:, None] * leg_mask[None, :]
    return Rule6State(
        channel=(r6.edges * both).astype(jnp.float32),
        active=jnp.zeros(6),
        target=jnp.zeros(6),
        timer=jnp.asarray(clock.long_ago(dt)),
    )


def tarsus_stimulus(
    foot_positions: jnp.ndarray, contact: jnp.ndarray, time: jnp.ndarray, r6: Rule6Params, cfg
) -> jnp.ndarray:
    """Tactile stimulus on sender s's tarsus as felt by receiver k, (6, 6) ``[s, k]``, 0..1.

    Args:
        foot_positions: (6, 3) feet in the body frame, m.
        contact: (6,) ground contact 0..1 (only a foot on the ground can be trodden on).
        time: () simulated time, s (a multiple of ``cfg.ctrl_dt``: the external stimulus is on
            in the steps of ``stimulus_window``, ``clock.window``).
        r6: rule-6 parameters.
        cfg: static configuration (hard or soft comparisons).

    Returns:
        (6, 6) ``max(touch, external)``: touch = k's foot within ``radius`` of s's foot.
    """
    # x and y separately: no reduction over a size-2 axis (slow on CPU in batched rollouts).
    x, y = foot_positions[:, 0], foot_positions[:, 1]
    dx, dy = x[:, None] - x[None, :], y[:, None] - y[None, :]
    dist = jnp.sqrt(dx * dx + dy * dy + 1e-12)
    touch = gates.above(r6.radius - dist, cfg, 0.01) * contact[:, None]
    lo, hi = r6.stimulus_window[0], r6.stimulus_window[1]
    step = clock.step_at(time, cfg.ctrl_dt)
    external = r6.stimulus * clock.window(step, lo, hi, cfg.ctrl_dt, cfg)
    return jnp.maximum(touch, external[:, None])


def channel_inputs(
    o_forward: jnp.ndarray, o_backward: jnp.ndarray, o_leg: jnp.ndarray, r6: Rule6Params
) -> jnp.ndarray:
    """Inputs of the rule-6 channel units, (6, 6): open in forward AND backward walking.

    The reflex is active in both directions (seed Sect. 4.2), so the channel is driven by the
    sum of the forward and backward units (one is active after their WTA) and both leg units.
    """
    direction_units = jnp.clip(o_forward + o_backward, 0.0, 1.0)
    return r6.edges * direction_units * o_leg[:, None] * o_leg[None, :]


def motivation_inputs(
    state: Rule6State, r6: Rule6Params, dt: float, n: int = T.N_UNITS
) -> jnp.ndarray:
    """(n,) TOT pulse into the swing (+drive) and stance (−drive) units, from last step.

    The pulse lasts ``steps(pulse_duration)`` control steps after the trigger (``clock.py``:
    5 steps for 0.05 s at ``dt`` = 0.01 s); the swing state then holds itself (self-excitation)
    until the next touchdown, as every swing.
    """
    pulse = r6.drive * state.active * (state.timer < clock.steps(r6.pulse_duration, dt))
    head = jnp.zeros(T.N_GLOBAL_UNITS + 6 * T.SWING)
    tail = jnp.zeros(n - T.N_GLOBAL_UNITS - 6 * (T.STANCE + 1))
    assert T.STANCE == T.SWING + 1
    return jnp.concatenate([head, pulse, -pulse, tail])


def update(
    state: Rule6State,
    r6: Rule6Params,
    was_swinging: jnp.ndarray,
    swinging: jnp.ndarray,
    stimulus: jnp.ndarray,
    channel_in: jnp.ndarray,
    channel_rate: jnp.ndarray,
    foot_x: jnp.ndarray,
    body_speed: jnp.ndarray,
    o_target_fw: jnp.ndarray,
    o_target_bw: jnp.ndarray,
    cfg: Config,
) -> tuple[Rule6State, jnp.ndarray]:
    """Advance the reflex by one control step.

    Args:
        state: rule-6 state of the previous step.
        r6: rule-6 parameters.
        was_swinging: (6,) swing state before this step's motivation update.
        swinging: (6,) swing state after it.
        stimulus: (6, 6) ``[s, k]`` tarsus stimulus (``tarsus_stimulus``).
        channel_in: (6, 6) channel-unit inputs (``channel_inputs``).
        channel_rate: () per-step rate of the channel units (``motivation.rate`` of
            ``channel_tau``).
        foot_x: (6,) foot x, body frame, m (the touchdown position of a triggering leg).
        body_speed: () forward body velocity, m/s (the step target is fixed to the ground).
        o_target_fw: (6,) forward Target-net motivation output of each leg.
        o_target_bw: (6,) backward Target-net motivation output of each leg.
        cfg: static configuration.

    Returns:
        (new state, trigger (6,) 1 at the step a TOT step is elicited).
    """
    dt = cfg.ctrl_dt
    channel = motivation.step(state.channel, channel_in, channel_rate)
    gated = r6.gain * motivation.outputs(channel) * stimulus
    felt = jnp.clip(jnp.sum(gated, axis=0), 0.0, 1.0)
    # Rule 6 acts only at the end of a regular swing (seed Sect. 4.2), not of a TOT step.
    ended = was_swinging * (1.0 - swinging)
    trigger = ended * (1.0 - state.active) * gates.above(felt - TRIGGER_LEVEL, cfg, 0.1)
    # Lower level of the step generator: the step goes against the walking direction that the
    # leg's Target-net units signal (target_fw vs target_bw, mutual inhibition; Fig. 4 dotted).
    # The target is a point on the ground: it moves back in the body frame as the body walks,
    # so the step leads the foot ``step_length`` away relative to the substrate (and to the
    # anterior leg's tarsus on it), not only relative to the body.
    d = o_target_fw - o_target_bw
    moved = state.target - body_speed * dt
    target = jnp.where(trigger > 0.5, foot_x - d * r6.step_length, moved)
    pulsing = (state.timer < clock.steps(r6.pulse_duration, dt)) * 1.0
    running = (1.0 - ended) * jnp.maximum(swinging, pulsing)
    running = running * (state.timer < clock.steps(r6.max_duration, dt))  # give up
    active = jnp.maximum(trigger, state.active * running)
    timer = jnp.where(trigger > 0.5, 0, state.timer + 1)  # steps since the trigger
    return Rule6State(channel=channel, active=active, target=target, timer=timer), trigger


def swing_target(state: Rule6State, aep_target: jnp.ndarray) -> jnp.ndarray:
    """(6,) x target of the Swing-net: the TOT step's target while it runs, else the AEP."""
    return state.active * state.target + (1.0 - state.active) * aep_target


def fresh_lift(lift_state: jnp.ndarray, trigger: jnp.ndarray, r6: Rule6Params) -> jnp.ndarray:
    """(6, 2) Swing-net 2/3 lift filters, restarted for legs whose TOT step is elicited now.

    The TOT step follows a swing immediately; without a restart the filters of the swing that
    just ended are still charged and their difference (the lift bump) stays 0, so the "brief
    swing" would drag the foot over the ground. Both filters restart at ``1 − lift_scale``, so
    the bump ``fast − slow`` is ``lift_scale`` times that of a swing from rest.
    """
    restart = jnp.broadcast_to(1.0 - r6.lift_scale, lift_state.shape)
    return jnp.where(trigger[:, None] > 0.5, restart, lift_state)
