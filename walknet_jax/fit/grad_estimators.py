"""Estimators of the derivative of an *expected* gait statistic (DESIGN §7), one sample per seed.

Setting: ``S(θ, z)`` is a pytree of statistics of the hard controller's swing record (a window
after a warm-up), ``z`` the seed's randomness (its PEP-jitter draws, ``fit.straight``). The
target is ``J(θ) = d E_z[S(θ, z)] / dθ``: the hard statistic is piecewise constant in θ for a
fixed seed, its expectation over the jitter is smooth (randomised smoothing; Duchi et al. 2012,
Suh et al. 2022). Every estimator returns one sample per seed, (N, …, P); their mean estimates
``J``, their spread is the estimator's variance.

- ``fd``: central differences ``(S(θ + h e_i, z) − S(θ − h e_i, z)) / 2h`` with common random
  numbers — the reference (unbiased for the secant of the expectation, noisy, 2P rollouts);
- ``es``: antithetic Gaussian smoothing in θ, ``(S(θ + σ s∘ε, z) − S(θ − σ s∘ε, z)) / 2σ · ε/s``
  (zeroth order; unbiased for the σ-smoothed expectation, ε ~ N(0, I), ``s`` per-parameter
  scales; Nesterov and Spokoiny 2017);
- ``straight``: forward-mode autodiff through the straight-through rollout
  (``fit.straight``: hard forward, sigmoid derivatives of temperature ``tau``, truncated every
  ``horizon`` s if given) — pathwise, first order;
- ``relaxed``: forward-mode autodiff through the relaxed rollout (``relax``: sigmoid gates in
  the forward pass too, the controller's own jitter stream) — the statistic of another model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp

from walknet_jax.fit import relax
from walknet_jax.fit import straight as fit_straight
from walknet_jax.types import Config, Params

ESTIMATORS = ("fd", "es", "straight", "relaxed")


@dataclasses.dataclass(frozen=True)
class Estimator:
    """One estimator and its settings (static, hashable).

    Attributes:
        kind: one of ``ESTIMATORS``.
        tau: temperature of the sigmoid derivatives (``straight``, ``relaxed``).
        horizon: truncation of the backpropagated span, s (``straight``; None: whole window).
        sigma: smoothing scale of ``es`` (in units of ``scale``); ``fd``: step in those units.
        label: name in tables and figures (default: derived from the settings).
    """

    kind: str
    tau: float = 0.5
    horizon: float | None = None
    sigma: float = 1.0
    label: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ESTIMATORS:
            raise ValueError(f"unknown estimator {self.kind!r}; estimators are {ESTIMATORS}")

    @property
    def name(self) -> str:
        if self.label:
            return self.label
        if self.kind == "straight":
            cut = "full" if self.horizon is None else f"H={self.horizon:g}s"
            return f"straight-through τ={self.tau:g} {cut}"
        if self.kind == "relaxed":
            return f"relaxed τ={self.tau:g}"
        return f"{self.kind} σ={self.sigma:g}"


@dataclasses.dataclass(frozen=True)
class Rollout:
    """What one sample simulates (static).

    Attributes:
        params_of: ``θ (P,) -> Params`` (pure JAX; e.g. ``fit.apply_specs`` on a base).
        observe: ``swinging (T, 6) -> pytree`` of statistics of the recorded window (with
            ``foot_x``: ``(swinging, foot x (T, 6) m) -> pytree``).
        warmup: hard warm-up before the window, s (cut from every gradient).
        window: recorded window, s.
        foot_x: also pass the feet's x to ``observe`` (hard and straight-through rollouts).
    """

    params_of: Callable[[jax.Array], Params]
    observe: Callable[[jax.Array], object]
    warmup: float
    window: float
    foot_x: bool = False

    def seen(self, rec) -> object:
        """``observe`` applied to a record (``fit.straight.StraightRecord``)."""
        return self.observe((rec.swinging, rec.foot_x) if self.foot_x else rec.swinging)


def hard_statistics(rollout: Rollout, theta: jax.Array, key: jax.Array):
    """The seed's hard statistics ``S(θ, z)`` (the straight-through forward pass)."""
    cfg = fit_straight.straight_config()
    rec = fit_straight.simulate(rollout.params_of(theta), cfg, key, rollout.warmup, rollout.window)
    return rollout.seen(rec)


def _relaxed_statistics(rollout: Rollout, tau: float, theta: jax.Array, key: jax.Array):
    if rollout.foot_x:
        raise ValueError("the relaxed rollout records no foot x")
    cfg = Config(soft=True, tau_soft=tau)
    params = rollout.params_of(theta)
    carry = relax.init_carry(params, cfg, jax.random.key_data(key))
    n_warm, n_win = round(rollout.warmup / cfg.ctrl_dt), round(rollout.window / cfg.ctrl_dt)
    carry = jax.lax.stop_gradient(relax.run(params, cfg, carry, n_warm)[0])
    return rollout.observe(relax.run(params, cfg, carry, n_win)[1].swinging)


def _straight_statistics(rollout: Rollout, tau: float, horizon, theta, key):
    cfg = fit_straight.straight_config(tau)
    params = rollout.params_of(theta)
    rec = fit_straight.simulate(params, cfg, key, rollout.warmup, rollout.window, horizon)
    return rollout.seen(rec)


def _difference_samples(rollout: Rollout, theta, key, directions, step):
    """``(S(θ + step·d) − S(θ − step·d)) / 2·step`` for each row d of ``directions``, (…, D)."""

    def one(d):
        plus = hard_statistics(rollout, theta + step * d, key)
        minus = hard_statistics(rollout, theta - step * d, key)
        return jax.tree_util.tree_map(lambda a, b: (a - b) / (2 * step), plus, minus)

    out = jax.vmap(one)(directions)
    return jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, 0, -1), out)


def sample(est: Estimator, rollout: Rollout, theta: jax.Array, key: jax.Array, scale: jax.Array):
    """One sample of ``dS/dθ`` for one seed: a pytree like ``S`` with a trailing (P,) axis.

    Args:
        est: the estimator.
        rollout: what is simulated and observed.
        theta: (P,) physical point.
        key: the seed (PRNG key); ``es`` draws its direction from it too.
        scale: (P,) per-parameter scale of the ``fd`` steps and ``es`` perturbations.
    """
    if est.kind == "straight":
        fn = lambda th: _straight_statistics(rollout, est.tau, est.horizon, th, key)
        return jax.jacfwd(fn)(theta)
    if est.kind == "relaxed":
        return jax.jacfwd(lambda th: _relaxed_statistics(rollout, est.tau, th, key))(theta)
    p = theta.shape[0]
    if est.kind == "fd":
        diff = _difference_samples(rollout, theta, key, jnp.eye(p) * scale, est.sigma)
        return jax.tree_util.tree_map(lambda x: x / scale, diff)
    eps = jax.random.normal(jax.random.fold_in(key, 7), (p,))
    diff = _difference_samples(rollout, theta, key, (eps * scale)[None], est.sigma)
    return jax.tree_util.tree_map(lambda x: x[..., 0:1] * eps / scale, diff)


def samples(est: Estimator, rollout: Rollout, theta, keys: jax.Array, scale) -> object:
    """:func:`sample` for every seed of ``keys`` (N,), one jitted, vmapped batch: (N, …, P)."""
    fn = jax.jit(jax.vmap(lambda k: sample(est, rollout, theta, k, scale)))
    return fn(keys)
