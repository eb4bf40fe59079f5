"""Straight-through rollouts of the hard controller (DESIGN §7): hard forward, relaxed derivative.

``Config(soft=True, straight_through=True)`` makes every gate of the controller and the body a
straight-through estimator (``gates.py``; Bengio et al. 2013): the forward value is the hard
step, the derivative the sigmoid's of temperature ``tau_soft``. A rollout here is therefore the
*hard* controller's (bit for bit the ``rollout.simulate`` of the same Params, tests), and
automatic differentiation through it gives a surrogate gradient of the hard statistics. Three
pieces of state are handled here so that their derivatives read as shifts of event times, not as
blends of two states (a blend's derivative is the jump size over the step, tens of times the
shift):

- **time in state**: the hard step clock's value (control steps, ``clock.py``), with the
  derivative ``±Σ u`` (steps) where ``u`` is the
  swing indicator's straight-through tangent summed since (and one step before) the last switch:
  a switch ``ε`` earlier makes the timer ``ε`` larger (swing) or smaller (stance). Rules 1 and 2
  and the minimum swing time read this timer.
- **PEP jitter, reparameterised**: leg ``k``'s ``n``-th touchdown draws the offset
  ``σ·z[k, n]`` from a noise table fixed per seed (iid standard normals, the distribution of
  ``pep.jitter``), so a small parameter change keeps every stance's draw and the derivative
  in ``σ`` is ``z`` (Kingma and Welling 2014). The controller's own per-step stream is compiled
  out (``Config.pep_jitter = False``).
- **truncated backpropagation** (``horizon``): the carry is cut from the gradient every
  ``horizon`` control steps (Williams and Peng 1990), so a derivative sees how the parameters
  act within that many steps of the hard trajectory and not the amplification over longer
  spans (``results/fit/gradients``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from walknet_jax import controller, kinematics, rollout
from walknet_jax import types as T
from walknet_jax.bodies import kinematic
from walknet_jax.struct import PyTreeNode
from walknet_jax.types import Config, Params

#: Touchdowns per leg in the noise table (a 60 s window at 1.5 steps/s needs 90; the table wraps).
N_NOISE = 128

sg = jax.lax.stop_gradient


class StraightCarry(PyTreeNode):
    """Scan carry of the straight-through loop (one hexapod).

    Attributes:
        ctrl: controller state (``time_in_state`` and ``pep_offset`` are set here).
        body: kinematic body state.
        timer: (6,) control steps since the last swing/stance switch, float (hard value, event
            derivative; ``clock.py``).
        shift: (6,) straight-through tangents of the swing indicator summed since the switch
            (value 0; its derivative is the switch's shift in control steps, sign by direction).
        last: (6,) last step's straight-through tangent of the swing indicator (value 0).
        count: (6,) int32 touchdowns so far (index into ``noise``).
        noise: (6, N_NOISE) standard normal PEP-jitter draws of this seed.
    """

    ctrl: T.ControllerState
    body: kinematic.KinematicState
    timer: jax.Array
    shift: jax.Array
    last: jax.Array
    count: jax.Array
    noise: jax.Array


class StraightRecord(PyTreeNode):
    """What a straight-through window records (T samples, one per control step).

    Attributes:
        swinging: (T, 6) swing indicator, 0/1 (hard values).
        foot_x: (T, 6) foot x, body frame, m.
        x: (T,) body x in the world, m.
        diverged: () 1.0 if any recorded value became non-finite.
    """

    swinging: jax.Array
    foot_x: jax.Array
    x: jax.Array
    diverged: jax.Array


def straight_config(tau_soft: float = 0.5, **changes) -> Config:
    """Config of a straight-through rollout: soft gates with hard forward values, the
    controller's own jitter stream compiled out (this module draws the jitter)."""
    return Config(soft=True, straight_through=True, tau_soft=tau_soft, pep_jitter=False, **changes)


def init_carry(params: Params, cfg: Config, key: jax.Array) -> StraightCarry:
    """Carry at t = 0 (``rollout.initial_state``) with the noise table of ``key``."""
    ctrl, body = rollout.initial_state(params, cfg, key)
    zeros = jnp.zeros(6)
    noise = jax.random.normal(jax.random.fold_in(key, 2), (6, N_NOISE), jnp.float32)
    timer = ctrl.time_in_state.astype(jnp.float32)  # a continuous count of control steps
    return StraightCarry(
        ctrl=ctrl.replace(time_in_state=timer),
        body=body,
        timer=timer,
        shift=zeros,
        last=zeros,
        count=jnp.zeros(6, jnp.int32),
        noise=noise,
    )


def _jitter(params: Params, carry: StraightCarry, touchdown: jax.Array):
    """(offsets (6,), counts (6,)): a fresh ``σ·z[k, n]`` for every leg touching down now."""
    sigma = params.rules.pep_jitter
    z = jnp.take_along_axis(carry.noise, (carry.count % N_NOISE)[:, None], axis=1)[:, 0]
    offset = jnp.where(touchdown, sigma * z, carry.ctrl.pep_offset)
    return offset, carry.count + touchdown.astype(jnp.int32)


def straight_step(
    params: Params, cfg: Config, carry: StraightCarry, prepared: dict | None = None
) -> StraightCarry:
    """One control step of controller + kinematic body, hard values, straight-through
    derivatives; the timer and the jitter as described in the module docstring.
    ``prepared``: ``controller.prepare(params, cfg)``, if already computed (else computed here).
    """
    prepared = controller.prepare(params, cfg) if prepared is None else prepared
    sensors = kinematic.sense(params, cfg, carry.body)
    prev = carry.ctrl
    new, commands = controller.walknet_step(
        params, cfg, prev.replace(time_in_state=carry.timer), sensors, prepared
    )
    s = new.swinging
    s_hard = sg(s)
    u = s - s_hard  # value 0, derivative = the swing indicator's straight-through tangent
    switched = jnp.abs(s_hard - sg(prev.swinging)) > 0.5
    shift = jnp.where(switched, carry.last + u, carry.shift + u)
    clock = jnp.where(switched, 0.0, sg(carry.timer) + 1.0)  # control steps (clock.py)
    timer = clock + (2.0 * s_hard - 1.0) * shift
    touchdown = (sg(prev.swinging) - s_hard) > 0.5
    offset, count = _jitter(params, carry, touchdown)
    new = new.replace(time_in_state=timer, pep_offset=offset)
    body = kinematic.advance(params, cfg, carry.body, commands)
    return carry.replace(ctrl=new, body=body, timer=timer, shift=shift, last=u, count=count)


def run(
    params: Params,
    cfg: Config,
    carry: StraightCarry,
    n_steps: int,
    horizon: int | None = None,
    remat: bool = False,
) -> tuple[StraightCarry, StraightRecord]:
    """Scan ``n_steps`` straight-through steps.

    Args:
        params: one hexapod's parameters.
        cfg: a straight-through Config (:func:`straight_config`).
        carry: start.
        n_steps: control steps; with ``horizon`` a multiple of it.
        horizon: truncation length in control steps (None: the whole window).
        remat: recompute each chunk in the backward pass (``jax.checkpoint``): memory of
            one chunk instead of the whole window.

    Returns:
        (final carry, StraightRecord of ``n_steps`` samples).
    """
    chunk = n_steps if horizon is None else int(horizon)
    if chunk < 1 or n_steps % chunk:
        raise ValueError(f"the window ({n_steps} steps) must be a multiple of the horizon {chunk}")
    prepared = controller.prepare(params, cfg)  # loop-invariant: once, outside the scan

    def step(c, _):
        c = straight_step(params, cfg, c, prepared)
        foot_x = kinematics.forward_kinematics(c.body.joint_angles)[:, 0]
        return c, (c.ctrl.swinging, foot_x, c.body.pose[0])

    def piece(c, _):
        if horizon is not None:
            c = sg(c)
        return jax.lax.scan(step, c, None, length=chunk)

    if remat:
        piece = jax.checkpoint(piece)
    carry, (sw, fx, x) = jax.lax.scan(piece, carry, None, length=n_steps // chunk)
    sw, fx, x = sw.reshape(n_steps, 6), fx.reshape(n_steps, 6), x.reshape(n_steps)
    bad = ~(jnp.all(jnp.isfinite(sw)) & jnp.all(jnp.isfinite(fx)) & jnp.all(jnp.isfinite(x)))
    return carry, StraightRecord(swinging=sw, foot_x=fx, x=x, diverged=bad.astype(jnp.float32))


def simulate(
    params: Params,
    cfg: Config,
    key: jax.Array,
    warmup: float,
    window: float,
    horizon: float | None = None,
    remat: bool = False,
) -> StraightRecord:
    """Hard warm-up of ``warmup`` s (cut from the gradient), then a recorded window of
    ``window`` s with straight-through derivatives, truncated every ``horizon`` s if given."""
    n_warm, n_win = round(warmup / cfg.ctrl_dt), round(window / cfg.ctrl_dt)
    carry = init_carry(params, cfg, key)
    if n_warm:
        carry, _ = run(params, cfg, carry, n_warm)
        carry = sg(carry)
    chunk = None if horizon is None else round(horizon / cfg.ctrl_dt)
    return run(params, cfg, carry, n_win, chunk, remat)[1]
