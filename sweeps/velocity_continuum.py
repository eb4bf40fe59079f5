"""Gait continuum over commanded velocity: velocity × start postures (seed Fig. 6 replica).

Writes to ``--out`` (default ``results/velocity_continuum/``): ``dataset.zarr`` (resumable: re-run
the same command after an interruption), ``summary.csv`` (one row per run), ``spec.json``,
``continuum_table.csv`` (medians per velocity), ``continuum.png`` (period, swing, stance, duty,
delays, TCS, legs-down fractions vs velocity), ``delay31_vs_period.png`` (seed Fig. 6: delay
3-1, hind → middle → front chain, vs period with the wave / tetrapod / tripod regions) and
``footfall_v*.png`` (slowest, middle and fastest velocity).

Example (2-core CPU, about a minute)::

    python sweeps/velocity_continuum.py --velocities 0.05:0.75:16 --seeds 4 --duration 60
"""

from __future__ import annotations

import argparse
from pathlib import Path

from walknet_jax import legs, presets, sweep
from walknet_jax.analysis import plots
from walknet_jax.sweep import engine as sweep_engine
from walknet_jax.sweep import store as sweep_store
from walknet_jax.sweep.spec import SweepSpec


def build_spec(args) -> SweepSpec:
    return SweepSpec(
        name="velocity_continuum",
        preset=args.preset,
        body=args.body,
        duration=args.duration,
        transient=args.transient,
        velocities=tuple(sweep.parse_values(args.velocities)),
        seeds=args.seeds,
        seed=args.seed,
    )


def figures(out: Path, spec: SweepSpec, summary) -> list[Path]:
    """Continuum map, delay 3-1 vs period and three footfall diagrams from the stored sweep."""
    title = f"{spec.preset}, {spec.body}"
    plots.continuum_map(summary["velocity"], summary, path=out / "continuum.png", title=title)
    plots.delay31_vs_period(
        summary["period_s"].to_numpy(),
        summary["delay31_chain_s"].to_numpy(),
        color=summary["velocity"].to_numpy(),
        title=f"{title}: delay 3-1 (hind → middle → front) vs period",
        path=out / "delay31_vs_period.png",
    )
    written = [out / "continuum.png", out / "delay31_vs_period.png"]
    ds = sweep_store.open_dataset(out)
    dt = float(ds["time"][0])
    first = summary[summary["replicate"] == 0].sort_values("velocity")
    for _, row in first.iloc[[0, len(first) // 2, -1]].drop_duplicates("run").iterrows():
        path = out / f"footfall_v{row['velocity']:.3f}.png"
        plots.footfall_diagram(
            ds["swinging"].isel(run=int(row["run"])).values,
            dt,
            leg_mask=legs.parse_mask(row["amputated"]),
            t_start=spec.transient,
            t_end=min(spec.transient + 10.0, spec.duration),
            title=f"{title}, v = {row['velocity']:.3f} m/s ({row['gait_class']})",
            path=path,
        )
        written.append(path)
    return written


def main(argv=None) -> int:
    lo, hi = presets.VELOCITY_RANGE[presets.DEFAULT_PRESET]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default=presets.DEFAULT_PRESET, choices=presets.PRESETS)
    p.add_argument("--body", default="kinematic", choices=("kinematic", "mjx"))
    p.add_argument("--velocities", default=f"{lo}:{hi}:16", help="start:stop:count or a,b,c")
    p.add_argument("--seeds", type=int, default=4, help="start postures per velocity")
    p.add_argument("--seed", type=int, default=0, help="base seed")
    p.add_argument("--duration", type=float, default=60.0, help="s per run")
    p.add_argument("--transient", type=float, default=10.0, help="s discarded before statistics")
    p.add_argument("--chunk", type=int, default=None, help="runs per batch (default: auto)")
    p.add_argument("--out", default="results/velocity_continuum")
    p.add_argument("--overwrite", action="store_true", help="discard an existing store")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    spec = build_spec(args)
    out = Path(args.out)
    res = sweep_engine.run_spec(
        spec, out, chunk_size=args.chunk, progress=not args.no_progress, overwrite=args.overwrite
    )
    summary = res.summary
    metrics = ["period_s", "swing_s", "stance_s", "duty", "delay31_chain_s", "tcs", "speed_mps"]
    table = summary.groupby("velocity")[metrics].median()
    table["gait_class"] = summary.groupby("velocity")["gait_class"].agg(lambda s: s.mode()[0])
    table.to_csv(out / "continuum_table.csv", float_format="%.4g")
    written = figures(out, spec, summary)
    print(table.to_string(float_format=lambda x: f"{x:.3f}"))
    print(
        f"{res.n_runs} runs in {res.wall_s:.1f} s ({res.runs_per_s:.1f} runs/s, "
        f"{res.chunks_skipped} chunks resumed); wrote {res.path}, {out / 'summary.csv'}, "
        + ", ".join(str(w) for w in written)
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
