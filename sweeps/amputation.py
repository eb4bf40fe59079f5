"""Amputation sweep: leg masks (all 22 with ≤ 2 legs removed) × velocity → walk/fail matrix.

A run *walks* when it neither fell nor diverged and its body speed after the transient exceeds
half the commanded velocity (the criterion of ``walknet sweep amputation``). Phase plots show the
swing-onset phases of the remaining legs (relative to L1, or to R1 when L1 is missing) for the
intact animal and each single-leg amputation at the median velocity, pooled over start postures.

Writes to ``--out`` (default ``results/amputation/``): ``dataset.zarr`` (resumable),
``summary.csv``, ``spec.json``, ``walk_matrix.csv``, ``amputation_matrix.png`` and
``phases_<mask>.png``.

Example (2-core CPU, a few minutes)::

    python sweeps/amputation.py --masks all --velocities 0.1:0.5:5 --seeds 2 --duration 40
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from walknet_jax import legs, presets, sweep
from walknet_jax.analysis import gait, plots
from walknet_jax.sweep import engine as sweep_engine
from walknet_jax.sweep import store as sweep_store
from walknet_jax.sweep.spec import SweepSpec


def walks(summary) -> np.ndarray:
    """(n_runs,) bool: no fall, no divergence, body speed > half the commanded velocity."""
    ok = ~summary["fell"].astype(bool) & ~summary["diverged"].astype(bool)
    return (ok & (summary["speed_mps"] > 0.5 * summary["velocity"])).to_numpy()


def phase_plots(out: Path, spec: SweepSpec, summary) -> list[Path]:
    """Phase histograms of the remaining legs: intact and single amputations, median velocity."""
    ds = sweep_store.open_dataset(out)
    dt = float(ds["time"][0])
    vs = np.sort(summary["velocity"].unique())
    v = vs[len(vs) // 2]
    written = []
    for name in [m for m in summary["amputated"].unique() if "+" not in m]:
        rows = summary[(summary["amputated"] == name) & (summary["velocity"] == v)]
        mask = legs.parse_mask(name)
        ref = 0 if mask[0] else 3
        pooled = [[] for _ in legs.LEG_NAMES]
        for run in rows["run"]:
            sw = ds["swinging"].isel(run=int(run)).values
            phases = gait.relative_phases(sw, dt, ref=ref, leg_mask=mask, transient=spec.transient)
            for k, p in enumerate(phases):
                pooled[k].append(p)
        phases = [np.concatenate(p) if p else np.zeros(0) for p in pooled]
        label = name or "intact"
        path = out / f"phases_{label.replace('+', '_')}.png"
        plots.phase_histograms(
            phases,
            path,
            ref=legs.LEG_NAMES[ref],
            title=f"{label}: swing-onset phases at v = {v:.2f} m/s ({len(rows)} runs)",
        )
        written.append(path)
    return written


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default=presets.DEFAULT_PRESET, choices=presets.PRESETS)
    p.add_argument("--body", default="kinematic", choices=("kinematic", "mjx"))
    p.add_argument("--masks", default="all", help="'all' (22 masks, ≤ 2 legs) or L2,R3,L2+R3")
    p.add_argument("--velocities", default="0.1:0.5:5", help="start:stop:count or a,b,c (m/s)")
    p.add_argument("--seeds", type=int, default=2, help="start postures per configuration")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=40.0, help="s per run")
    p.add_argument("--transient", type=float, default=10.0, help="s discarded before statistics")
    p.add_argument("--chunk", type=int, default=None, help="runs per batch (default: auto)")
    p.add_argument("--out", default="results/amputation")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    masks = (
        [legs.mask_name(m) for m in legs.all_masks(2)]
        if args.masks == "all"
        else args.masks.split(",")
    )
    spec = SweepSpec(
        name="amputation",
        preset=args.preset,
        body=args.body,
        duration=args.duration,
        transient=args.transient,
        velocities=tuple(sweep.parse_values(args.velocities)),
        masks=tuple(masks),
        seeds=args.seeds,
        seed=args.seed,
    )
    out = Path(args.out)
    res = sweep_engine.run_spec(
        spec, out, chunk_size=args.chunk, progress=not args.no_progress, overwrite=args.overwrite
    )
    s = res.summary.assign(walks=walks(res.summary))
    matrix = s.groupby(["amputated", "velocity"], sort=False)["walks"].mean().unstack()
    matrix.to_csv(out / "walk_matrix.csv", float_format="%.3g")
    plots.amputation_matrix(
        matrix,
        title=f"Walking after amputation ({args.preset}, {args.body})",
        path=out / "amputation_matrix.png",
    )
    written = [out / "amputation_matrix.png", *phase_plots(out, spec, s)]
    print(matrix.rename(index=lambda m: m or "intact").to_string(float_format="{:.2f}".format))
    print(
        f"{res.n_runs} runs in {res.wall_s:.1f} s ({res.runs_per_s:.1f} runs/s); wrote "
        f"{res.path}, {out / 'summary.csv'}, {out / 'walk_matrix.csv'}, "
        + ", ".join(str(w) for w in written)
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
