"""The control-step clock: every controller timer counts control steps (seed Sect. 3.2 windows).

Walknet runs at a fixed control period ``dt`` (``Config.ctrl_dt``, 0.01 s on Hector). Every
timer of the controller — a leg's time in its swing or stance state, rule 6's pulse, the levator
reflex — and the bodies' clocks count **control steps as int32**; no time is ever accumulated in
floating point. (A float32 clock that adds 0.01 s per step drifts: 37 × 0.01 = 0.36999992 < 0.37,
so a window "from 0.37 s" opened one step late.)

Convention:

* A timer ``k`` is 0 in the step of its event (the step whose motivation update makes a leg
  swing or stand, the step a reflex is triggered) and grows by 1 each step; it stands for the
  time ``k · dt`` since the event.
* A window ``[t0, t1)`` in seconds holds the steps ``{k : t0 ≤ k·dt < t1}``, i.e. the steps
  ``[steps(t0), steps(t1))`` with ``steps(t) = ceil(t/dt − TOLERANCE)``: the first step at or
  after ``t``. For a time that is a multiple of ``dt`` (0.27, 0.32, 0.37 s …, stored as float32
  Params and so up to ~1e-7 off) this is ``round(t/dt)``; for a time that is not (rule 1's
  ``delay_1b = 0.125 s`` at 0.45 m/s) it is what an exact decimal clock gives (steps 0 … 12,
  as the public Hector Walknet's Decimal clock: 12·0.01 < 0.125 ≤ 13·0.01). ``round`` would
  have to pick between 12 and 13 by a tie rule, ``floor`` would shorten every window of a
  multiple by float noise; ``ceil`` with a tolerance far above float32 error (1e-3 step, ~1e-7
  relative for windows under 10⁴ steps) and far below one step is exact for both kinds.
* Times that depend on Params (``delay_1b(v)``, a window start being fitted) are converted in
  every step from the Params, so they stay sweepable.
* With ``Config.soft`` the comparison is relaxed in continuous step units: ``k − t/dt`` goes
  through the sigmoid of ``gates.py`` (temperature ``tau_soft · scale``, ``scale`` in s), so a
  loss keeps its gradient with respect to the window's seconds. A soft timer may then be a
  float (``relax.py`` keeps its own continuous step count).

Seconds for records and sensors come from a step count by one multiplication (``seconds``),
never by accumulation, and go back to the step exactly (``step_at``, a rounding).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from walknet_jax.controller import gates
from walknet_jax.types import Config

#: Tolerance of ``steps`` in control steps: above float32 error of ``t / dt``, below one step.
TOLERANCE = 1e-3
#: Timer value of an event "long ago" (legs start in stance as if since 1 s), s.
LONG_AGO = 1.0


def steps(t, dt: float):
    """First control step at or after time ``t``: ``ceil(t/dt − TOLERANCE)``.

    Args:
        t: time(s) in s: a Python float (returns an ``int``) or an array (returns int32).
        dt: control period, s.

    Returns:
        The step count(s); ``steps(0.37, 0.01) == 37``, ``steps(0.125, 0.01) == 13``.
    """
    if isinstance(t, (int, float)):
        return math.ceil(t / dt - TOLERANCE)
    return jnp.ceil(jnp.asarray(t) / dt - TOLERANCE).astype(jnp.int32)


def seconds(k, dt: float):
    """Time ``k · dt`` of step count(s) ``k``, s (float32, one rounding: within an ulp of the
    decimal time; compare times as steps, ``step_at``, not as floats)."""
    return jnp.asarray(k).astype(jnp.float32) * dt


def step_at(time, dt: float):
    """The step count (int32) of a time ``time`` that ``seconds`` made (exact: round)."""
    return jnp.round(jnp.asarray(time) / dt).astype(jnp.int32)


def window(k, t0, t1, dt: float, cfg: Config, scale: float = 0.1):
    """``1[steps(t0) ≤ k < steps(t1)]``: step ``k`` lies in the window ``[t0, t1)`` s.

    Soft (``cfg.soft``): the product of ``sigmoid((k − t0/dt)/T)`` and
    ``sigmoid((t1/dt − k)/T)``, ``T = tau_soft · scale / dt`` steps (``scale`` in s).

    Args:
        k: timer(s), steps (int32; a float in soft mode).
        t0: window start, s (Params or float).
        t1: window end, s (Params or float).
        dt: control period, s.
        cfg: static configuration (hard or soft).
        scale: natural time scale of the soft relaxation, s.

    Returns:
        float32, the broadcast shape of the arguments.
    """
    if cfg.soft:
        k = jnp.asarray(k, jnp.float32)
        return gates.window(k, t0 / dt, t1 / dt, cfg, scale / dt)
    return ((k >= steps(t0, dt)) & (k < steps(t1, dt))).astype(jnp.float32)


def before(k, t, dt: float, cfg: Config, scale: float = 0.1):
    """``1[k < steps(t)]``: step ``k`` comes before time ``t`` (soft: ``sigmoid((t/dt − k)/T)``)."""
    if cfg.soft:
        return gates.above(t / dt - jnp.asarray(k, jnp.float32), cfg, scale / dt)
    return (k < steps(t, dt)).astype(jnp.float32)


def long_ago(dt: float, shape=(6,)) -> np.ndarray:
    """int32 timers of events ``LONG_AGO`` in the past (initial states)."""
    return np.full(shape, steps(LONG_AGO, dt), dtype=np.int32)
