"""Searching and the levator reflex: two expansions of Swing-net (seed Sect. 3.1, 4.2).

Both act only on a swinging leg and only when the ground is not where the swing expects it, so
on flat ground they never fire: switched on, they leave the steps of a flat-ground walk unchanged
(kinematic body: ``tests/scenarios/test_scenario_searching.py``; MJX body, 4 s at 0.2 m/s: identical
swing states, foot positions within 2e-7 m).
Both are off in the presets (``SwingReflexParams.search_gain = levator_gain = 0``); the
scenarios of ``scenarios/searching.py`` switch them on.

**Searching** (seed Sect. 4.2: "When legs are stepping into a hole and do not perceive ground
contact, legs show a quasirhythmic oscillating movement called searching behavior (Dürr 2001)";
Sect. 3.1: Swing-net "can produce searching movements"). Swing-net drives the foot to a target
``target_depth`` below the expected ground; on flat ground the foot touches down on the way, well
within ``search_delay`` of the swing onset. A swing that has lasted ``search_delay`` without
contact has reached its target above a hole: the target then keeps moving down at
``search_speed`` (up to ``search_depth``) while it loops forward and backward (amplitude
``search_amplitude``, ``search_frequency``), until ground contact ends the swing as usual. Being
a function of the swing time alone, it needs no state of its own.

**Levator reflex** (seed Sect. 4.2: "A mechanical contact at the front side elicits the so-called
Levator reflex, where the leg is briefly retracted and lifted, before the swing movement is
resumed again … During stance, no levator reflex is started"; implemented "as a simple expansion
of Swing-net (Cruse et al. 1998)"). A contact that begins during a swing while the foot is still
more than ``levator_distance`` short of its swing target (flat-ground touchdown happens at the
target) is a stimulus at the front of the leg, not ground: it does not end the swing. Instead,
for ``levator_duration`` the target is the point of contact moved back by ``levator_retract``
and up by ``levator_lift``; then the swing resumes toward the AEP at that height until the foot
is ``levator_clearance`` past the point of contact, and descends as usual. The point of contact
moves back in the body frame at the walking speed (it is fixed in the world). A second contact
while the swing resumes elicits the reflex again, from the new height.
"""

from __future__ import annotations

import jax.numpy as jnp

from walknet_jax.controller import clock
from walknet_jax.types import Sensors, SwingReflexParams, SwingReflexState


def default_params(search: float = 0.0, levator: float = 0.0) -> dict:
    """Keyword arguments of ``SwingReflexParams``: the reflexes' constants, each gain 0 or 1.

    Chosen for the Hector-scale MJX body (normal swing 0.22–0.26 s, apex 6–7 cm above the
    floor); the seed gives no numbers for either reflex.
    """
    return dict(  # noqa: C408 - keyword form mirrors the SwingReflexParams fields
        search_gain=float(search),
        search_delay=0.32,
        search_speed=0.25,
        search_depth=0.15,
        search_amplitude=0.02,
        search_frequency=2.0,
        levator_gain=float(levator),
        levator_distance=0.05,
        levator_retract=0.04,
        levator_lift=0.05,
        levator_duration=0.1,
        levator_clearance=0.06,
    )


def init_state() -> SwingReflexState:
    """No reflex active."""
    zeros = jnp.zeros(6)
    timer = jnp.zeros(6, jnp.int32)
    return SwingReflexState(
        active=zeros, timer=timer, obstacle_x=zeros, lift_z=zeros, contact=zeros
    )


def levator_sense(
    rp: SwingReflexParams,
    state: SwingReflexState,
    swinging: jnp.ndarray,
    sensors: Sensors,
    aep_target: jnp.ndarray,
    direction: jnp.ndarray,
    dt: float,
) -> tuple[SwingReflexState, jnp.ndarray]:
    """Classify this step's swing contacts; trigger the levator reflex on a front contact.

    Args:
        rp: reflex parameters.
        state: reflex state of the previous step.
        swinging: (6,) swing state of the previous step (the reflex is excitable only in swing).
        sensors: ``contact`` (6,), ``foot_positions`` (6, 3) body frame m, ``body_velocity`` (3,).
        aep_target: (6,) x of the current swing targets, m.
        direction: () +1 forward, −1 backward walking.
        dt: control period, s.

    Returns:
        (new state, obstacle (6,) 1 where this step's contact is an obstacle, not ground: it must
        not end the swing).
    """
    foot_x, foot_z = sensors.foot_positions[:, 0], sensors.foot_positions[:, 2]
    contact = sensors.contact
    timer = state.timer + 1  # control steps since the trigger (clock.py)
    # The point of contact is fixed in the world: in the body frame it moves back as we walk.
    obstacle_x = state.obstacle_x - sensors.body_velocity[0] * dt
    retracting = state.active * (timer < clock.steps(rp.levator_duration, dt))
    over = state.active * (direction * (obstacle_x + direction * rp.levator_clearance - foot_x) > 0)
    short = (direction * (aep_target - foot_x) > rp.levator_distance).astype(contact.dtype)
    onset = contact * (1.0 - state.contact)  # a contact that begins during the swing
    trigger = rp.levator_gain * swinging * onset * short * (1.0 - retracting)
    obstacle = (
        rp.levator_gain * swinging * contact * jnp.maximum(trigger, jnp.maximum(retracting, over))
    )
    fired = trigger > 0.5
    new = SwingReflexState(
        active=jnp.maximum(state.active, trigger),
        timer=jnp.where(fired, 0, timer),
        obstacle_x=jnp.where(fired, foot_x, obstacle_x),
        lift_z=jnp.where(fired, foot_z + rp.levator_lift, state.lift_z),
        contact=contact,
    )
    return new, obstacle


def swing_target(
    rp: SwingReflexParams,
    state: SwingReflexState,
    swinging: jnp.ndarray,
    time_in_state: jnp.ndarray,
    foot_x: jnp.ndarray,
    aep_target: jnp.ndarray,
    direction: jnp.ndarray,
    normal_z: jnp.ndarray,
    dt: float,
) -> tuple[SwingReflexState, jnp.ndarray, jnp.ndarray]:
    """Swing target x and extra depth with searching and the levator reflex.

    Args:
        rp: reflex parameters.
        state: reflex state after ``levator_sense``.
        swinging: (6,) swing state of this step (a reflex ends with its swing).
        time_in_state: (6,) control steps since this step's swing onset (``clock.py``).
        foot_x: (6,) foot x, body frame, m.
        aep_target: (6,) x of the Swing-net target (Target-net, rule 4), m.
        direction: () +1 forward, −1 backward walking.
        normal_z: () z of the usual swing target, body frame, m (``−(h + target_depth)``).
        dt: control period, s.

    Returns:
        (state, target x (6,) m, extra depth (6,) m below ``normal_z``; < 0 lifts).
    """
    active = state.active * swinging
    state = state.replace(active=active)
    # Searching: the swing time counts from the end of a levator reflex's retraction, if any.
    # In control steps (clock.py); t_search in s only for the search movement itself.
    retract_steps = clock.steps(rp.levator_duration, dt)
    since = jnp.where(active > 0.5, jnp.maximum(state.timer - retract_steps, 0), time_in_state)
    search_steps = jnp.maximum(since - clock.steps(rp.search_delay, dt), 0)
    searching = rp.search_gain * swinging * (search_steps > 0)
    t_search = clock.seconds(search_steps, dt)
    depth = searching * jnp.minimum(rp.search_speed * t_search, rp.search_depth)
    loop = searching * rp.search_amplitude * jnp.sin(2 * jnp.pi * rp.search_frequency * t_search)
    x = aep_target + direction * loop
    # Levator reflex: retract and lift, then resume at the lifted height past the obstacle.
    retracting = active * (state.timer < retract_steps) > 0.5
    ahead = direction * (state.obstacle_x + direction * rp.levator_clearance - foot_x) > 0
    holding = (active > 0.5) & ~retracting & ahead
    x = jnp.where(retracting, state.obstacle_x - direction * rp.levator_retract, x)
    lifted = normal_z - state.lift_z  # extra depth of the lifted target (< 0)
    depth = jnp.where(retracting | holding, jnp.minimum(lifted, depth), depth)
    return state, x, depth
