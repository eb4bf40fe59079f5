"""Gradient fits against gradient-free ones on one device, side by side: loss vs wall time.

``python -m walknet_jax.fit.race --out results/fit/compare`` runs, for each problem, every
method of ``METHODS`` from the same start (the preset's values) with the same wall-time budget
in one process, and records the best **hard-controller** loss found so far against wall time:

- ``fly`` (6 parameters, ``fit.targets.fly_problem``): the hard loss of today's comparison
  (hard controller, 20 s, PEP jitter 0, key 0); the gradient methods differentiate the very same
  loss through the straight-through rollout (``fit.straight``: its forward pass is the hard
  controller's, so their loss values are the hard loss too);
- ``edges`` (24 parameters, ``fit.edges``): per-edge strengths of rules 1–3 and per-leg AEP/PEP,
  recovered from expected statistics of the noisy hard controller.

Methods (``optimize.fit`` with one start, or ``fit.cma``; the per-iteration batch in ``BATCH``):
``cma`` CMA-ES (λ = 16), ``es`` Adam + antithetic ES (8 pairs), ``straight`` Adam + the
straight-through gradient (one reverse pass), ``mix`` Adam + the straight-through gradient as
a control variate of a 4-pair ES estimate. The budget counts from the end of each method's first
iteration (which includes its compilation, recorded as ``first_iteration_s``). Afterwards every
method's best point is validated on the hard controller with seeds it never saw
(``validation``): ``fly`` from 16 random start postures, ``edges`` on 64 other noise seeds.
Writes ``race_<label>.json`` and ``race_<label>.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import sweep
from walknet_jax.fit import cma as fit_cma
from walknet_jax.fit import edges as fit_edges
from walknet_jax.fit import optimize, soft_gait
from walknet_jax.fit import straight as fit_straight
from walknet_jax.fit import targets as fit_targets
from walknet_jax.fit.optimize import apply_specs

METHODS = ("cma", "es", "straight", "mix")
#: Loss evaluations per iteration: CMA-ES λ, ES 2 × 8 + 1, mix 2 × 4 + one gradient.
BATCH = {"cma": 16, "es": 17, "straight": 1, "mix": 8}
#: Adam settings of the gradient methods (unconstrained units, as ``walknet fit``).
ADAM = {"lr": 0.1, "lr_final": 0.02, "clip": 1.0, "es_sigma": 0.15, "es_sigma_final": 0.05}


def fly_straight_loss(base, specs, targets, scales, key: int = 0, duration=20.0, transient=5.0,
                      tau: float = 0.7, horizon: float | None = 0.5, remat: bool = False):  # fmt: skip
    """``fit.targets.hard_loss`` computed by a straight-through rollout: the same value (the
    hard controller, ``Config(duration)``, statistics after ``transient``), differentiable
    (truncated every ``horizon`` s: the whole window's derivative explodes, results/fit/gradients)."""
    cfg = fit_straight.straight_config(tau)

    def loss(theta):
        params = apply_specs(base, specs, theta)
        rec = fit_straight.simulate(params, cfg, jax.random.key(key), transient,
                                    duration - transient, horizon, remat)  # fmt: skip
        return fit_targets.stat_loss(soft_gait.soft_summary(rec.swinging, cfg.ctrl_dt), targets,
                                     scales)  # fmt: skip

    return loss


def fly_validation(problem, n_starts: int = 16, seed: int = 900):
    """Mean hard fly loss over ``n_starts`` random start postures (seeds the fit never saw)."""
    phases = sweep.start_phases(seed, np.arange(n_starts))
    base = problem.base

    def loss(theta):
        def one(phase):
            p = apply_specs(base.replace(start_phase=phase), problem.specs, theta)
            st = fit_targets.hard_window_stats(p)
            return fit_targets.stat_loss(st, problem.targets, fit_targets.FLY_SCALES)

        return jnp.mean(jax.vmap(one)(phases))

    return loss


def make_problem(name: str, small: bool = False, sampling: fit_edges.Sampling | None = None):
    """(problem, loss of the gradient methods, validation loss) of ``'fly'`` or ``'edges'``
    (``sampling``: the edge problem's seeds and window; default ``fit.edges.Sampling()``)."""
    if name == "fly":
        problem = fit_targets.fly_problem()
        if small:  # the same code on 8 s rollouts
            hard = fit_targets.hard_loss(problem.base, problem.specs, problem.targets,
                                         fit_targets.FLY_SCALES, duration=8.0, transient=3.0)  # fmt: skip
            problem = dataclasses.replace(problem, hard_loss=hard)
        duration, transient = (8.0, 3.0) if small else (20.0, 5.0)
        loss = fly_straight_loss(problem.base, problem.specs, problem.targets,
                                 fit_targets.FLY_SCALES, 0, duration, transient, remat=True)  # fmt: skip
        return problem, loss, fly_validation(problem, 4 if small else 16)
    if name == "edges":
        if sampling is None:
            sampling = (
                fit_edges.Sampling(n_seeds=4, duration=6.0) if small else fit_edges.Sampling()
            )
        problem = fit_edges.edge_problem(sampling)
        return problem, problem.loss, problem.validation_loss
    raise ValueError(f"unknown race problem {name!r}; problems are fly, edges")


def _adam(method: str, loss, specs, start, budget: float, seed: int) -> dict:
    grad = {"straight": "ad", "es": "es", "mix": "mix"}[method]
    pairs = 8 if method == "es" else 4
    cfg = optimize.FitConfig(steps=100_000, grad=grad, es_pairs=pairs, patience=100_000, seed=seed,
                        wall_budget=budget, **ADAM)  # fmt: skip
    res = optimize.fit(loss, specs, np.asarray(start)[None], cfg)
    h = np.where(np.isfinite(res.history[:, 0]), res.history[:, 0], np.inf)
    return {"loss": np.minimum.accumulate(h), "wall_s": res.history_wall_s,
            "theta": res.theta, "iterations": res.steps_run}  # fmt: skip


def _cma(loss, specs, start, budget: float, seed: int) -> dict:
    cfg = fit_cma.CMAConfig(generations=100_000, popsize=BATCH["cma"], sigma0=0.5, seed=seed,
                            wall_budget=budget)  # fmt: skip
    r = fit_cma.cmaes(loss, specs, start, cfg)
    return {"loss": r.history, "wall_s": r.history_wall_s, "theta": r.theta,
            "iterations": len(r.history)}  # fmt: skip


def race(
    name: str,
    budget: float,
    methods=METHODS,
    seed: int = 0,
    small: bool = False,
    sampling=None,
    on_method=None,
) -> dict:
    """Run every method on problem ``name`` for ``budget`` s each (after its first iteration);
    ``on_method(partial result)`` is called after each method (to save as it goes)."""
    problem, grad_loss, validation = make_problem(name, small, sampling)
    lo, hi = (np.array([getattr(s, b) for s in problem.specs]) for b in ("lo", "hi"))
    start = np.clip(problem.init, lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo))
    hard = problem.hard_loss
    check = jax.jit(jax.vmap(hard))
    out = {"params": [s.name for s in problem.specs], "start": start.tolist(), "curves": {}}
    out["start_loss"] = float(check(jnp.asarray(start[None], jnp.float32))[0])
    validate = jax.jit(jax.vmap(validation))
    if "straight" in methods or "mix" in methods:
        out["first_order_share_at_start"] = first_order_share(grad_loss, problem.specs, start)
        print(f"{name}: first-order share at the start {out['first_order_share_at_start']}")
    for method in methods:
        print(f"{name} / {method} …", flush=True)
        t0 = time.perf_counter()
        if method == "cma":
            c = _cma(hard, problem.specs, start, budget, seed)
        else:
            c = _adam(method, hard if method == "es" else grad_loss, problem.specs, start,
                      budget, seed)  # fmt: skip
        c["total_s"] = time.perf_counter() - t0
        c["first_iteration_s"] = float(c["wall_s"][0])
        c["evaluations_per_iteration"] = BATCH[method]
        theta = jnp.asarray(np.asarray(c["theta"])[None], jnp.float32)
        c["hard_loss_at_theta"] = float(check(theta)[0])
        c["validation_loss"] = float(validate(theta)[0])
        if problem.truth is not None:
            c["param_rel_error"] = _relative_error(problem, c["theta"])
        out["curves"][method] = c
        print(f"  best {c['loss'][-1]:.4g} in {c['iterations']} iterations, "
              f"validation {c['validation_loss']:.4g}", flush=True)  # fmt: skip
        if on_method is not None:
            on_method(out)
    if problem.truth is not None:
        truth = jnp.asarray(np.asarray(problem.truth)[None], jnp.float32)
        out["truth_loss"] = float(check(truth)[0])
        out["truth_validation_loss"] = float(validate(truth)[0])
    return out


def first_order_share(loss, specs, theta, pairs: int = 32, sigma: float = 0.05, seed: int = 0):
    """How much of the zeroth-order signal the straight-through gradient explains at ``theta``.

    Draws ``pairs`` directions ε_i in the unconstrained coordinates, measures the antithetic
    directional derivatives ``d_i`` of the loss (σ = ``sigma``) and the gradient's predictions
    ``ε_iᵀg``: returns their correlation, the least-squares scale ``c`` (``mix``'s coefficient)
    and ``1 − R²``, the share of the ES variance the control variate leaves.
    """
    u = optimize.to_unconstrained(specs, jnp.asarray(theta, jnp.float32))
    loss_u = lambda v: loss(optimize.to_physical(specs, v))
    g = jax.jit(jax.grad(loss_u))(u)
    _, eps, diff = jax.jit(
        lambda v: optimize.antithetic(loss_u, v, jax.random.key(seed), sigma, pairs, center=False)
    )(u)
    d, pred = np.asarray(diff) / (2 * sigma), np.asarray(eps @ g)
    c = float(d @ pred / (pred @ pred + 1e-30))
    corr = float(np.corrcoef(d, pred)[0, 1])
    return {"correlation": corr, "scale_c": c, "residual_share": float(np.mean((d - c * pred) ** 2)
            / np.mean(d**2)), "pairs": pairs, "sigma_u": sigma}  # fmt: skip


def _relative_error(problem, theta) -> float:
    """Median |θ − truth| / (hi − lo) over the parameters."""
    span = np.array([s.hi - s.lo for s in problem.specs])
    return float(np.median(np.abs(np.asarray(theta) - np.asarray(problem.truth)) / span))


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (np.ndarray, jnp.ndarray)):
        return np.where(np.isfinite(x), x, 1e30).tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


def plot(doc: dict, path: Path) -> None:
    """Best hard loss so far vs wall time, one panel per problem."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(doc["problems"])
    fig, ax = plt.subplots(1, len(names), figsize=(6 * len(names), 4.2), squeeze=False)
    for a, name in zip(ax[0], names):
        pr = doc["problems"][name]
        for method, c in pr["curves"].items():
            wall = np.asarray(c["wall_s"]) - c["wall_s"][0]
            label = (
                f"{method} (first iteration {c['wall_s'][0]:.0f} s; val {c['validation_loss']:.3g})"
            )
            a.semilogy(wall, c["loss"], label=label)
        if "truth_loss" in pr:
            a.axhline(pr["truth_loss"], color="k", ls=":", lw=1, label="loss at the truth")
        a.set(xlabel="wall time after the first (compiling) iteration, s", ylabel="best hard loss so far",
              title=f"{name}: {len(pr['params'])} parameters")  # fmt: skip
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=8)
    fig.suptitle(f"{doc['device']} — {doc['date']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/fit/compare")
    ap.add_argument("--label", default=None, help="file suffix (default: the JAX backend)")
    ap.add_argument("--problems", default="fly,edges")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--budget-fly", type=float, default=60.0, help="s per method (default 60)")
    ap.add_argument("--budget-edges", type=float, default=120.0, help="s per method (default 120)")
    ap.add_argument("--edge-seeds", type=int, default=16, help="noise seeds per edge-loss call")
    ap.add_argument("--edge-duration", type=float, default=15.0, help="s per edge-loss run")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--small", action="store_true", help="tiny sizes (a smoke test of the race)")
    ap.add_argument("--summary", default=None, help="print the table of a race JSON and exit")
    a = ap.parse_args(argv)
    if a.summary:
        print(summary(json.loads(Path(a.summary).read_text())))
        return 0
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    label = a.label or jax.default_backend()
    doc = {"device": str(jax.devices()[0]), "date": time.strftime("%Y-%m-%d %H:%M %Z"),
           "budgets_s": {"fly": a.budget_fly, "edges": a.budget_edges}, "small": a.small,
           "adam": ADAM, "batch": BATCH, "problems": {}}  # fmt: skip
    methods = tuple(m for m in a.methods.split(",") if m)
    sampling = None
    if not a.small:
        sampling = fit_edges.Sampling(n_seeds=a.edge_seeds, duration=a.edge_duration)
        doc["edge_sampling"] = dataclasses.asdict(sampling)
    path = out / f"race_{label}.json"
    for name in a.problems.split(","):
        budget = a.budget_fly if name == "fly" else a.budget_edges

        def save(partial, name=name):
            doc["problems"][name] = partial
            path.write_text(json.dumps(_jsonable(doc), indent=1))

        save(race(name, budget, methods, a.seed, a.small, sampling, save))
    plot(doc, out / f"race_{label}.png")
    print(summary(json.loads(path.read_text())))
    return 0


def time_to(curve: dict, level: float) -> float | None:
    """Wall time (s) after the first iteration at which a curve's best loss first reaches
    ``level`` (None: never)."""
    hit = np.flatnonzero(np.asarray(curve["loss"]) <= level)
    wall = np.asarray(curve["wall_s"])
    return float(wall[hit[0]] - wall[0]) if hit.size else None


def summary(doc: dict) -> str:
    """A Markdown table per problem: best loss, iterations, first-iteration time, validation, and
    the time after its first iteration each method needs to reach the loss every method reached
    and CMA-ES's final loss."""
    lines = [f"device: {doc['device']}, {doc['date']}"]
    for name, pr in doc["problems"].items():
        curves = pr["curves"]
        common = max(c["loss"][-1] for c in curves.values())
        cma = curves.get("cma", {}).get("loss", [np.nan])[-1]
        truth = f", loss at the truth {pr['truth_loss']:.4g}" if "truth_loss" in pr else ""
        head = (f"| method | best hard loss | iterations | first iteration s | validation loss"
                f" | s to {common:.4g} | s to CMA-ES's {cma:.4g} |")  # fmt: skip
        lines += [f"\n{name}: start loss {pr['start_loss']:.4g}{truth}", head, "|---" * 7 + "|"]
        for m, c in curves.items():
            a, b = time_to(c, common), time_to(c, cma)
            lines.append(
                f"| {m} | {c['loss'][-1]:.4g} | {c['iterations']} | {c['first_iteration_s']:.1f} "
                f"| {c['validation_loss']:.4g} | {'—' if a is None else f'{a:.1f}'} "
                f"| {'—' if b is None else f'{b:.1f}'} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
