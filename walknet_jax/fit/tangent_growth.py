"""Why long-window derivatives explode: Lyapunov exponents of the tangent dynamics (DESIGN §7).

A derivative through ``n`` control steps is a product of ``n`` one-step Jacobians. Its growth
rate is the largest Lyapunov exponent λ₁ of the tangent dynamics along the trajectory (Benettin
et al. 1980; for recurrent networks, Mikhaeil et al. 2022: gradients diverge where λ₁ > 0 and
stay bounded on stable cycles): a derivative over ``W`` s grows like ``exp(λ₁ W)``.

:func:`lyapunov` propagates ``k`` tangent vectors with ``jax.jvp`` of one step and
re-orthonormalises them by QR every step, returning the per-step log growth of each (their
time averages are the ``k`` leading exponents, 1/s). It works for any step function on a carry
pytree; the float leaves are the tangent space, and ``frozen`` leaves (by path substring: the
body pose, time, fall flags — they do not feed back into the controller) are held at zero.
:func:`tangent_norms` follows the derivative of the state along one parameter direction
through the relaxed loop (``relax``) or the straight-through hard loop (``fit.straight``), and
:func:`growth_rate` fits its e-folding rate.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from walknet_jax.fit import relax
from walknet_jax.fit import straight as fit_straight
from walknet_jax.types import Config, Params

#: Carry leaves without feedback into the controller (tangents held at zero).
FROZEN = ("pose", ".time", "unstable_time", "fell", "body_velocity")


def flatten_carry(carry):
    """(float vector of the carry, ``join(vector, leaves) -> carry``)."""
    leaves, treedef = jax.tree_util.tree_flatten(carry)
    idx = [i for i, x in enumerate(leaves) if jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating)]
    vec, unravel = ravel_pytree([leaves[i] for i in idx])

    def join(v, current):
        parts, new = unravel(v), list(current)
        for j, i in enumerate(idx):
            new[i] = parts[j]
        return jax.tree_util.tree_unflatten(treedef, new)

    return vec, join


def feedback_mask(carry, frozen=FROZEN) -> jax.Array:
    def one(path, leaf):
        name = jax.tree_util.keystr(path)
        off = any(f in name for f in frozen)
        return jnp.zeros_like(leaf) if off else jnp.ones_like(leaf)

    return flatten_carry(jax.tree_util.tree_map_with_path(one, carry))[0]


def lyapunov(step, carry, n_steps: int, k: int = 3, seed: int = 0, frozen=FROZEN) -> jax.Array:
    """(n_steps, k) log growth per step of ``k`` orthonormalised tangent vectors (pure JAX).

    Args:
        step: ``carry -> carry`` (one control step, parameters closed over).
        carry: start (on the attractor: warm it up first).
        n_steps: steps to propagate.
        k: number of exponents.
        seed: seed of the initial tangent vectors.
        frozen: path substrings of leaves whose tangents are held at zero.
    """
    vec0, _ = flatten_carry(carry)
    mask = feedback_mask(carry, frozen).astype(vec0.dtype)
    q0 = jax.random.normal(jax.random.key(seed), (vec0.size, k)) * mask[:, None]
    q0 = jnp.linalg.qr(q0)[0]

    def body(state, _):
        c, q = state
        v, join = flatten_carry(c)
        leaves = jax.tree_util.tree_leaves(c)
        f = lambda x: flatten_carry(step(join(x, leaves)))[0]
        jq = jax.vmap(lambda t: jax.jvp(f, (v,), (t,))[1], in_axes=1, out_axes=1)(q)
        q_new, r = jnp.linalg.qr(jq * mask[:, None])
        d = jnp.diag(r)
        return (step(c), q_new * jnp.sign(d)[None, :]), jnp.log(jnp.abs(d) + 1e-30)

    return jax.lax.scan(body, (carry, q0), None, length=n_steps)[1]


def _loop(kind: str, tau: float, params: Params, key: jax.Array):
    """(step, initial carry, Config) of the relaxed or the straight-through loop."""
    if kind == "relaxed":
        cfg = Config(soft=True, tau_soft=tau)
        carry = relax.init_carry(params, cfg, jax.random.key_data(key))
        return (lambda p, c: relax.relaxed_step(p, cfg, c)), carry, cfg
    if kind == "straight":
        cfg = fit_straight.straight_config(tau)
        carry = fit_straight.init_carry(params, cfg, key)
        return (lambda p, c: fit_straight.straight_step(p, cfg, c)), carry, cfg
    raise ValueError(f"kind must be 'relaxed' or 'straight', got {kind!r}")


def tangent_norms(
    kind: str, tau: float, params_of, theta, direction, key, warmup: float, span: float
) -> jax.Array:
    """(n,) norm of the state's derivative along ``direction`` in θ, every step of ``span`` s
    after a ``warmup`` cut from the gradient (pure JAX): how a derivative through ``t`` s grows.

    Args:
        kind: ``'relaxed'`` or ``'straight'`` loop.
        tau: its temperature.
        params_of: ``θ -> Params``.
        theta: (P,) point.
        direction: (P,) tangent in θ.
        key: seed (jitter and noise table).
        warmup: s cut from the gradient before the span.
        span: s followed.
    """
    step, carry0, cfg = _loop(kind, tau, params_of(theta), key)
    n_warm, n = round(warmup / cfg.ctrl_dt), round(span / cfg.ctrl_dt)

    def trajectory(th):
        p = params_of(th)
        c = jax.lax.scan(lambda c, _: (step(p, c), None), carry0, None, length=n_warm)[0]
        c = jax.lax.stop_gradient(c)

        def one(c, _):
            c = step(p, c)
            return c, flatten_carry(c)[0]

        return jax.lax.scan(one, c, None, length=n)[1]

    mask = feedback_mask(carry0).astype(jnp.float32)
    _, dx = jax.jvp(trajectory, (theta,), (direction,))
    return jnp.linalg.norm(dx * mask[None, :], axis=1)


def growth_rate(norms: np.ndarray, dt: float = 0.01, skip: float = 1.0) -> float:
    """Least-squares slope of log norm against time after ``skip`` s, 1/s (e-fold rate)."""
    y = np.log(np.maximum(np.asarray(norms, float), 1e-30))
    t = np.arange(y.size) * dt
    keep = t >= skip
    return float(np.polyfit(t[keep], y[keep], 1)[0])
