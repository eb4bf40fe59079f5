"""Hard comparisons and their smooth relaxation (DESIGN §7).

Every threshold decision of the controller (PEP crossing, rule windows, ground contact, rule
timers) goes through these functions. With ``Config.soft = False`` they are exact step
functions; with ``Config.soft = True`` they are sigmoids of temperature ``Config.tau_soft × scale``
(``scale`` is the natural unit of the compared quantity: m for positions, s for times), which
converge to the step functions as ``tau_soft → 0``.

With ``Config.straight_through`` as well they are straight-through estimators (Bengio et al.
2013, arXiv:1308.3432): the forward value is the hard step, and only the derivative is that of a
surrogate — here the one-sided ramp ``clip(x / w, 0, 1)``, ``w = tau_soft × scale``, so the
derivative is ``1/w`` on ``0 ≤ x < w`` and 0 elsewhere. Summed over the samples of a crossing it
is ``1 / (change of x per step)`` whenever ``w`` spans a whole number of steps' change: the
derivative of the crossing's sub-step time, which is what moves an event. A symmetric sigmoid
would put half of it before the event and, sampled once at a fast switch, misses it by factors
of 2–5 (``results/fit/gradients``). :func:`crossing` does the same exactly for a signal whose
last sample is known (the swing/stance winner-take-all).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from walknet_jax.types import Config


def above(x: jnp.ndarray, cfg: Config, scale: float = 1.0) -> jnp.ndarray:
    """``1[x ≥ 0]`` (hard), ``sigmoid(x / (tau_soft·scale))`` (soft) or the hard value with the
    ramp's derivative (straight-through); float32, same shape."""
    hard = (x >= 0).astype(jnp.float32)
    if cfg.soft and cfg.straight_through:
        ramp = jnp.clip(x / (cfg.tau_soft * scale), 0.0, 1.0)
        return hard + (ramp - jax.lax.stop_gradient(ramp))
    if cfg.soft:
        return jax.nn.sigmoid(x / (cfg.tau_soft * scale))
    return hard


def crossing(
    x: jnp.ndarray,
    x_prev: jnp.ndarray,
    cfg: Config,
    scale: float = 1.0,
    inclusive: bool = False,
) -> jnp.ndarray:
    """``1[x > 0]`` (``1[x ≥ 0]`` if ``inclusive``) of a signal sampled every step (``x_prev``:
    its last sample).

    Hard: the step function. Soft: as :func:`above`. Straight-through: the hard value, whose
    derivative is that of the fraction of the last step spent above 0 when ``x`` is
    interpolated linearly between the samples (``x / (x − x_prev)`` at an upward crossing,
    ``x_prev / (x_prev − x)`` at a downward one, no derivative between crossings): a crossing
    ``ε`` s earlier reads as ``ε / dt`` more of the state in that step — the sub-step shift of
    the event, also where ``x`` jumps across 0 in one step (a PEP threshold moved by a rule),
    where a surrogate of fixed width sees nothing.
    """
    x, x_prev = jnp.asarray(x), jnp.asarray(x_prev)
    on = (x >= 0) if inclusive else (x > 0)
    was = (x_prev >= 0) if inclusive else (x_prev > 0)
    hard = on.astype(jnp.float32)
    if not cfg.soft:
        return hard
    if not cfg.straight_through:
        return jax.nn.sigmoid(x / (cfg.tau_soft * scale))
    up, down = on & ~was, ~on & was
    gap = jnp.where(up | down, x - x_prev, 1.0)
    frac = jnp.where(up, x / gap, jnp.where(down, -x_prev / gap, 0.0))
    return hard + (frac - jax.lax.stop_gradient(frac))


def window(x: jnp.ndarray, lo: jnp.ndarray, hi: jnp.ndarray, cfg: Config, scale: float = 1.0):
    """``1[lo ≤ x < hi]`` (hard), the product of two soft steps (soft) or the hard value with the
    derivative of two ramps, one at each edge (straight-through; each ramp at most half the
    window wide, so that shifting the whole window moves its start and its end, instead of the
    two ramps' slopes cancelling inside a narrow window)."""
    hard = ((x >= lo) & (x < hi)).astype(jnp.float32)
    if not cfg.soft:
        return hard
    if cfg.straight_through:
        width = jnp.minimum(cfg.tau_soft * scale, 0.5 * jnp.maximum(hi - lo, 1e-9))
        ramps = jnp.clip((x - lo) / width, 0.0, 1.0) * jnp.clip((hi - x) / width, 0.0, 1.0)
        return hard + (ramps - jax.lax.stop_gradient(ramps))
    return above(x - lo, cfg, scale) * above(hi - x, cfg, scale)
