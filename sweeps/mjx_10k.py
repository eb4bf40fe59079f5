"""≥ 10,000-configuration MJX sweep for the GPU: velocity × rule gains × amputation masks.

Grid (default): 6 velocities (0.1–0.6 m/s) × 22 masks (≤ 2 legs removed) × 13 gain vectors
(preset gains, and rule 1, 2 or 3 scaled by 0, 0.5, 1.5, 2) × 6 start postures = 10,296 runs of
20 s on the MJX body, in chunks of one compiled program sharded over all local GPUs; resumable.

Run on a GPU machine (written for it; not run on CPU or in CI)::

    python sweeps/mjx_10k.py --out results/mjx_10k

Check the spec and sizes first, without compiling anything::

    python sweeps/mjx_10k.py --dry-run

Writes ``dataset.zarr``, ``summary.csv``, ``spec.json``, ``walk_matrix.csv``,
``amputation_matrix.png`` (preset gains) and ``continuum.png`` (intact, preset gains) to
``--out``, and appends wall time, runs/s and physics steps/s to ``results/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import datetime
from pathlib import Path

import numpy as np

from walknet_jax import legs, presets, sweep
from walknet_jax.analysis import plots
from walknet_jax.sweep import engine as sweep_engine
from walknet_jax.sweep.spec import Axis, SweepSpec


def gain_vectors(preset: str, rules=(0, 1, 2), factors=(0.0, 0.5, 1.5, 2.0)) -> list[list[float]]:
    """Preset gains first, then rule r's gain × factor (others unchanged) for each (r, factor)."""
    base = np.asarray(presets.get_preset(preset).rules.gain, float)
    out = [base.tolist()]
    for r in rules:
        for f in factors:
            g = base.copy()
            g[r] *= f
            out.append(g.tolist())
    return out


def build_spec(args) -> SweepSpec:
    return SweepSpec(
        name="mjx_10k",
        preset=args.preset,
        body="mjx",
        duration=args.duration,
        transient=args.transient,
        velocities=tuple(sweep.parse_values(args.velocities)),
        masks=tuple(legs.mask_name(m) for m in legs.all_masks(2)),
        seeds=args.seeds,
        axes=(Axis("rules.gain", tuple(gain_vectors(args.preset)), name="gain_vector"),),
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default=presets.DEFAULT_PRESET, choices=presets.PRESETS)
    p.add_argument("--velocities", default="0.1:0.6:6", help="start:stop:count or a,b,c (m/s)")
    p.add_argument("--seeds", type=int, default=6, help="start postures per configuration")
    p.add_argument("--duration", type=float, default=20.0, help="s per run")
    p.add_argument("--transient", type=float, default=5.0, help="s discarded before statistics")
    p.add_argument("--chunk", type=int, default=2048, help="runs per compiled batch")
    p.add_argument("--out", default="results/mjx_10k")
    p.add_argument("--benchmarks", default="results/benchmarks.md", help="file to append to")
    p.add_argument("--dry-run", action="store_true", help="validate and print sizes only")
    args = p.parse_args(argv)
    spec = build_spec(args)
    cfg, n = spec.config(), spec.plan().n_runs
    print(f"{n} runs × {cfg.n_steps} control steps × {cfg.n_substeps} physics substeps")
    if args.dry_run:
        return 0
    import jax

    out = Path(args.out)
    res = sweep_engine.run_spec(spec, out, chunk_size=args.chunk)
    s = res.summary
    s = s.assign(walks=(~s["fell"] & ~s["diverged"] & (s["speed_mps"] > 0.5 * s["velocity"])))
    base = s[s["gain_vector"] == 0]
    matrix = base.groupby(["amputated", "velocity"], sort=False)["walks"].mean().unstack()
    matrix.to_csv(out / "walk_matrix.csv", float_format="%.3g")
    plots.amputation_matrix(matrix, title="MJX, preset gains", path=out / "amputation_matrix.png")
    intact = base[base["amputated"] == ""]
    plots.continuum_map(intact["velocity"], intact, path=out / "continuum.png", title="MJX")
    steps = res.runs_per_s * cfg.n_steps * cfg.n_substeps
    row = (
        f"| {datetime.date.today()} | sweeps/mjx_10k.py | {jax.devices()[0].device_kind} × "
        f"{len(jax.devices())} | {res.n_runs} runs × {spec.duration:g} s, chunk "
        f"{res.chunk_size} | {res.wall_s:.0f} s (incl. compile) | {res.runs_per_s:.1f} runs/s | "
        f"{steps:.3g} physics steps/s | {res.chunks_skipped} chunks resumed |\n"
    )
    bench = Path(args.benchmarks)
    bench.parent.mkdir(parents=True, exist_ok=True)
    with bench.open("a") as f:
        f.write(row)
    print(row, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
