"""MJX walk matrix after amputation: 22 masks (≤ 2 legs) × velocities × start postures, with and
without the posture adaptation of ``posture.py``, judged against the acceptance targets.

A run *walks* when it neither fell nor diverged and its body speed after the transient is at
least half the command (``sweeps/amputation.py``'s criterion). Judged (``acceptance.json``):

* every single-leg loss walks in ≥ 90 % of its start postures at every velocity;
* ≥ 60 % of the 15 two-leg losses walk in at least half of their runs (all velocities pooled);
* the intact hexapod walks in every run.

Without the adaptation is ``tuned_mjx`` with ``swing.amputation_shift_x/_y`` set to 0 (one-value
sweep axes): the two sweeps have the same runs and start postures and share one compiled
program (column ``posture_adaptation`` 1 / 0 in ``summary.csv``). Writes to ``--out``:
``with/`` and ``without/`` (each ``dataset.zarr``, ``summary.csv``, ``spec.json``),
``summary.csv`` (both), ``walk_matrix.csv`` (with), ``walk_matrix_unadapted.csv``,
``acceptance.json`` and ``amputation_matrix.png`` (kinematic body, MJX without and with the
adaptation, side by side).

GPU (the stage ``sweeps/gpu/mjx_amputation.sh``)::

    python sweeps/mjx_amputation.py --velocities 0.1:0.4:4 --seeds 32 --duration 30

CPU, a reduced matrix (2 cores; about an hour on a quiet machine)::

    nice -n 10 python sweeps/mjx_amputation.py --velocities 0.1,0.4 --seeds 2 --duration 20 \\
        --out results/mjx_amputation/cpu_matrix
"""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from walknet_jax import legs, presets, sweep
from walknet_jax.analysis import plots
from walknet_jax.sweep import engine as sweep_engine
from walknet_jax.sweep.spec import Axis, SweepSpec

PRESET = "tuned_mjx"
KINEMATIC_MATRIX = Path("results/scenarios/amputation/walk_matrix.csv")
SINGLE_TARGET, PAIR_RUN_TARGET, PAIR_MASK_TARGET = 0.9, 0.5, 0.6


def build_spec(args, adapted: bool) -> SweepSpec:
    """The sweep with (``adapted``) or without the preset's posture adaptation. Both specs have
    the same runs in the same order, so run i starts from the same posture in both."""
    swing = presets.get_preset(PRESET).swing
    shift_x, shift_y = (np.asarray(a, float) * adapted for a in
                        (swing.amputation_shift_x, swing.amputation_shift_y))  # fmt: skip
    return SweepSpec(
        name="mjx_amputation" if adapted else "mjx_amputation_unadapted",
        preset=PRESET,
        body="mjx",
        duration=args.duration,
        transient=args.transient,
        velocities=tuple(sweep.parse_values(args.velocities)),
        masks=tuple(parse_masks(args.masks)),
        seeds=args.seeds,
        axes=(
            Axis("swing.amputation_shift_x", (shift_x.tolist(),), name="shift_x"),
            Axis("swing.amputation_shift_y", (shift_y.tolist(),), name="shift_y"),
        ),
    )


def parse_masks(text: str) -> list[str]:
    """``'all'`` (the 22 masks with ≤ 2 legs removed) or a list ``intact,L3,L2+R3``."""
    if text.strip() == "all":
        return [legs.mask_name(m) for m in legs.all_masks(2)]
    names = [t.strip() for t in text.split(",") if t.strip()]
    return [legs.mask_name(legs.parse_mask(t)) for t in names]


def walks(summary: pd.DataFrame) -> pd.Series:
    """No fall, no divergence, speed ≥ half the command (after the transient)."""
    ok = ~summary["fell"].astype(bool) & ~summary["diverged"].astype(bool)
    return ok & (summary["speed_mps"] >= 0.5 * summary["velocity"])


def acceptance(summary: pd.DataFrame) -> dict:
    """The targets above, per condition (``posture_adaptation`` 0 / 1)."""
    s = summary.assign(walks=walks(summary))
    n_lost = s["amputated"].map(lambda m: int(6 - legs.parse_mask(m).sum()))
    doc = {"intact_identical_with_and_without": _intact_identical(s)}
    for cond, grp in s.groupby("posture_adaptation"):
        lost = n_lost[grp.index]
        cells = grp[lost == 1].groupby(["amputated", "velocity"])["walks"].mean()
        pairs = grp[lost == 2].groupby("amputated")["walks"].mean()
        walking_pairs = sorted(pairs.index[pairs >= PAIR_RUN_TARGET])
        doc["with" if cond else "without"] = {
            "intact_fraction": float(grp.loc[lost == 0, "walks"].mean()),
            "single_min_cell": float(cells.min()),
            "single_cells_below_target": {
                f"{m}@{v:g}": float(f) for (m, v), f in cells[cells < SINGLE_TARGET].items()
            },
            "single_fraction": float(grp.loc[lost == 1, "walks"].mean()),
            "pair_fraction_by_mask": {m: round(float(f), 3) for m, f in pairs.items()},
            "pairs_walking": walking_pairs,
            "pairs_walking_count": len(walking_pairs),
            "pairs_total": len(pairs),
            "met": bool(
                grp.loc[lost == 0, "walks"].all()
                and cells.min() >= SINGLE_TARGET
                and len(walking_pairs) >= PAIR_MASK_TARGET * len(pairs)
            ),
        }
    return doc


def _intact_identical(s: pd.DataFrame) -> bool | None:
    """Whether every summary number of the intact runs is the same with and without the
    adaptation (it is the identity for the intact body); None without intact runs."""
    intact = s[s["amputated"] == ""].sort_values(["posture_adaptation", "velocity", "replicate"])
    if intact.empty:
        return None
    a, b = (
        g.select_dtypes("number").drop(columns="posture_adaptation").to_numpy()
        for _, g in intact.groupby("posture_adaptation")
    )
    return bool(a.shape == b.shape and np.array_equal(a, b, equal_nan=True))


def matrix(summary: pd.DataFrame, cond: int) -> pd.DataFrame:
    s = summary.assign(walks=walks(summary))
    s = s[s["posture_adaptation"] == cond]
    m = s.groupby(["amputated", "velocity"], sort=False)["walks"].mean().unstack()
    return m


def side_by_side(mjx_without, mjx_with, path, kinematic_csv=KINEMATIC_MATRIX) -> Figure:
    """Kinematic body (``tuned``), MJX without and with the posture adaptation (``tuned_mjx``)."""
    panels = []
    if Path(kinematic_csv).exists():
        kin = pd.read_csv(kinematic_csv, index_col=0, keep_default_na=False)
        kin.index = kin.index.astype(str)
        cols = [c for c in kin.columns if float(c) <= float(max(mjx_with.columns)) + 1e-9]
        panels.append((kin.reindex(mjx_with.index)[cols], "kinematic body (tuned)"))
    panels += [
        (mjx_without, "MJX, tuned_mjx without posture adaptation"),
        (mjx_with, "MJX, tuned_mjx (posture adaptation)"),
    ]
    fig = Figure(figsize=(4.2 * len(panels), 6.4), layout="constrained")
    for ax, (m, title) in zip(fig.subplots(1, len(panels)), panels):
        plots.amputation_matrix(m, ax=ax, title=title)
        ax.title.set_fontsize(9)
    fig.savefig(path, dpi=100)
    return fig


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--velocities", default="0.1:0.4:4", help="start:stop:count or a,b,c (m/s)")
    p.add_argument("--masks", default="all", help="'all' (22 masks) or intact,L3,L2+R3")
    p.add_argument("--seeds", type=int, default=32, help="start postures per configuration")
    p.add_argument("--duration", type=float, default=30.0, help="s per run")
    p.add_argument("--transient", type=float, default=5.0, help="s discarded before statistics")
    p.add_argument("--chunk", type=int, default=None, help="runs per compiled batch (default auto)")
    p.add_argument("--out", default="results/mjx_amputation/matrix")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--dry-run", action="store_true", help="validate and print sizes only")
    args = p.parse_args(argv)
    specs = {1: build_spec(args, True), 0: build_spec(args, False)}
    n = specs[1].plan().n_runs
    print(f"2 × {n} MJX runs × {args.duration:g} s ({specs[1].config().n_steps} control steps)")
    if args.dry_run:
        return 0
    import jax

    out = Path(args.out)
    parts, wall = [], 0.0
    for cond, spec in specs.items():
        res = sweep_engine.run_spec(
            spec, out / ("with" if cond else "without"), chunk_size=args.chunk,
            progress=not args.no_progress,
        )  # fmt: skip
        parts.append(res.summary.assign(posture_adaptation=cond))
        wall += res.wall_s
    summary = pd.concat(parts, ignore_index=True)
    summary.to_csv(out / "summary.csv", index=False)
    with_, without = matrix(summary, 1), matrix(summary, 0)
    with_.to_csv(out / "walk_matrix.csv", float_format="%.3g")
    without.to_csv(out / "walk_matrix_unadapted.csv", float_format="%.3g")
    side_by_side(without, with_, out / "amputation_matrix.png")
    doc = acceptance(summary)
    doc["provenance"] = {
        "script": "sweeps/mjx_amputation.py",
        "args": vars(args),
        "runs": 2 * n,
        "wall_s": round(wall, 1),
        "runs_per_s": round(2 * n / wall, 2),
        "device": f"{jax.devices()[0].device_kind} × {len(jax.devices())}",
        "date": datetime.date.today().isoformat(),
    }
    (out / "acceptance.json").write_text(json.dumps(doc, indent=1))
    print(json.dumps({k: doc[k] for k in ("with", "without")}, indent=1))
    print(f"{2 * n} runs in {wall:.0f} s ({2 * n / wall:.1f} runs/s); wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
