"""CMA-ES (DESIGN §7): the gradient-free baseline of the fits, and the hard-controller stage.

A plain (μ/μ_w, λ)-CMA-ES (Hansen 2016, "The CMA Evolution Strategy: A Tutorial",
arXiv:1604.00772, default strategy parameters of its Table 1: weighted recombination, cumulative
step-size adaptation, rank-one and rank-μ covariance updates) written out in NumPy, because no
maintained CMA-ES library (evosax, cma, nevergrad) is in the environment. It works on the same
unconstrained coordinates ``u`` as :func:`walknet_jax.fit.fit` (``θ = lo + (hi − lo)·sigmoid(u)``),
so bounds hold by construction, and it evaluates each generation as one jitted, vmapped call of
the loss — the loss may be anything finite-valued and need not be differentiable (the hard
controller's piecewise-constant gait statistics included). Non-finite losses rank last.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax.fit import optimize


@dataclasses.dataclass(frozen=True)
class CMAConfig:
    """CMA-ES settings (static).

    Attributes:
        generations: number of generations (each one vmapped loss call of ``popsize`` points).
        popsize: λ, points per generation (None: Hansen's default 4 + ⌊3 ln P⌋).
        sigma0: initial step size in unconstrained units.
        seed: NumPy seed of the samples.
        tol_sigma: stop when the step size falls below this.
        wall_budget: stop after the generation that reaches this much wall time, s, counted from
            the end of the first generation (which compiles); None: no limit.
    """

    generations: int = 40
    popsize: int | None = None
    sigma0: float = 0.5
    seed: int = 0
    tol_sigma: float = 1e-4
    wall_budget: float | None = None


@dataclasses.dataclass
class CMAResult:
    """Outcome of :func:`cmaes`.

    Attributes:
        theta: (P,) best physical values seen; ``loss`` its loss.
        history: (G,) best loss so far after each generation.
        history_wall_s: (G,) cumulative wall time after each generation, s (compile included
            in the first).
        evaluations: loss evaluations made.
        wall_s: total wall time, s.
    """

    theta: np.ndarray
    loss: float
    history: np.ndarray
    history_wall_s: np.ndarray
    evaluations: int
    wall_s: float


@dataclasses.dataclass(frozen=True)
class _Strategy:
    """Default strategy parameters of Hansen (2016), Table 1, for P parameters.

    Attributes:
        lam: λ, points per generation; ``mu``: μ = ⌊λ/2⌋ selected.
        w: (μ,) recombination weights (sum 1); ``mueff``: the variance-effective μ.
        cc, cs: cumulation constants of the rank-one path and of the step size.
        c1, cmu: learning rates of the rank-one and rank-μ covariance updates.
        damps: step-size damping; ``chin``: E‖N(0, I)‖.
    """

    lam: int
    mu: int
    w: np.ndarray
    mueff: float
    cc: float
    cs: float
    c1: float
    cmu: float
    damps: float
    chin: float


def _strategy(n: int, popsize: int | None) -> _Strategy:
    """Hansen's defaults for ``n`` parameters (``popsize`` None: λ = 4 + ⌊3 ln n⌋)."""
    lam = popsize or 4 + int(3 * math.log(n))
    mu = lam // 2
    w = math.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
    w = w / w.sum()
    mueff = 1.0 / np.sum(w**2)
    cs = (mueff + 2) / (n + mueff + 5)
    c1 = 2 / ((n + 1.3) ** 2 + mueff)
    return _Strategy(
        lam=lam,
        mu=mu,
        w=w,
        mueff=mueff,
        cc=(4 + mueff / n) / (n + 4 + 2 * mueff / n),
        cs=cs,
        c1=c1,
        cmu=min(1 - c1, 2 * (mueff - 2 + 1 / mueff) / ((n + 2) ** 2 + mueff)),
        damps=1 + 2 * max(0.0, math.sqrt((mueff - 1) / (n + 1)) - 1) + cs,
        chin=math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n**2)),
    )


@dataclasses.dataclass
class _Search:
    """The search distribution N(mean, σ² C) and its evolution paths (unconstrained units).

    Attributes:
        mean: (P,) mean; ``sigma``: step size; ``cov``: (P, P) covariance C.
        pc: (P,) evolution path of C; ``ps``: (P,) conjugate path of σ.
    """

    mean: np.ndarray
    sigma: float
    cov: np.ndarray
    pc: np.ndarray
    ps: np.ndarray


def _update(s: _Search, k: _Strategy, y_sel: np.ndarray, eig: tuple, generation: int) -> None:
    """One generation's update of ``s`` from the μ best steps ``y_sel`` (μ, P), best first.

    ``eig``: ``(d, vecs)``, the square roots of C's eigenvalues and its eigenvectors, as the
    samples were drawn. Hansen (2016), Eqs. 41–47: recombination, cumulative step-size
    adaptation, rank-one and rank-μ covariance updates.
    """
    d, vecs = eig
    n = len(s.mean)
    y_w = k.w @ y_sel
    s.mean = s.mean + s.sigma * y_w
    c_inv_sqrt = vecs @ np.diag(1 / d) @ vecs.T
    s.ps = (1 - k.cs) * s.ps + math.sqrt(k.cs * (2 - k.cs) * k.mueff) * (c_inv_sqrt @ y_w)
    ps_norm = np.linalg.norm(s.ps) / math.sqrt(1 - (1 - k.cs) ** (2 * (generation + 1)))
    hsig = ps_norm / k.chin < 1.4 + 2 / (n + 1)
    s.pc = (1 - k.cc) * s.pc + hsig * math.sqrt(k.cc * (2 - k.cc) * k.mueff) * y_w
    rank_mu = (y_sel.T * k.w) @ y_sel
    cov = (
        (1 - k.c1 - k.cmu) * s.cov
        + k.c1 * (np.outer(s.pc, s.pc) + (1 - hsig) * k.cc * (2 - k.cc) * s.cov)
        + k.cmu * rank_mu
    )
    s.cov = (cov + cov.T) / 2
    s.sigma *= math.exp((k.cs / k.damps) * (np.linalg.norm(s.ps) / k.chin - 1))


def cmaes(
    loss_fn: Callable[[jax.Array], jax.Array],
    specs: tuple[optimize.ParamSpec, ...],
    theta0,
    cfg: CMAConfig = CMAConfig(),
    batched_loss: Callable | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> CMAResult:
    """Minimise ``loss_fn`` with CMA-ES from the physical start ``theta0`` (P,).

    Args:
        loss_fn: pure JAX ``loss(theta (P,)) -> scalar``; jitted and vmapped over a generation.
        specs: the free parameters (bounds of the reparametrisation).
        theta0: (P,) physical start (the initial mean).
        cfg: settings.
        batched_loss: optional already-jitted ``(λ, P) -> (λ,)`` loss (reuse across calls to
            avoid recompiling); default ``jit(vmap(loss_fn))``.
        progress: optional callback ``(generation, best loss so far)``.

    Returns:
        CMAResult (best point, best-so-far history with wall times).
    """
    specs = tuple(specs)
    n = len(specs)
    k = _strategy(n, cfg.popsize)
    to_phys = jax.jit(lambda u: optimize.to_physical(specs, u))
    f = batched_loss or jax.jit(jax.vmap(loss_fn))
    rng = np.random.default_rng(cfg.seed)
    mean = np.asarray(optimize.to_unconstrained(specs, np.asarray(theta0, np.float32)), float)
    s = _Search(mean=mean, sigma=cfg.sigma0, cov=np.eye(n), pc=np.zeros(n), ps=np.zeros(n))
    best_u, best = mean.copy(), math.inf
    hist, walls, evals = [], [], 0
    start = time.perf_counter()
    for g in range(cfg.generations):
        vals_, vecs = np.linalg.eigh(s.cov)
        d = np.sqrt(np.maximum(vals_, 1e-20))
        z = rng.standard_normal((k.lam, n))
        y = z * d @ vecs.T  # y ~ N(0, C)
        x = s.mean + s.sigma * y
        loss = np.asarray(f(to_phys(jnp.asarray(x, jnp.float32))), float)
        evals += k.lam
        loss = np.where(np.isfinite(loss), loss, np.inf)  # non-finite losses rank last
        order = np.argsort(loss)
        if loss[order[0]] < best:
            best, best_u = float(loss[order[0]]), x[order[0]].copy()
        _update(s, k, y[order[: k.mu]], (d, vecs), g)
        hist.append(best)
        walls.append(time.perf_counter() - start)
        if progress is not None:
            progress(g, best)
        if s.sigma < cfg.tol_sigma:
            break
        if cfg.wall_budget is not None and walls[-1] - walls[0] >= cfg.wall_budget:
            break
    return CMAResult(
        theta=np.asarray(to_phys(jnp.asarray(best_u, jnp.float32)), float),
        loss=best,
        history=np.asarray(hist),
        history_wall_s=np.asarray(walls),
        evaluations=evals,
        wall_s=time.perf_counter() - start,
    )
