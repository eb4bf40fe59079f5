"""Fitting Params to target statistics (DESIGN §7): the jit boundary of fitting.

A fit has

- a list of :class:`ParamSpec` — which Params fields are free, their bounds and units; the
  optimiser works on unconstrained ``u`` with ``θ = lo + (hi − lo)·sigmoid(u)`` (bounded
  reparametrisation);
- a loss ``loss_fn(theta) -> scalar`` in pure JAX (``theta``: (P,) physical values), usually
  weighted squared differences of differentiable gait statistics (``fit.soft_gait``) of a relaxed,
  truncated rollout (``relax``) against targets (``fit.targets``);
- optax Adam with global-norm gradient clipping, run for several random starts at once
  (``vmap`` over starts), with per-start early stopping (a start freezes after ``patience``
  steps without improving its best loss by ``min_delta``), and checkpoint / resume of long fits
  (``DIR/checkpoint.npz`` + ``checkpoint.json``, written every ``checkpoint_every`` steps).

Three gradient estimators share everything else:

- ``grad='ad'``: reverse-mode automatic differentiation of the loss (through the relaxed
  rollout, or the straight-through hard rollout of ``fit.straight``);
- ``grad='es'``: antithetic Gaussian smoothing (evolution-strategies estimate of the gradient of
  the loss smoothed at scale ``es_sigma`` in ``u``), gradient-free. The relaxed
  Walknet rollout is only piecewise smooth (``relax`` lists the hard decisions left) and its
  gradients explode over windows longer than about a second, so the long-window fits of
  ``walknet fit`` use ``'es'``; ``'ad'`` is exact on short horizons (tests);
- ``grad='mix'``: the autodiff gradient as a control variate of the ES estimate (Suh et al.
  2022 mix first- and zeroth-order estimates by their variance): with directional differences
  ``d_i`` along ``ε_i`` and the autodiff gradient ``g``, ``ĝ = c·g + mean_i (d_i − c·ε_iᵀg)·ε_i``
  where ``c`` (clipped to [0, 2]) is the least-squares fit of the ``d_i`` by ``ε_iᵀg`` — the
  share of the zeroth-order signal the first-order gradient explains. ``ĝ`` stays an estimate
  of the smoothed gradient however biased ``g`` is, and has the variance of the residual only.

The fully gradient-free baseline is CMA-ES (``fit.cma``), on the same bounded coordinates;
``fit.compare`` compares the three on one loss (loss vs wall time).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from walknet_jax.struct import get_path, set_path
from walknet_jax.types import Params


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One free parameter of a fit.

    Attributes:
        name: short name (JSON key).
        path: dotted Params path (``struct.get_path``), e.g. ``"swing.gain"``.
        lo, hi: bounds of the physical value.
        unit: unit of the physical value (``"1"`` for a dimensionless factor).
        mode: ``'set'`` (field := θ, broadcast or at ``index``), ``'scale'`` (field := base·θ),
            ``'shift'`` (field := base + θ).
        index: element of a vector field that ``'set'`` replaces (None: the whole field).
    """

    name: str
    path: str
    lo: float
    hi: float
    unit: str = "1"
    mode: str = "set"
    index: int | None = None

    def apply(self, params: Params, value: jax.Array) -> Params:
        """Params with this parameter set to the physical ``value`` (scalar)."""
        base = get_path(params, self.path)
        if self.mode == "scale":
            new = base * value
        elif self.mode == "shift":
            new = base + value
        elif self.index is not None:
            new = base.at[self.index].set(value)
        else:
            new = jnp.broadcast_to(value, jnp.shape(base)).astype(jnp.float32)
        return set_path(params, self.path, new)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def apply_specs(params: Params, specs: tuple[ParamSpec, ...], theta: jax.Array) -> Params:
    """Params with every free parameter set from ``theta`` (P,) physical values."""
    for k, spec in enumerate(specs):
        params = spec.apply(params, theta[k])
    return params


def _bounds(specs) -> tuple[jax.Array, jax.Array]:
    return jnp.array([s.lo for s in specs]), jnp.array([s.hi for s in specs])


def to_physical(specs, u: jax.Array) -> jax.Array:
    """Unconstrained (..., P) → physical values inside the bounds."""
    lo, hi = _bounds(specs)
    return lo + (hi - lo) * jax.nn.sigmoid(u)


def to_unconstrained(specs, theta) -> jax.Array:
    """Physical (..., P) values (strictly inside the bounds) → unconstrained."""
    lo, hi = _bounds(specs)
    z = jnp.clip((jnp.asarray(theta) - lo) / (hi - lo), 1e-4, 1 - 1e-4)
    return jnp.log(z) - jnp.log1p(-z)


def random_starts(specs, n: int, seed: int = 0, margin: float = 0.05) -> np.ndarray:
    """(n, P) uniform random physical starts inside the bounds (``margin`` of the range off)."""
    lo, hi = (np.asarray(b) for b in _bounds(specs))
    z = np.random.default_rng(seed).uniform(margin, 1 - margin, (n, len(specs)))
    return lo + (hi - lo) * z


@dataclasses.dataclass(frozen=True)
class FitConfig:
    """Optimiser settings (static).

    Attributes:
        steps: maximum optimiser steps.
        lr: Adam learning rate (in unconstrained units).
        clip: global-norm gradient clip.
        grad: ``'ad'`` or ``'es'`` (module doc).
        lr_final: learning rate at the last step (cosine decay from ``lr``).
        es_sigma: smoothing scale of ``'es'`` in unconstrained units at the first step.
        es_sigma_final: smoothing scale at the last step (geometric annealing).
        es_pairs: antithetic perturbation pairs per start and step.
        patience: steps without improvement before a start freezes (early stopping).
        min_delta: improvement of the best loss that counts.
        checkpoint_every: steps between checkpoints (when a checkpoint directory is given).
        seed: PRNG seed of the ES perturbations.
        wall_budget: stop after the step that reaches this much wall time, s, counted from the
            end of the first step (which compiles); None: no limit.
    """

    steps: int = 100
    lr: float = 0.1
    lr_final: float = 0.01
    clip: float = 1.0
    grad: str = "es"
    es_sigma: float = 0.15
    es_sigma_final: float = 0.02
    es_pairs: int = 4
    patience: int = 25
    min_delta: float = 1e-5
    checkpoint_every: int = 10
    seed: int = 0
    wall_budget: float | None = None


@dataclasses.dataclass
class FitResult:
    """Outcome of :func:`fit`.

    Attributes:
        best_theta: (S, P) best physical values per start; ``best_loss`` (S,).
        history: (n_steps, S) loss at each step per start (NaN after a start froze).
        best_start: index of the start with the lowest loss.
        steps_run: optimiser steps executed (this call and resumed ones together).
        wall_s: wall time of this call, s; ``history_wall_s`` (n_steps,) cumulative.
    """

    best_theta: np.ndarray
    best_loss: np.ndarray
    history: np.ndarray
    best_start: int
    steps_run: int
    wall_s: float
    history_wall_s: np.ndarray

    @property
    def theta(self) -> np.ndarray:
        """(P,) best physical values over all starts."""
        return self.best_theta[self.best_start]


def antithetic(loss_u, u, key, sigma, pairs: int, center: bool = True):
    """Antithetic evaluations of ``loss_u`` around ``u`` (P,): ``ε ~ N(0, I)`` (pairs, P).

    Returns:
        (``loss_u(u)`` if ``center`` else the first perturbed value, ε, the differences
        ``L(u + σε_i) − L(u − σε_i)`` (pairs,), non-finite ones set to 0), one vmapped batch.
    """
    eps = jax.random.normal(key, (pairs, u.shape[0]))
    pts = jnp.concatenate(([u[None]] if center else []) + [u + sigma * eps, u - sigma * eps])
    vals = jax.vmap(loss_u)(pts)
    c = int(center)
    diff = vals[c : c + pairs] - vals[c + pairs :]
    return vals[0], eps, jnp.where(jnp.isfinite(diff), diff, 0.0)


def mixed_gradient(loss_u, u, key, sigma, pairs: int):
    """``grad='mix'`` (module doc): the autodiff gradient as a control variate of the ES estimate.

    Returns:
        (loss at ``u``, (P,) gradient estimate).
    """
    val, g1 = jax.value_and_grad(loss_u)(u)
    g1 = jnp.where(jnp.isfinite(g1), g1, 0.0)
    _, eps, diff = antithetic(loss_u, u, key, sigma, pairs, center=False)
    diff = diff / (2 * sigma)  # directional derivatives d_i
    pred = eps @ g1
    c = jnp.clip(jnp.sum(diff * pred) / (jnp.sum(pred**2) + 1e-30), 0.0, 2.0)
    g = c * g1 + jnp.mean((diff - c * pred)[:, None] * eps, axis=0)
    return val, jnp.where(jnp.isfinite(g), g, 0.0)


def _make_step(loss_fn, specs, cfg: FitConfig, opt):
    loss_u = lambda u: loss_fn(to_physical(specs, u))

    if cfg.grad == "ad":

        def value_grad(u, key, sigma):
            del key, sigma
            return jax.value_and_grad(loss_u)(u)
    elif cfg.grad == "es":

        def value_grad(u, key, sigma):
            val, eps, diff = antithetic(loss_u, u, key, sigma, cfg.es_pairs)
            g = jnp.mean(diff[:, None] * eps, axis=0) / (2 * sigma)
            return val, jnp.where(jnp.isfinite(g), g, 0.0)
    elif cfg.grad == "mix":

        def value_grad(u, key, sigma):
            return mixed_gradient(loss_u, u, key, sigma, cfg.es_pairs)
    else:
        raise ValueError(f"FitConfig.grad must be 'ad', 'es' or 'mix', got {cfg.grad!r}")

    def one(u, state, key, active, sigma):
        val, g = value_grad(u, key, sigma)
        g = jnp.where(jnp.isfinite(g), g, 0.0)
        upd, new_state = opt.update(g, state, u)
        u_new = jnp.where(active, optax.apply_updates(u, upd), u)
        return u_new, new_state, val

    return jax.jit(jax.vmap(one, in_axes=(0, 0, 0, 0, None)))


@dataclasses.dataclass
class _Loop:
    """State of the optimiser loop over S starts (host arrays; what a checkpoint holds).

    Attributes:
        u: (S, P) unconstrained values.
        state: optax state of every start (leaves with a leading S axis).
        best_u: (S, P) unconstrained values of each start's best loss.
        best_loss: (S,) best loss of each start.
        since: (S,) steps since each start last improved (it stops at ``patience``).
        history: per step, (S,) losses (NaN for stopped starts).
        walls: per step, wall time since the first step, s (continued over resumes).
        step: steps done before this call (those of a resumed checkpoint).
    """

    u: np.ndarray
    state: object
    best_u: np.ndarray
    best_loss: np.ndarray
    since: np.ndarray
    history: list
    walls: list
    step: int = 0


def _save(path: Path, loop: _Loop, step: int, meta: dict) -> None:
    """Write ``loop`` after ``step`` steps as ``checkpoint.npz`` + ``checkpoint.json``."""
    leaves = jax.tree_util.tree_leaves(loop.state)
    arrays = {f"opt_{i}": np.asarray(x) for i, x in enumerate(leaves)}
    tmp = path / "checkpoint.tmp.npz"
    np.savez(
        tmp,
        u=loop.u,
        best_u=loop.best_u,
        best_loss=loop.best_loss,
        since=loop.since,
        history=np.asarray(loop.history),
        walls=np.asarray(loop.walls),
        **arrays,
    )
    tmp.replace(path / "checkpoint.npz")
    (path / "checkpoint.json").write_text(json.dumps(meta | {"step": step}, indent=1))


def _resume(path: Path, meta: dict, loop: _Loop) -> _Loop:
    """``loop`` continued from ``path``'s checkpoint if it has the same ``meta`` (specs,
    starts, settings), else ``loop`` unchanged."""
    if not (path / "checkpoint.json").exists():
        return loop
    old = json.loads((path / "checkpoint.json").read_text())
    if {k: old[k] for k in meta} != json.loads(json.dumps(meta)):
        return loop
    z = np.load(path / "checkpoint.npz")
    treedef = jax.tree_util.tree_structure(loop.state)
    state = jax.tree_util.tree_unflatten(
        treedef, [jnp.asarray(z[f"opt_{i}"]) for i in range(treedef.num_leaves)]
    )
    return _Loop(
        u=z["u"],
        state=state,
        best_u=z["best_u"],
        best_loss=z["best_loss"],
        since=z["since"],
        history=list(z["history"]),
        walls=list(z["walls"]),
        step=int(old["step"]),
    )


def _record(loop: _Loop, u_new, state, vals, active: np.ndarray, min_delta: float) -> np.ndarray:
    """Take one step's result into ``loop``: best values, patience counters, history.

    ``vals`` (S,) are the losses at ``loop.u`` (before the step); non-finite ones count as
    +inf. Returns them so.
    """
    vals = np.where(np.isfinite(np.asarray(vals)), np.asarray(vals), np.inf)
    better = active & (vals < loop.best_loss - min_delta)
    loop.best_u = np.where(better[:, None], np.asarray(loop.u), loop.best_u)  # vals belong to u
    loop.best_loss = np.where(better, vals, loop.best_loss)
    loop.since = np.where(better, 0, loop.since + active)
    loop.u, loop.state = np.asarray(u_new), state
    loop.history.append(np.where(active, vals, np.nan))
    return vals


def fit(
    loss_fn: Callable[[jax.Array], jax.Array],
    specs: tuple[ParamSpec, ...],
    init_theta,
    cfg: FitConfig = FitConfig(),
    checkpoint_dir: str | Path | None = None,
    progress: Callable[[int, np.ndarray], None] | None = None,
) -> FitResult:
    """Minimise ``loss_fn`` from several starts at once.

    Args:
        loss_fn: pure JAX function of (P,) physical values → scalar loss.
        specs: the P free parameters (bounds for the reparametrisation).
        init_theta: (S, P) physical starts (S = number of starts, vmapped).
        cfg: optimiser settings.
        checkpoint_dir: if given, checkpoints are written there and a matching checkpoint
            (same specs, starts and settings) is resumed from.
        progress: optional callback ``(step, losses (S,))`` after every step.

    Returns:
        FitResult (best values per start, loss history, wall time).
    """
    specs = tuple(specs)
    u = to_unconstrained(specs, np.asarray(init_theta, np.float32))
    n = u.shape[0]
    schedule = optax.cosine_decay_schedule(cfg.lr, max(cfg.steps, 1), cfg.lr_final / cfg.lr)
    opt = optax.chain(optax.clip_by_global_norm(cfg.clip), optax.adam(schedule))
    loop = _Loop(u, jax.vmap(opt.init)(u), u, np.full(n, np.inf), np.zeros(n, int), [], [])
    meta = {
        "specs": [s.to_dict() for s in specs],
        "init": np.asarray(init_theta).tolist(),
        "cfg": dataclasses.asdict(cfg),
    }
    path = Path(checkpoint_dir) if checkpoint_dir is not None else None
    if path is not None:
        path.mkdir(parents=True, exist_ok=True)
        loop = _resume(path, meta, loop)
    step_fn = _make_step(loss_fn, specs, cfg, opt)
    key = jax.random.key(cfg.seed)
    start = time.perf_counter()
    offset = loop.walls[-1] if loop.walls else 0.0
    step, first_done = loop.step, None
    for step in range(loop.step, cfg.steps):
        active = loop.since < cfg.patience
        if not active.any():
            break
        keys = jax.random.split(jax.random.fold_in(key, step), n)
        frac = step / max(cfg.steps - 1, 1)
        sigma = cfg.es_sigma * (cfg.es_sigma_final / cfg.es_sigma) ** frac
        out = step_fn(jnp.asarray(loop.u), loop.state, keys, jnp.asarray(active), sigma)
        vals = _record(loop, *out, active, cfg.min_delta)
        loop.walls.append(offset + time.perf_counter() - start)
        if progress is not None:
            progress(step, vals)
        if path is not None and (step + 1) % cfg.checkpoint_every == 0:
            _save(path, loop, step + 1, meta)
        first_done = first_done or time.perf_counter()
        if cfg.wall_budget is not None and time.perf_counter() - first_done >= cfg.wall_budget:
            step += 1
            break
    else:
        step = cfg.steps
    steps_run = min(cfg.steps, step)
    if path is not None:
        _save(path, loop, steps_run, meta)
    return FitResult(
        best_theta=np.asarray(to_physical(specs, jnp.asarray(loop.best_u))),
        best_loss=np.asarray(loop.best_loss),
        history=np.asarray(loop.history).reshape(-1, n),
        best_start=int(np.argmin(loop.best_loss)),
        steps_run=int(steps_run),
        wall_s=time.perf_counter() - start,
        history_wall_s=np.asarray(loop.walls),
    )
