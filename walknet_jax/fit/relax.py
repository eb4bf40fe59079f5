"""Relaxed closed loop for fitting (DESIGN §7): soft controller + kinematic body, truncated windows.

``Config(soft=True, tau_soft=τ)`` already turns every gate of the controller and the body into
a sigmoid (``gates.py``) and the swing state into a soft indicator. Three hard decisions remain
in code this module must not edit; each makes the rollout piecewise continuous in its
parameters (finite differences jump, automatic derivatives miss the jumps):

1. the time-in-state timer (control steps, ``clock.py``) is reset by the hard test
   ``|swinging − previous| > 0.5``; rules 1 and 2 and the minimum swing time read this timer.
2. the rule-4 swing target is latched by the hard test ``swinging > 0.5``.
3. ``pep.py:58`` — the relative load divides by a hard count of loaded legs
   (``load > 1e-6·total``), so rule 5 jumps when a foot's static load reaches exactly zero.

This module works around 1 and 2 without touching the controller: it keeps its own soft timer
``τ_k ← (1 − |Δs_k|)·(τ_k + 1)``, a float count of control steps continuous in the soft swing
indicator ``s``, and feeds it to ``walknet_step`` in place of the hard one (whose windows then
compare ``τ_k − t/dt`` through their sigmoids, ``clock.window``), and it re-latches the rule-4
target softly, ``target ← s·target_prev + (1 − s)·target_new``. Inside the one control step at which a state
changes, the controller still uses its own hard reset and latch (a residual jump of one step).
3 cannot be reached from outside; fits therefore switch rule 5 off or leave it untouched.

Long soft rollouts have exploding parameter gradients (each swing/stance switch of the
self-exciting WTA units amplifies perturbations), so fits use **truncated windows**: a warm-up
of ``warmup`` s whose final state is cut from the gradient (``stop_gradient``), then a window
of ``window`` s over which statistics and their gradients are computed.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from walknet_jax import controller
from walknet_jax import types as T
from walknet_jax.bodies import kinematic
from walknet_jax.controller import channels, motivation, target_net
from walknet_jax.struct import PyTreeNode
from walknet_jax.types import Config, Params


class RelaxedCarry(PyTreeNode):
    """Scan carry of the relaxed loop.

    Attributes:
        ctrl: controller state.
        body: kinematic body state.
        timer: (6,) soft control steps since the last swing/stance switch (float).
    """

    ctrl: T.ControllerState
    body: kinematic.KinematicState
    timer: jax.Array


class WindowRecord(PyTreeNode):
    """What a relaxed window records (T samples, one per control step).

    Attributes:
        swinging: (T, 6) soft swing indicator 0..1.
        x: (T,) body x in the world, m.
        diverged: () 1.0 if any state became non-finite.
    """

    swinging: jax.Array
    x: jax.Array
    diverged: jax.Array


def init_carry(params: Params, cfg: Config, key=None) -> RelaxedCarry:
    """Initial carry: every leg in stance at its start posture (``Params.start_phase``);
    ``key``: the controller's (2,) uint32 noise key (default ``PRNGKey(0)``)."""
    ctrl = controller.init_controller(params, cfg, key)
    timer = ctrl.time_in_state.astype(jnp.float32)  # a continuous count of control steps
    ctrl = ctrl.replace(time_in_state=timer)
    return RelaxedCarry(ctrl=ctrl, body=kinematic.init(params, cfg), timer=timer)


def relaxed_step(
    params: Params, cfg: Config, carry: RelaxedCarry, prepared: dict | None = None
) -> RelaxedCarry:
    """One control step of controller + kinematic body with the soft timer and soft latch;
    ``prepared``: ``controller.prepare(params, cfg)``, if already computed (else computed here).
    """
    prepared = controller.prepare(params, cfg) if prepared is None else prepared
    sensors = kinematic.sense(params, cfg, carry.body)
    prev = carry.ctrl
    new, commands = controller.walknet_step(
        params, cfg, prev.replace(time_in_state=carry.timer), sensors, prepared
    )
    s = new.swinging
    change = jnp.clip(jnp.abs(s - prev.swinging), 0.0, 1.0)
    timer = (1.0 - change) * (carry.timer + 1.0)
    units = motivation.read_units(new.activation)
    aep_x, pep_x = target_net.memories(units.leg[T.TARGET_FW], units.leg[T.TARGET_BW], params.swing)
    tables = prepared["edges"]
    fresh = target_net.rule4_target(
        sensors.foot_positions[:, 0], aep_x, pep_x, channels.gated(new.channel, tables), tables,
        params.rules, units.direction, channels.edges_of(cfg),
    )  # fmt: skip
    new = new.replace(time_in_state=timer, aep_target=s * prev.aep_target + (1.0 - s) * fresh)
    body = kinematic.advance(params, cfg, carry.body, commands)
    return RelaxedCarry(ctrl=new, body=body, timer=timer)


def run(params: Params, cfg: Config, carry: RelaxedCarry, n_steps: int):
    """Scan ``n_steps`` relaxed steps; returns (final carry, WindowRecord)."""
    prepared = controller.prepare(params, cfg)  # loop-invariant: once, outside the scan

    def body(c, _):
        c = relaxed_step(params, cfg, c, prepared)
        return c, (c.ctrl.swinging, c.body.pose[0])

    carry, (sw, x) = jax.lax.scan(body, carry, None, length=n_steps)
    bad = ~(jnp.all(jnp.isfinite(sw)) & jnp.all(jnp.isfinite(x)))
    return carry, WindowRecord(swinging=sw, x=x, diverged=bad.astype(jnp.float32))


def simulate_window(
    params: Params, cfg: Config, warmup: float, window: float, grad_warmup: bool = False
) -> WindowRecord:
    """Warm up for ``warmup`` s, then record ``window`` s (the truncated-gradient rollout).

    Args:
        params: one hexapod's parameters (differentiable).
        cfg: static configuration; ``cfg.soft`` should be True for gradients.
        warmup: seconds simulated before the window; its final state is cut from the gradient
            unless ``grad_warmup``.
        window: seconds recorded.
        grad_warmup: let gradients flow through the warm-up (full-horizon gradient).

    Returns:
        WindowRecord of ``round(window / ctrl_dt)`` samples.
    """
    carry = init_carry(params, cfg)
    n_warm = round(warmup / cfg.ctrl_dt)
    if n_warm > 0:
        carry, _ = run(params, cfg, carry, n_warm)
        if not grad_warmup:
            carry = jax.lax.stop_gradient(carry)
    _, rec = run(params, cfg, carry, round(window / cfg.ctrl_dt))
    return rec


def speed(rec: WindowRecord, dt: float) -> jax.Array:
    """Mean forward body speed over the window, m/s."""
    return (rec.x[-1] - rec.x[0]) / ((rec.x.shape[0] - 1) * dt)
