"""``walknet fit``: run a fit problem and write its outputs (DESIGN §6.1, §7).

``DIR/fit.json`` has the keys ``target``, ``fitted_params``, ``target_stats``, ``fitted_stats``
(the hard controller's ``gait.summarize`` at the fitted values, DESIGN §6.1 names: one 20-s run
per velocity with PRNG key 0, one sample of a noisy model; the stick target also has
``fitted_stats_heldout``, the means over held-out noise seeds, its check),
``loss_history`` (best loss so far of the best start, per step), plus ``initial_stats``,
``fitted_stats_soft``, ``loss_history_all`` (S starts), ``wall_s``, ``settings``; targets with a
hard stage (fly, stick) also ``relaxed_params`` / ``relaxed_stats_hard`` (the relaxed fit's best values
and the hard controller's statistics there), ``hard_stage`` (CMA-ES runs on the hard
controller's statistics), ``hard_best_loss`` and ``hard_stage_wall_s`` (``best_loss`` stays the
relaxed loss); ``fitted_params`` are then the hard stage's
best. The synthetic target (``fit.recovery``) also has ``true_params`` and ``relative_error``
(|fitted − truth| / |truth| per parameter). Also written:
``params.json`` (fitted values with units, bounds and Params paths), ``loss.png`` (loss vs step
and vs wall time), ``before_after.png`` (footfall diagrams and statistics before / after) and
the resumable checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax.fit import cma as fit_cma
from walknet_jax.fit import optimize
from walknet_jax.fit import recovery as fit_recovery
from walknet_jax.fit import targets as fit_targets
from walknet_jax.fit.targets import Problem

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
    keys = [k for k, v in hard[0].items() if isinstance(v, float) and np.isfinite(v)]
    out = {k: float(np.nanmean([h[k] for h in hard])) for k in keys}
    out["per_velocity"] = hard
    return out


def hard_stage(
    problem,
    result: optimize.FitResult,
    generations: int,
    popsize: int,
    seed: int,
    n_random: int = 0,
):
    """CMA-ES on the hard controller's statistics (``problem.hard_loss``) after the relaxed
    fit: one run from each of the two best relaxed starts, one from the preset's values and
    ``n_random`` from random points (``optimize.random_starts``, seed ``seed + 1``).

    The relaxed window's optimum need not be the hard controller's (the relaxed loss sees a
    smoothed, shorter, differently started rollout; with weak contralateral coupling the hard
    controller's left-right phase may settle elsewhere), so the reported fit optimises the
    hard statistics directly, gradient-free.

    Returns:
        (theta (P,), info dict: per-run start, loss, history and wall time).
    """
    loss = problem.hard_loss
    batched = jax.jit(jax.vmap(loss))
    order = np.argsort(np.where(np.isfinite(result.best_loss), result.best_loss, np.inf))
    starts = [(f"relaxed start {k}", result.best_theta[k]) for k in order[:2]]
    starts.append(("preset", problem.init))
    rand = optimize.random_starts(problem.specs, n_random, seed=seed + 1) if n_random else []
    starts += [(f"random {k}", th) for k, th in enumerate(rand)]
    runs = []
    for k, (label, th0) in enumerate(starts):
        cfg = fit_cma.CMAConfig(generations, popsize, sigma0=0.5, seed=seed + k)
        th0 = np.clip(th0, [s.lo for s in problem.specs], [s.hi for s in problem.specs])
        start_loss = float(batched(jnp.asarray([th0], jnp.float32))[0])
        r = fit_cma.cmaes(loss, problem.specs, th0, cfg, batched_loss=batched)
        runs.append(
            {
                "start": label,
                "start_theta": th0,
                "start_loss": start_loss,
                "theta": r.theta,
                "loss": r.loss,
                "history": r.history,
                "history_wall_s": r.history_wall_s,
                "evaluations": r.evaluations,
            }
        )
    key = "loss"
    if problem.validation_loss is not None:  # noisy model: select on unseen noise seeds
        validate = jax.jit(jax.vmap(problem.validation_loss))
        scores = validate(jnp.asarray(np.stack([r["theta"] for r in runs]), jnp.float32))
        for r, v in zip(runs, np.asarray(scores)):
            r["validation_loss"] = float(v)
        key = "validation_loss"
    best = min(runs, key=lambda r: r[key])
    info = {"method": "CMA-ES on hard gait statistics", "settings": dataclasses.asdict(cfg)}
    info["selected_on"] = key
    info["settings"].pop("seed")
    return np.asarray(best["theta"]), info | {"runs": runs, "best_start": best["start"]}


def plot(
    result: optimize.FitResult, problem, before, after, stats, path: Path, hard=None, heldout=None
) -> None:
    """loss.png and before_after.png (``stats``: (before, after) statistics dicts; ``hard``: the
    hard stage's info, drawn as a third panel; ``heldout``: the stick target's statistics on
    held-out noise seeds, drawn beside the one-run values)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from walknet_jax.analysis import plots

    fig, ax = plt.subplots(1, 3 if hard else 2, figsize=(15 if hard else 10, 3.6))
    hist = result.history
    for k in range(hist.shape[1]):
        ax[0].semilogy(hist[:, k], lw=0.8, alpha=0.7)
        ax[1].semilogy(result.history_wall_s, hist[:, k], lw=0.8, alpha=0.7)
    ax[0].set(xlabel="step", ylabel="relaxed loss", title=f"{problem.name}: {hist.shape[1]} starts")
    ax[1].set(xlabel="wall time (s)", ylabel="relaxed loss")
    if hard:
        for r in hard["runs"]:
            ax[2].semilogy(r["history_wall_s"], r["history"], label=r["start"])
        ax[2].set(xlabel="wall time (s)", ylabel="hard loss (best so far)", title="hard stage")
        ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path / "loss.png", dpi=110)
    plt.close(fig)

    rb, ra = before[1], after[1]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8.5), gridspec_kw={"height_ratios": [1, 1, 1.1]})
    for a, rec, lab in ((ax[0], rb[-1], "before"), (ax[1], ra[-1], "after")):
        t0 = 5.0
        plots.footfall_diagram(rec, 0.01, t_start=t0, t_end=t0 + 5.0, ax=a, title=lab)
    if problem.truth is not None:  # recovery: the parameters themselves, relative to the truth
        names, truth = [s.name for s in problem.specs], np.asarray(problem.truth)
        x = np.arange(len(names))
        ax[2].axhline(1.0, color="k", lw=1, label="truth")
        ax[2].bar(x - 0.2, np.asarray(problem.init) / truth, 0.4, label="before (preset)")
        ax[2].bar(x + 0.2, np.asarray(result.theta) / truth, 0.4, label="fitted")
        ax[2].set_xticks(x, names, fontsize=8)
        ax[2].set(ylabel="value / truth", title="recovered parameters")
        ax[2].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path / "before_after.png", dpi=110)
        plt.close(fig)
        return
    keys = [k for k in SHOWN if k in problem.targets]
    if problem.name == "stick":
        keys = list(fit_targets.DUERR_RANGES) + ["stance_slope", "swing_cv"]
    b, a_ = stats
    x = np.arange(len(keys))
    tgt = [np.mean(problem.targets[k]) for k in keys]
    one = "one 20-s run per velocity, PRNG key 0"
    bars = [(tgt, "target"), ([b.get(k, np.nan) for k in keys], f"before ({one})")]
    bars.append(([a_.get(k, np.nan) for k in keys], f"after ({one})"))
    if heldout:  # a noisy model: one run per velocity is one sample; the held-out mean beside it
        n, dur = len(fit_targets.STICK_HELDOUT_KEYS), fit_targets.STICK_HELDOUT_DURATION
        label = f"after (mean of {n} held-out noise seeds × {dur:g} s)"
        bars.append(([heldout.get(k, np.nan) for k in keys], label))
    width = 0.8 / len(bars)
    for i, (values, label) in enumerate(bars):
        kw = {"color": "k"} if label == "target" else {}
        ax[2].bar(x + (i - (len(bars) - 1) / 2) * width, values, width, label=label, **kw)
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


def get_problem(name: str, win: fit_targets.Window | None = None, **options) -> Problem:
    """``'synthetic'`` (``fit.recovery``; ``win`` is ignored), ``'fly'`` or ``'stick'``;
    ``options`` go to the problem's maker (stick: ``n_seeds``, ``hard_duration``)."""
    if name == "synthetic":
        return fit_recovery.recovery_problem()
    makers = {"fly": fit_targets.fly_problem, "stick": fit_targets.stick_problem}
    if name not in makers:
        raise ValueError(f"unknown fit target {name!r}; targets are synthetic, fly, stick")
    return makers[name](**options) if win is None else makers[name](win, **options)


def _relaxed_fit(
    problem: Problem, out: Path, steps: int, starts: int, grad: str | None, seed: int,
    progress: bool,
) -> tuple[optimize.FitResult, optimize.FitConfig]:  # fmt: skip
    """The relaxed fit of ``problem`` from ``starts`` starts (the first at ``problem.init``,
    the rest random), checkpointed in ``out``; returns (result, the settings it ran with)."""
    init = optimize.random_starts(problem.specs, starts, seed=seed)
    init[0] = np.clip(problem.init, [s.lo for s in problem.specs], [s.hi for s in problem.specs])
    cfg = problem.settings or optimize.FitConfig(grad="es", patience=max(steps // 3, 10))
    cfg = dataclasses.replace(cfg, steps=steps, seed=seed, grad=grad or cfg.grad)

    def show(step, vals):
        if progress:
            print(f"\rstep {step + 1}/{steps}  best loss {np.nanmin(vals):.4g}", end="", flush=True)

    result = optimize.fit(problem.loss, problem.specs, init, cfg, checkpoint_dir=out, progress=show)
    if progress:
        print()
    return result, cfg


def _summary(problem: Problem, hard_list: list) -> dict:
    """Hard statistics of one Params over the problem's velocities, as fit.json holds them."""
    if problem.name == "stick":
        return stick_hard(problem, hard_list) | {"per_velocity": hard_list}
    return _merge(hard_list)


def _params_doc(specs, theta) -> dict:
    """fit.json's ``fitted_params``: value, unit, bounds, path, index and mode per parameter."""
    return {
        s.name: {"value": float(v), "unit": s.unit, "bounds": [s.lo, s.hi], "path": s.path}
        | ({"index": s.index} if s.index is not None else {})
        | {"mode": s.mode}
        for s, v in zip(specs, theta)
    }


def _checks_doc(problem: Problem, theta, heldout: dict | None) -> dict:
    """fit.json's checks of the fitted ``theta``: the held-out noise seeds (stick) and the
    relative error against the true parameters (synthetic)."""
    doc = {}
    if heldout is not None:
        doc["fitted_stats_heldout"] = heldout
        doc["heldout"] = {
            "keys": list(fit_targets.STICK_HELDOUT_KEYS),
            "duration_s": fit_targets.STICK_HELDOUT_DURATION,
            "in_duerr_range": {
                k: lo <= heldout[k] <= hi for k, (lo, hi) in fit_targets.DUERR_RANGES.items()
            },
        }
    if problem.truth is not None:
        doc["true_params"] = dict(zip([s.name for s in problem.specs], problem.truth))
        doc["relative_error"] = {
            s.name: abs(v - t) / abs(t) for s, v, t in zip(problem.specs, theta, problem.truth)
        }
    return doc


def run(
    target: str,
    out: str | Path,
    *,
    steps: int = 120,
    starts: int = 8,
    grad: str | None = None,
    seed: int = 0,
    progress: bool = True,
    hard_generations: int = 40,
    hard_popsize: int = 16,
    hard_random: int = 0,
    problem_options: dict | None = None,
) -> dict:
    """Fit ``target`` and write the outputs to ``out``; returns the fit.json dict.

    Targets with ``problem.hard_loss`` (fly, stick) get a second, hard-controller stage
    (:func:`hard_stage`, ``hard_generations`` CMA-ES generations of ``hard_popsize`` per
    start, ``hard_random`` extra random starts; ``hard_generations=0``: none). ``grad``:
    ``'es'``, ``'mix'`` or ``'ad'``; None: the problem's own settings (``problem.settings``:
    Adam + autodiff for synthetic), else ``'es'``. ``problem_options`` go to
    :func:`get_problem` (stick: ``n_seeds``, ``hard_duration``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    problem = get_problem(target, **(problem_options or {}))
    result, cfg = _relaxed_fit(problem, out, steps, starts, grad, seed, progress)
    theta = soft_theta = result.theta
    hard = None
    if problem.hard_loss is not None and hard_generations > 0:
        theta, hard = hard_stage(problem, result, hard_generations, hard_popsize, seed, hard_random)
        if progress:
            print(f"hard stage: loss {min(r['loss'] for r in hard['runs']):.4g}")
    before = fit_targets.hard_stats(problem, problem.init)
    after = fit_targets.hard_stats(problem, theta)
    fitted, initial = _summary(problem, after[0]), _summary(problem, before[0])
    # Noisy model: the check on noise seeds the fit never saw (also drawn in before_after.png).
    heldout = fit_targets.stick_heldout(problem, theta) if problem.name == "stick" else None
    plot(result, problem, before, after, (initial, fitted), out, hard, heldout)
    best_curve = np.fmin.accumulate(np.nan_to_num(result.history[:, result.best_start], nan=np.inf))
    names = [s.name for s in problem.specs]
    relaxed_hard = (
        _summary(problem, fit_targets.hard_stats(problem, soft_theta)[0]) if hard else None
    )
    doc = {
        "target": target,
        "fitted_params": _params_doc(problem.specs, theta),
        "target_stats": problem.targets,
        "fitted_stats": fitted,
        "loss_history": best_curve,
        "initial_params": dict(zip(names, problem.init)),
        "initial_stats": initial,
        "fitted_stats_soft": _scalars(problem.stats(jnp.asarray(theta, jnp.float32))),
        "relaxed_params": dict(zip(names, soft_theta)),
        "relaxed_stats_hard": relaxed_hard,
        "hard_stage": hard,
        "hard_best_loss": min(r["loss"] for r in hard["runs"]) if hard else None,
        "best_loss": float(result.best_loss[result.best_start]),
        "loss_history_all": result.history,
        "wall_s": result.history_wall_s[-1] if result.history_wall_s.size else 0.0,
        "hard_stage_wall_s": sum(r["history_wall_s"][-1] for r in hard["runs"]) if hard else 0.0,
        "settings": dataclasses.asdict(cfg)
        | {"starts": starts, "problem_options": dict(problem_options or {})},
    }
    doc = _clean(doc | _checks_doc(problem, theta, heldout))
    (out / "fit.json").write_text(json.dumps(doc, indent=1))
    (out / "params.json").write_text(json.dumps(doc["fitted_params"], indent=1))
    return doc
