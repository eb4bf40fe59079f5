"""Implicit differentiation of the relaxed gait's periodic orbit (DESIGN §7): d period / dθ from
one stride instead of a long window.

On a periodic gait of period ``T`` the state ``x*`` returns to itself, ``Φ_T(x*, θ) = x*``
(``Φ_T``: the relaxed loop run for ``T`` s, ``relax.relaxed_step``). Differentiating this fixed
point and fixing the phase along the orbit (Poincaré's phase condition ``f(x*)ᵀ δx = 0``) gives
the bordered linear system of the shooting method (Seydel 2010, *Practical Bifurcation and
Stability Analysis*, ch. 7):

    [ J − I   f ] [ δx ]   [ −B δθ ]
    [ fᵀ      0 ] [ δT ] = [   0   ]

with ``J = ∂Φ/∂x`` over one stride (its eigenvalues are the Floquet multipliers: one ≈ 1 along
the orbit, the others inside the unit circle on a stable gait), ``B = ∂Φ/∂θ`` and ``f`` the flow
(state change per second). ``δT/δθ`` is the derivative of the steady-state period; it costs one
stride's Jacobians (``jax.jacfwd`` over ``round(T / dt)`` steps), whereas a long window's
derivative explodes with the largest multiplier outside the unit circle. In discrete time the
stride is ``N = round(T / dt)`` steps and the flow is the one-step difference over ``dt``.

The multipliers are also the diagnosis: a relaxed gait with a multiplier of modulus > 1 has no
stable orbit to differentiate, and its long-window derivatives grow by that factor per stride.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax.fit import relax
from walknet_jax.fit.tangent_growth import feedback_mask, flatten_carry
from walknet_jax.types import Config


def _carry(params, cfg: Config, key) -> relax.RelaxedCarry:
    return relax.init_carry(params, cfg, jax.random.key_data(key))


def onset_times(swing: np.ndarray, dt: float, leg: int = 0) -> np.ndarray:
    """Times (s) at which leg ``leg``'s soft swing indicator crosses 0.5 upward, interpolated."""
    s = np.asarray(swing)[:, leg]
    k = np.flatnonzero((s[:-1] < 0.5) & (s[1:] >= 0.5))
    return (k + (0.5 - s[k]) / (s[k + 1] - s[k])) * dt


def orbit(params, cfg: Config, key, warmup: float = 30.0, span: float = 20.0):
    """A point of the relaxed attractor at an L1 swing onset and the attractor's period.

    Returns:
        (carry at the first L1 onset after ``warmup``, period s (mean interval over ``span``),
        spread of the intervals s (0 on a periodic orbit of the discrete loop up to ± dt)).
    """
    n_warm, n = round(warmup / cfg.ctrl_dt), round(span / cfg.ctrl_dt)
    carry = jax.jit(lambda c: relax.run(params, cfg, c, n_warm)[0])(_carry(params, cfg, key))
    step = jax.jit(lambda c: relax.run(params, cfg, c, 1)[0])
    _, rec = jax.jit(lambda c: relax.run(params, cfg, c, n))(carry)
    times = onset_times(np.asarray(rec.swinging), cfg.ctrl_dt)
    if times.size < 3:
        raise ValueError("the relaxed gait has fewer than 3 L1 swings in the span: no stride")
    intervals = np.diff(times)
    for _ in range(int(np.ceil(times[0] / cfg.ctrl_dt))):
        carry = step(carry)
    return carry, float(intervals.mean()), float(intervals.std())


def implicit_period(params_of, theta, cfg: Config, key, warmup: float = 30.0) -> dict:
    """d(period)/dθ of the relaxed gait by implicit differentiation of its periodic orbit.

    Args:
        params_of: ``θ (P,) -> Params``; theta: (P,) point.
        cfg: relaxed Config (``soft=True``).
        key: seed of the controller's state (jitter stream; keep the jitter at 0 here).
        warmup: s simulated before the orbit point is taken.

    Returns:
        dict: ``period_s``, ``interval_sd_s``, ``dperiod_dtheta`` (P,), ``multipliers`` (moduli of
        the stride Jacobian's eigenvalues, descending, over the ``dimension`` state components
        that feed back and change), ``steps`` (N), ``residual`` (relative size of
        ``Φ_N(x*) − x*``: 0 on an orbit that closes in N steps).
    """
    theta = jnp.asarray(theta, jnp.float32)
    params = params_of(theta)
    carry, period, spread = orbit(params, cfg, key, warmup)
    n = max(round(period / cfg.ctrl_dt), 1)
    x0, join = flatten_carry(carry)
    leaves = jax.tree_util.tree_leaves(carry)
    keep = np.flatnonzero(np.asarray(feedback_mask(carry)) > 0)

    def flow(x, th, steps):
        c, _ = relax.run(params_of(th), cfg, join(x, leaves), steps)
        return flatten_carry(c)[0]

    jac_x = jax.jit(jax.jacfwd(lambda x: flow(x, theta, n)))(x0)
    jac_t = jax.jit(jax.jacfwd(lambda th: flow(x0, th, n)))(theta)
    end = flow(x0, theta, n)
    f_end = (flow(x0, theta, n + 1) - end) / cfg.ctrl_dt
    f_start = (flow(x0, theta, 1) - x0) / cfg.ctrl_dt
    full = np.asarray(jac_x)
    moving = np.abs(full - np.eye(full.shape[0])).sum(0) + np.abs(full - np.eye(full.shape[0])).sum(
        1
    )
    keep = keep[moving[keep] > 0]  # components the stride leaves exactly unchanged drop out
    J = full[np.ix_(keep, keep)]
    B = np.asarray(jac_t)[keep]
    d = keep.size
    A = np.zeros((d + 1, d + 1))
    A[:d, :d] = J - np.eye(d)
    A[:d, d] = np.asarray(f_end)[keep]
    A[d, :d] = np.asarray(f_start)[keep]
    rhs = np.zeros((d + 1, B.shape[1]))
    rhs[:d] = -B
    sol = np.linalg.lstsq(A, rhs, rcond=None)[0]
    mult = np.sort(np.abs(np.linalg.eigvals(J)))[::-1]
    residual = np.linalg.norm(np.asarray(end - x0)[keep]) / (np.linalg.norm(np.asarray(x0)[keep]))
    return {
        "period_s": period,
        "interval_sd_s": spread,
        "dperiod_dtheta": sol[d].tolist(),
        "multipliers": mult[:8].tolist(),
        "steps": n,
        "dimension": int(keep.size),
        "residual": float(residual),
    }


def fd_period(params_of, theta, steps, cfg: Config, key, warmup=30.0, span=20.0) -> dict:
    """Central finite differences of the relaxed steady-state period (mean L1 interval)."""
    theta = np.asarray(theta, np.float32)
    out = []
    for i, h in enumerate(steps):
        e = np.zeros_like(theta)
        e[i] = h
        plus = orbit(params_of(jnp.asarray(theta + e)), cfg, key, warmup, span)[1]
        minus = orbit(params_of(jnp.asarray(theta - e)), cfg, key, warmup, span)[1]
        out.append((plus - minus) / (2 * h))
    return {"dperiod_dtheta": out, "steps": list(map(float, steps))}
