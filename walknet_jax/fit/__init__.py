"""Fitting Walknet's parameters to insect gait data (DESIGN §7).

The package itself is the optimiser of ``optimize``: ``walknet_jax.fit(loss_fn, specs,
init_theta, cfg)`` calls :func:`fit` (multi-start, bounded, optax Adam on an autodiff,
evolution-strategies or mixed gradient), its free parameters are :class:`ParamSpec`, its
settings :class:`FitConfig` (all re-exported from ``optimize``). The hard controller is
piecewise constant in its parameters, so the gradient fits run a relaxed controller
(``relax``, ``soft_gait``) or a straight-through one (``straight``); CMA-ES (``cma``) is the
gradient-free baseline and the hard-controller stage. ``walknet fit`` is ``report.run``.

Modules:

- ``optimize`` — ``fit``, ``ParamSpec``, ``FitConfig``: the jit boundary of fitting;
- ``cma`` — CMA-ES on the same bounded coordinates;
- ``relax`` — the relaxed closed loop: soft controller, kinematic body, truncated windows;
- ``soft_gait`` — differentiable gait statistics of a soft swing record (DESIGN §6);
- ``straight`` — straight-through rollouts: hard forward pass, relaxed derivative;
- ``targets`` — fit problems: model statistics, losses, the synthetic, fly and stick targets;
- ``fly`` — the fly Spotlight clip: swing/stance, gait statistics, the fly-scaled preset;
- ``recovery`` — recovery of rule parameters from simulated trajectories (the synthetic target);
- ``edges`` — a 24-parameter recovery problem: per-edge rule strengths, per-leg AEP/PEP;
- ``report`` — ``walknet fit``: run a problem, write fit.json and its figures;
- ``compare`` — gradient fits vs CMA-ES on one loss (``python -m walknet_jax.fit.compare``);
- ``race`` — all methods on one device, loss vs wall time (``python -m walknet_jax.fit.race``);
- ``grad_estimators`` — estimators of the derivative of an expected gait statistic;
- ``grad_study`` — the estimators against window length (``python -m walknet_jax.fit.grad_study``);
- ``tangent_growth`` — why long-window derivatives explode: Lyapunov exponents;
- ``stride_map`` — d period / dθ from one stride by implicit differentiation of the orbit.
"""

import walknet_jax
from walknet_jax.fit.optimize import (
    FitConfig,
    FitResult,
    ParamSpec,
    antithetic,
    apply_specs,
    fit,
    mixed_gradient,
    random_starts,
    to_physical,
    to_unconstrained,
)

__all__ = [
    "FitConfig",
    "FitResult",
    "ParamSpec",
    "antithetic",
    "apply_specs",
    "fit",
    "mixed_gradient",
    "random_starts",
    "to_physical",
    "to_unconstrained",
]

walknet_jax.callable_module(__name__)  # walknet_jax.fit(...) calls fit()
