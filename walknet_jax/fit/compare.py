"""Gradient fitting vs the gradient-free baseline on the same loss (DESIGN §7): loss vs wall time.

``python -m walknet_jax.fit.compare --out results/fit/compare`` runs, on the fly problem
(``fit.targets.fly_problem``):

- **relaxed loss** (the loss ``walknet fit`` optimises): Adam on reverse-mode autodiff
  gradients (``grad='ad'``), Adam on the antithetic ES gradient estimate (``grad='es'``, the
  ``walknet fit`` default), both over the same vmapped starts (the preset's values + random
  ones), and CMA-ES (``fit.cma``) from the preset's values;
- **hard loss** (``problem.hard_loss``, the hard controller's statistics, piecewise
  constant: no autodiff gradient exists): Adam + ES estimate vs CMA-ES, same starts.

Each curve is the best loss found so far (over all starts) against cumulative wall time, the
first step's compilation included; ``compare.json`` holds the curves, the evaluation counts and
the settings, ``loss_vs_wall.png`` the figure. On a shared CPU the wall times are only
comparable within one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax.fit import cma as fit_cma
from walknet_jax.fit import optimize
from walknet_jax.fit import targets as fit_targets


def _adam_curve(res: optimize.FitResult) -> tuple[np.ndarray, np.ndarray]:
    h = np.where(np.isfinite(res.history), res.history, np.inf)
    return np.minimum.accumulate(h.min(axis=1)), res.history_wall_s


def compare(
    out: str | Path,
    *,
    starts: int = 8,
    steps: int = 60,
    generations: int = 40,
    popsize: int = 16,
    seed: int = 0,
) -> dict:
    """Run the comparison and write ``compare.json`` and ``loss_vs_wall.png`` to ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    problem = fit_targets.fly_problem()
    init = optimize.random_starts(problem.specs, starts, seed=seed)
    init[0] = problem.init
    curves = {}

    def adam(name, loss, grad):
        cfg = optimize.FitConfig(steps=steps, grad=grad, seed=seed, patience=steps)
        res = optimize.fit(loss, problem.specs, init, cfg)
        best, wall = _adam_curve(res)
        evals = (1 if grad == "ad" else 1 + 2 * cfg.es_pairs) * starts
        curves[name] = {
            "loss": best,
            "wall_s": wall,
            "evaluations_per_step": evals,
            "theta": res.theta,
            "settings": dataclasses.asdict(cfg),
        }
        print(f"{name}: best {best[-1]:.4g} after {wall[-1]:.1f} s", flush=True)

    def cma(name, loss):
        cfg = fit_cma.CMAConfig(generations=generations, popsize=popsize, seed=seed)
        r = fit_cma.cmaes(loss, problem.specs, problem.init, cfg)
        curves[name] = {
            "loss": r.history,
            "wall_s": r.history_wall_s,
            "evaluations_per_step": popsize,
            "theta": r.theta,
            "settings": dataclasses.asdict(cfg),
        }
        print(f"{name}: best {r.loss:.4g} after {r.wall_s:.1f} s", flush=True)

    adam("relaxed / Adam + autodiff", problem.loss, "ad")
    adam("relaxed / Adam + ES estimate", problem.loss, "es")
    cma("relaxed / CMA-ES", problem.loss)
    hard = problem.hard_loss
    adam("hard / Adam + ES estimate", hard, "es")
    cma("hard / CMA-ES", hard)

    # Every final point on the hard loss, so the relaxed fits are judged on one scale too.
    hard_b = jax.jit(jax.vmap(hard))
    for c in curves.values():
        c["hard_loss_at_theta"] = float(hard_b(jnp.asarray([c["theta"]], jnp.float32))[0])

    doc = {
        "problem": problem.name,
        "params": [s.name for s in problem.specs],
        "starts": starts,
        "curves": {
            k: {kk: (np.asarray(v).tolist() if hasattr(v, "shape") else v) for kk, v in c.items()}
            for k, c in curves.items()
        },
    }
    (out / "compare.json").write_text(json.dumps(doc, indent=1))
    _plot(curves, out / "loss_vs_wall.png")
    return doc


def _plot(curves: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for name, c in curves.items():
        a = ax[0] if name.startswith("relaxed") else ax[1]
        a.semilogy(c["wall_s"], c["loss"], label=name.split(" / ")[1], lw=1.5)
    ax[0].set(xlabel="wall time (s)", ylabel="best loss so far", title="fly: relaxed loss")
    ax[1].set(xlabel="wall time (s)", ylabel="best loss so far", title="fly: hard-controller loss")
    for a in ax:
        a.legend(fontsize=8)
        a.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/fit/compare")
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--generations", type=int, default=40)
    ap.add_argument("--popsize", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    compare(
        a.out,
        starts=a.starts,
        steps=a.steps,
        generations=a.generations,
        popsize=a.popsize,
        seed=a.seed,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
