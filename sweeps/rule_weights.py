"""Rule-weight sweep: each coordination rule's gain 0–2× its preset value × velocity.

One rule at a time (``rules.gain[r]`` scaled by each factor, the others at their preset value;
a rule switched off in the preset stays off)
× commanded velocity × start postures, as one dataset: the axis ``rules.gain`` takes one (6,)
gain vector per (rule, factor). Maps per rule (factor × velocity, medians over start postures):
gait class (most frequent), tripod coordination strength (TCS) and minimum static stability
margin; ``rule_importance.png`` shows which rule matters where (range of the median TCS over
the factors, per rule and velocity).

Writes to ``--out`` (default ``results/rule_weights/``): ``dataset.zarr`` (resumable),
``summary.csv``, ``spec.json``, ``rule_maps.csv``, ``rule_weights_gait_class.png``,
``rule_weights_tcs.png``, ``rule_weights_stability.png``, ``rule_importance.png``.

Example (2-core CPU, a few minutes)::

    python sweeps/rule_weights.py --factors 0:2:5 --velocities 0.1:0.7:7 --seeds 2 --duration 40
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from walknet_jax import presets, sweep
from walknet_jax.analysis import plots
from walknet_jax.sweep import engine as sweep_engine
from walknet_jax.sweep.spec import Axis, SweepSpec
from walknet_jax.types import RULE_NAMES

GAITS = ("wave", "tetrapod", "tripod", "irregular", "standing")


def gain_vectors(preset: str, factors) -> list[list[float]]:
    """(rule, factor) → (6,) gain vector: rule r's preset gain × factor, others unchanged."""
    base = np.asarray(presets.get_preset(preset).rules.gain, float)
    vectors = []
    for r in range(len(RULE_NAMES)):
        for f in factors:
            g = base.copy()
            g[r] *= f
            vectors.append(g.tolist())
    return vectors


def heatmaps(maps: dict, factors, velocities, path, *, label, categorical=False) -> Figure:
    """One panel per rule: ``maps[rule]`` (n_factors, n_velocities) as an image."""
    fig = Figure(figsize=(12.0, 6.5), layout="constrained")
    axes = fig.subplots(2, 3, sharex=True, sharey=True).ravel()
    cmap = "tab10" if categorical else "viridis"
    kw = {"vmin": -0.5, "vmax": 9.5} if categorical else {}
    for ax, (rule, m) in zip(axes, maps.items()):
        image = ax.imshow(m, origin="lower", aspect="auto", cmap=cmap, **kw)
        ax.set_xticks(range(len(velocities)), [f"{v:.2f}" for v in velocities], rotation=90)
        ax.set_yticks(range(len(factors)), [f"{f:.2f}" for f in factors])
        ax.set_title(rule)
        ax.set_xlabel("commanded velocity (m/s)")
        ax.set_ylabel("gain factor (×preset)")
    if categorical:
        bar = fig.colorbar(image, ax=axes.tolist(), ticks=range(len(GAITS)))
        bar.ax.set_yticklabels(GAITS)
        bar.ax.set_ylim(-0.5, len(GAITS) - 0.5)
    else:
        fig.colorbar(image, ax=axes.tolist(), label=label)
    fig.suptitle(label)
    fig.savefig(path, dpi=plots.DPI)
    return fig


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default=presets.DEFAULT_PRESET, choices=presets.PRESETS)
    p.add_argument("--body", default="kinematic", choices=("kinematic", "mjx"))
    p.add_argument("--factors", default="0:2:5", help="gain factors, start:stop:count or a,b,c")
    p.add_argument("--velocities", default="0.1:0.7:7", help="start:stop:count or a,b,c (m/s)")
    p.add_argument("--seeds", type=int, default=2, help="start postures per configuration")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=40.0, help="s per run")
    p.add_argument("--transient", type=float, default=10.0, help="s discarded before statistics")
    p.add_argument("--chunk", type=int, default=None, help="runs per batch (default: auto)")
    p.add_argument("--out", default="results/rule_weights")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    factors = np.unique(sweep.parse_values(args.factors))
    velocities = np.unique(sweep.parse_values(args.velocities))
    spec = SweepSpec(
        name="rule_weights",
        preset=args.preset,
        body=args.body,
        duration=args.duration,
        transient=args.transient,
        velocities=tuple(velocities),
        seeds=args.seeds,
        seed=args.seed,
        axes=(Axis("rules.gain", tuple(gain_vectors(args.preset, factors)), name="gain_vector"),),
    )
    out = Path(args.out)
    res = sweep_engine.run_spec(
        spec, out, chunk_size=args.chunk, progress=not args.no_progress, overwrite=args.overwrite
    )
    s = res.summary
    s["rule"] = [RULE_NAMES[i // len(factors)] for i in s["gain_vector"]]
    s["factor"] = factors[s["gain_vector"] % len(factors)]
    s["gait_code"] = [GAITS.index(g) if g in GAITS else np.nan for g in s["gait_class"]]
    groups = s.groupby(["rule", "factor", "velocity"])
    table = groups[["tcs", "stability_min_m", "speed_mps", "period_s"]].median()
    table["gait_class"] = groups["gait_class"].agg(lambda g: g.mode()[0])
    table["gait_code"] = groups["gait_code"].agg(lambda g: g.mode()[0])
    table.to_csv(out / "rule_maps.csv", float_format="%.4g")

    def grid(column):
        return {
            rule: table.loc[rule][column]
            .unstack("velocity")
            .reindex(index=factors, columns=velocities)
            .to_numpy(float)
            for rule in RULE_NAMES
        }

    written = []
    for column, label, cat in (
        ("gait_code", "gait class (legs-down, most frequent)", True),
        ("tcs", "tripod coordination strength (–), median", False),
        ("stability_min_m", "min. static stability margin (m), median", False),
    ):
        name = {"gait_code": "gait_class", "stability_min_m": "stability"}.get(column, column)
        path = out / f"rule_weights_{name}.png"
        heatmaps(grid(column), factors, velocities, path, label=label, categorical=cat)
        written.append(path)
    tcs = grid("tcs")
    with warnings.catch_warnings():  # all-NaN columns (no steps) stay NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        importance = np.stack([np.nanmax(m, 0) - np.nanmin(m, 0) for m in tcs.values()])
    fig = Figure(figsize=(7.0, 3.8), layout="constrained")
    ax = fig.subplots()
    image = ax.imshow(importance, aspect="auto", cmap="magma")
    ax.set_xticks(range(len(velocities)), [f"{v:.2f}" for v in velocities], rotation=90)
    ax.set_yticks(range(len(RULE_NAMES)), RULE_NAMES)
    ax.set_xlabel("commanded velocity (m/s)")
    fig.colorbar(image, ax=ax, label="TCS range over gain factors (–)")
    ax.set_title(f"Which rule matters where ({args.preset}, {args.body})")
    fig.savefig(out / "rule_importance.png", dpi=plots.DPI)
    written.append(out / "rule_importance.png")
    print(
        f"{res.n_runs} runs in {res.wall_s:.1f} s ({res.runs_per_s:.1f} runs/s); wrote "
        f"{res.path}, {out / 'summary.csv'}, {out / 'rule_maps.csv'}, "
        + ", ".join(str(w) for w in written)
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
