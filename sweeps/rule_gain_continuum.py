"""Gait continuum over velocity × each coordination rule's gain: the phase-plot dataset.

One rule at a time (``rules.gain[r]`` = factor × its preset value, the other rules at their
preset gains; the six rules of ``types.RULE_NAMES``) × commanded velocity × start postures, on
the kinematic body. Default size: 50 velocities (0.05–0.75 m/s) × 6 rules × 21 factors (0–2)
× 160 start postures = **1,008,000 runs** of 30 s (first 10 s discarded), summaries only plus
the full records of the preset-gain run (first start posture) at each velocity. Maps (median
over start postures, one row per rule): tripod coordination strength (TCS), fraction of time
with ≥ 5 legs on the ground, and delay 3-1 ÷ period (seed Fig. 6: wave < 1/2 ≤ tetrapod < 5/6
≤ tripod).

Writes to ``--out``: ``dataset.zarr`` (resumable), ``summary.csv``, ``spec.json``,
``rule_gain_maps.csv`` (the medians) and ``rule_gain_continuum.png``. On a GPU::

    python sweeps/rule_gain_continuum.py --out results/rule_gain_continuum --chunk 63000

Draw the maps of a finished sweep again without running anything::

    python sweeps/rule_gain_continuum.py --out DIR --plot-only
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from walknet_jax import presets, sweep
from walknet_jax.analysis import plots
from walknet_jax.sweep import engine as sweep_engine
from walknet_jax.sweep import store as sweep_store
from walknet_jax.sweep.spec import Axis, SweepSpec
from walknet_jax.types import RULE_NAMES

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rule_weights import gain_vectors

#: (summary column or ratio, colour-bar label, colour range) of the three maps.
MAPS = (
    ("tcs", "tripod coordination strength TCS (–)", (0.0, 1.0)),
    ("frac_5down", "fraction of time with ≥ 5 legs down (–)", (0.0, 1.0)),
    ("delay_ratio", "delay 3-1 ÷ period (–)", (0.0, 1.2)),
)


def build_spec(
    velocities="0.05:0.75:50",
    factors="0:2:21",
    seeds=160,
    duration=30.0,
    transient=10.0,
    preset="tuned",
    records="preset",
) -> SweepSpec:
    """The sweep; ``records='preset'``: records of the preset-gain run (first start posture,
    rule 1 at factor 1) at each velocity, else any ``SweepSpec.records`` choice."""
    f = np.unique(sweep.parse_values(factors))
    v = np.unique(sweep.parse_values(velocities))
    spec = SweepSpec(
        name="rule_gain_continuum",
        preset=preset,
        duration=duration,
        transient=transient,
        velocities=tuple(v),
        seeds=seeds,
        axes=(Axis("rules.gain", tuple(gain_vectors(preset, f)), name="gain_vector"),),
        records="none" if records == "preset" else records,
    )
    if records != "preset":
        return spec
    one = int(np.argmin(np.abs(f - 1.0)))  # rule 1 at the factor closest to 1: preset gains
    t = spec.plan().table
    runs = t.loc[(t["gain_vector"] == one) & (t["replicate"] == 0), "run"].tolist()
    return SweepSpec.from_dict(spec.to_dict() | {"records": runs})


def rule_and_factor(spec: SweepSpec) -> tuple[np.ndarray, np.ndarray]:
    """(n_vectors,) rule index and gain factor of each gain vector of a :func:`build_spec`."""
    vectors = np.asarray(spec.axes[0].values, float)
    base = np.asarray(presets.get_preset(spec.preset).rules.gain, float)
    n_f = len(vectors) // len(RULE_NAMES)
    rule = np.arange(len(vectors)) // n_f
    return rule, vectors[np.arange(len(vectors)), rule] / base[rule]


def medians(summary: pd.DataFrame, spec: SweepSpec) -> pd.DataFrame:
    """Medians over start postures per (rule, factor, velocity) of the mapped quantities."""
    rule, factor = rule_and_factor(spec)
    k = summary["gain_vector"].to_numpy()
    s = pd.DataFrame(
        {
            "rule": np.asarray(RULE_NAMES)[rule[k]],
            "factor": factor[k],
            "velocity": summary["velocity"].to_numpy(),
            "tcs": summary["tcs"].to_numpy(),
            "frac_5down": summary["frac_5down"].to_numpy(),
            "delay_ratio": (summary["delay31_s"] / summary["period_s"]).to_numpy(),
        }
    )
    return s.groupby(["rule", "factor", "velocity"], sort=True).median()


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around sorted cell centres (midpoints; the outer cells symmetric)."""
    if centres.size == 1:
        return centres + np.array([-0.5, 0.5])
    mid = (centres[1:] + centres[:-1]) / 2
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])


def figure(table: pd.DataFrame, path: Path, title: str) -> Path:
    """One row per rule, one column per map: velocity (x) × gain factor (y), median colour."""
    fig = Figure(figsize=(11.0, 2.2 * len(RULE_NAMES) + 0.8), layout="constrained")
    axes = fig.subplots(len(RULE_NAMES), len(MAPS), sharex=True, sharey=True, squeeze=False)
    v = table.index.get_level_values("velocity").unique().sort_values().to_numpy()
    f = table.index.get_level_values("factor").unique().sort_values().to_numpy()
    for j, (column, label, (lo, hi)) in enumerate(MAPS):
        for i, rule in enumerate(RULE_NAMES):
            ax = axes[i, j]
            grid = table.loc[rule][column].unstack("velocity").reindex(index=f, columns=v)
            image = ax.pcolormesh(
                _edges(v), _edges(f), grid.to_numpy(float), vmin=lo, vmax=hi, cmap="viridis"
            )
            ax.set_title(f"{rule}", fontsize=9)
            ax.set_ylabel("gain (× preset)") if j == 0 else None
            ax.set_xlabel("commanded velocity (m/s)") if i == len(RULE_NAMES) - 1 else None
        bar = fig.colorbar(image, ax=axes[:, j].tolist(), location="top", shrink=0.9)
        bar.set_label(label)
        if column == "delay_ratio":  # seed Fig. 6 region boundaries
            for x in (0.5, 5.0 / 6.0):
                bar.ax.axvline(x, color="w", lw=1.5)
    fig.suptitle(title)
    fig.savefig(path, dpi=plots.DPI)
    return path


def draw(out: Path) -> list[Path]:
    """``rule_gain_maps.csv`` and ``rule_gain_continuum.png`` from the finished sweep in out."""
    ds = sweep_store.open_dataset(out)
    spec = SweepSpec.from_dict(json.loads(ds.attrs["spec"]))
    cols = ["gain_vector", "velocity", "tcs", "frac_5down", "delay31_s", "period_s"]
    summary = ds[cols].to_dataframe().reset_index()
    table = medians(summary, spec)
    table.to_csv(out / "rule_gain_maps.csv", float_format="%.4g")
    title = (
        f"{spec.preset}, kinematic body: {spec.n_runs:,} runs × {spec.duration:g} s, medians "
        f"over {spec.seeds} start postures (white: undefined, e.g. no complete step)"
    )
    return [out / "rule_gain_maps.csv", figure(table, out / "rule_gain_continuum.png", title)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default=presets.DEFAULT_PRESET, choices=presets.PRESETS)
    p.add_argument("--velocities", default="0.05:0.75:50", help="start:stop:count or a,b,c (m/s)")
    p.add_argument("--factors", default="0:2:21", help="gain factors, start:stop:count or a,b,c")
    p.add_argument("--seeds", type=int, default=160, help="start postures per configuration")
    p.add_argument("--duration", type=float, default=30.0, help="s per run")
    p.add_argument("--transient", type=float, default=10.0, help="s discarded before statistics")
    p.add_argument("--chunk", type=int, default=None, help="runs per batch (default: auto)")
    p.add_argument("--out", default="results/rule_gain_continuum")
    p.add_argument("--plot-only", action="store_true", help="draw the maps of a finished sweep")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    out = Path(args.out)
    if not args.plot_only:
        spec = build_spec(
            args.velocities, args.factors, args.seeds, args.duration, args.transient, args.preset
        )
        res = sweep_engine.run_spec(spec, out, chunk_size=args.chunk, progress=not args.no_progress)
        print(f"{res.n_runs:,} runs in {res.wall_s:.1f} s (compile {res.compile_s:.1f} s)")
    print("wrote", ", ".join(str(w) for w in draw(out)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
