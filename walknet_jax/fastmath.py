"""Vectorisable float32 ``atan2`` and ``arccos`` for the CPU hot path of the kinematic closed loop.

XLA's CPU backend evaluates ``atan2`` (and ``arccos``, which lowers to it) element by element
at 20–30 ns each (its ``sin`` / ``cos`` are already vectorised polynomials), which made the
three inverse kinematics of every control step the largest cost of the kinematic closed loop.
These versions are built from adds, multiplies, one division and selects, so XLA fuses and
vectorises them (≈ 1.5 ns per element). They use the Cephes single-precision range reduction
and minimax polynomial (S. L. Moshier, Cephes Math Library, ``atanf.c``): absolute error
≤ 3e-7 rad, as ``jnp.arctan2`` / ``jnp.arccos`` in float32 (``tests/test_fastmath.py``). NaN in
gives NaN out; every branch is finite where it is not selected, so gradients are clean.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

_TAN_PI_8 = float(np.tan(np.pi / 8))
_TINY = 1e-30


def atan2(y: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
    """``jnp.arctan2(y, x)`` to float32 accuracy, in (−π, π]; ``atan2(0, 0) = 0``."""
    ax, ay = jnp.abs(x), jnp.abs(y)
    mx, mn = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    # Reduce a = mn / mx ∈ [0, 1] to |t| ≤ tan(π/8): atan(a) = π/4 + atan((a − 1) / (a + 1)).
    big = mn > _TAN_PI_8 * mx
    t = jnp.where(big, mn - mx, mn) / jnp.where(big, mn + mx, jnp.maximum(mx, _TINY))
    z = t * t
    p = (
        ((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z - 3.33329491539e-1
    ) * z * t + t
    # (an added select constant, not a select between two expressions: XLA CPU vectorises it)
    r = p + jnp.where(big, np.pi / 4, 0.0)
    r = jnp.where(ay > ax, np.pi / 2 - r, r)
    r = jnp.where(x < 0, np.pi - r, r)
    return jnp.where(y < 0, -r, r)


def arccos(x: jnp.ndarray) -> jnp.ndarray:
    """``jnp.arccos(x)`` for x ∈ [−1, 1] (as ``atan2(√(1 − x²), x)``), in [0, π]."""
    return atan2(jnp.sqrt(jnp.maximum((1.0 - x) * (1.0 + x), 0.0)), x)
