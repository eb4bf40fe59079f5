"""Hard comparisons and their smooth relaxation (DESIGN §7).

Every threshold decision of the controller (PEP crossing, rule windows, ground contact, rule
timers) goes through these two functions. With ``Config.soft = False`` they are exact step
functions; with ``Config.soft = True`` they are sigmoids of temperature ``Config.tau_soft × scale``
(``scale`` is the natural unit of the compared quantity: m for positions, s for times), which
converge to the step functions as ``tau_soft → 0``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from walknet_jax.types import Config


def above(x: jnp.ndarray, cfg: Config, scale: float = 1.0) -> jnp.ndarray:
    """``1[x ≥ 0]`` (hard) or ``sigmoid(x / (tau_soft·scale))`` (soft); float32, same shape."""
    if cfg.soft:
        return jax.nn.sigmoid(x / (cfg.tau_soft * scale))
    return (x >= 0).astype(jnp.float32)


def window(x: jnp.ndarray, lo: jnp.ndarray, hi: jnp.ndarray, cfg: Config, scale: float = 1.0):
    """``1[lo ≤ x < hi]`` (hard) or the product of two soft steps (soft)."""
    if cfg.soft:
        return above(x - lo, cfg, scale) * above(hi - x, cfg, scale)
    return ((x >= lo) & (x < hi)).astype(jnp.float32)
