"""``walknet fit``: run a fit problem and write its outputs (DESIGN §6.1, §7).

``DIR/fit.json`` has the keys ``target``, ``fitted_params``, ``target_stats``, ``fitted_stats``
(the hard controller's ``gait.summarize`` at the fitted values, DESIGN §6.1 names),
``loss_history`` (best loss so far of the best start, per step), plus ``initial_stats``,
``fitted_stats_soft``, ``loss_history_all`` (S starts), ``wall_s``, ``settings``. Also written:
``params.json`` (fitted values with units, bounds and Params paths), ``loss.png`` (loss vs step
and vs wall time), ``before_after.png`` (footfall diagrams and statistics before / after) and
the resumable checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from walknet_jax import fit, fit_targets

#: Statistics shown and compared (DESIGN §6.1 names + Dürr groups for the stick target).
SHOWN = ("period_s", "swing_s", "stance_s", "duty", *fit_targets.PHASES, "speed_mps")


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.ndarray, jnp.ndarray)):
        return _clean(np.asarray(x).tolist()) if np.ndim(x) else _clean(float(x))
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, (np.integer, np.bool_)):
        return x.item()
    return x


def _scalars(d: dict) -> dict:
    return {k: float(v) for k, v in d.items() if np.ndim(v) == 0 and not isinstance(v, str)}


def _merge(hard: list[dict]) -> dict:
    """One velocity: its summary; several: numeric mean + per-velocity list."""
    if len(hard) == 1:
        return hard[0]
    keys = [k for k, v in hard[0].items() if isinstance(v, float)]
    out = {k: float(np.nanmean([h[k] for h in hard])) for k in keys}
    out["per_velocity"] = hard
    return out


def plot(result: fit.FitResult, problem, before, after, stats, path: Path) -> None:
    """loss.png and before_after.png (``stats``: (before, after) statistics dicts)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from walknet_jax import plots

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    hist = result.history
    for k in range(hist.shape[1]):
        ax[0].semilogy(hist[:, k], lw=0.8, alpha=0.7)
        ax[1].semilogy(result.history_wall_s, hist[:, k], lw=0.8, alpha=0.7)
    ax[0].set(xlabel="step", ylabel="loss", title=f"{problem.name}: {hist.shape[1]} starts")
    ax[1].set(xlabel="wall time (s)", ylabel="loss")
    fig.tight_layout()
    fig.savefig(path / "loss.png", dpi=110)
    plt.close(fig)

    rb, ra = before[1], after[1]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8.5), gridspec_kw={"height_ratios": [1, 1, 1.1]})
    for a, rec, lab in ((ax[0], rb[-1], "before"), (ax[1], ra[-1], "after")):
        t0 = 5.0
        plots.footfall_diagram(rec, 0.01, t_start=t0, t_end=t0 + 5.0, ax=a, title=lab)
    keys = [k for k in SHOWN if k in problem.targets]
    if problem.name == "stick":
        keys = list(fit_targets.DUERR_RANGES) + ["stance_slope", "swing_cv"]
    b, a_ = stats
    x = np.arange(len(keys))
    tgt = [np.mean(problem.targets[k]) for k in keys]
    ax[2].bar(x - 0.27, tgt, 0.27, label="target", color="k")
    ax[2].bar(x, [b.get(k, np.nan) for k in keys], 0.27, label="before")
    ax[2].bar(x + 0.27, [a_.get(k, np.nan) for k in keys], 0.27, label="after")
    ax[2].set_xticks(x, keys, rotation=30, ha="right", fontsize=8)
    ax[2].legend(fontsize=8)
    ax[2].set_title("statistics (hard controller, gait.py)")
    fig.tight_layout()
    fig.savefig(path / "before_after.png", dpi=110)
    plt.close(fig)


def stick_hard(problem, hard: list[dict]) -> dict:
    """Stick-target statistics from hard per-velocity summaries (slope, CV, Dürr groups)."""
    v = np.array([h["velocity"] for h in hard])
    stance = np.array([h["stance_s"] for h in hard])
    swing = np.array([h["swing_s"] for h in hard])
    out = {k: float(np.mean([h[k] for h in hard])) for k in fit_targets.DUERR_RANGES}
    out["stance_slope"] = float(np.polyfit(np.log(v), np.log(stance), 1)[0])
    out["swing_cv"] = float(np.std(swing) / np.mean(swing))
    return out


def run(
    target: str,
    out: str | Path,
    *,
    steps: int = 120,
    starts: int = 8,
    grad: str = "es",
    seed: int = 0,
    progress: bool = True,
) -> dict:
    """Fit ``target`` and write the outputs to ``out``; returns the fit.json dict."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    problem = fit_targets.get_problem(target)
    init = fit.random_starts(problem.specs, starts, seed=seed)
    init[0] = np.clip(problem.init, [s.lo for s in problem.specs], [s.hi for s in problem.specs])
    cfg = fit.FitConfig(steps=steps, grad=grad, seed=seed, patience=max(steps // 3, 10))

    def show(step, vals):
        if progress:
            print(f"\rstep {step + 1}/{steps}  best loss {np.nanmin(vals):.4g}", end="", flush=True)

    result = fit.fit(problem.loss, problem.specs, init, cfg, checkpoint_dir=out, progress=show)
    if progress:
        print()
    theta = result.theta
    before = fit_targets.hard_stats(problem, problem.init)
    after = fit_targets.hard_stats(problem, theta)
    if problem.name == "stick":
        fitted = stick_hard(problem, after[0]) | {"per_velocity": after[0]}
        initial = stick_hard(problem, before[0]) | {"per_velocity": before[0]}
    else:
        fitted, initial = _merge(after[0]), _merge(before[0])
    plot(result, problem, before, after, (initial, fitted), out)
    params = {
        s.name: {"value": float(v), "unit": s.unit, "bounds": [s.lo, s.hi], "path": s.path}
        | ({"index": s.index} if s.index is not None else {})
        | {"mode": s.mode}
        for s, v in zip(problem.specs, theta)
    }
    best_curve = np.fmin.accumulate(np.nan_to_num(result.history[:, result.best_start], nan=np.inf))
    doc = {
        "target": target,
        "fitted_params": params,
        "target_stats": problem.targets,
        "fitted_stats": fitted,
        "loss_history": best_curve,
        "initial_params": dict(zip([s.name for s in problem.specs], problem.init)),
        "initial_stats": initial,
        "fitted_stats_soft": _scalars(problem.stats(jnp.asarray(theta, jnp.float32))),
        "best_loss": float(result.best_loss[result.best_start]),
        "loss_history_all": result.history,
        "wall_s": result.history_wall_s[-1] if result.history_wall_s.size else 0.0,
        "settings": dataclasses.asdict(cfg) | {"starts": starts},
    }
    if problem.truth is not None:
        doc["true_params"] = dict(zip([s.name for s in problem.specs], problem.truth))
    doc = _clean(doc)
    (out / "fit.json").write_text(json.dumps(doc, indent=1))
    (out / "params.json").write_text(json.dumps(doc["fitted_params"], indent=1))
    return doc
