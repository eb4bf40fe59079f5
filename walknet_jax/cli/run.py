"""``walknet run``: one hexapod at one velocity → run.zarr, summary.json, footfall.png."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from walknet_jax import presets
from walknet_jax.cli import args as cli_args
from walknet_jax.cli import common
from walknet_jax.cli.args import UsageError


def cmd_run(args) -> int:
    from walknet_jax import sweep
    from walknet_jax.analysis import io, plots

    cfg = common.config(args)
    try:
        sweep.validate_velocities([args.velocity])
    except ValueError as err:
        raise UsageError(f"argument --velocity: {err}") from None
    params = presets.get_preset(args.preset)
    batched, table = sweep.grid(params, [args.velocity], 1, seed=args.seed)
    record = sweep.run_batched(batched, cfg, progress=not args.no_progress, seed=args.seed)
    summary = sweep.summarize_record(record, cfg, table, args.preset, args.transient)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ds = io.records_to_dataset(record, cfg, summary, preset=args.preset, seed=args.seed)
    io.write_dataset(ds, out / "run.zarr")
    row = summary.iloc[0].to_dict()
    io.write_json(row, out / "summary.json")
    plots.footfall_diagram(
        record.swinging[0],
        cfg.ctrl_dt,
        t_start=args.transient,
        t_end=min(args.transient + 10.0, cfg.duration),
        title=f"{args.preset}, {args.body}, v = {args.velocity} m/s",
        path=out / "footfall.png",
    )
    keys = (
        "period_s",
        "swing_s",
        "duty",
        "tcs",
        "frac_3down",
        "frac_4down",
        "frac_5down",
        "speed_mps",
        "fell",
    )
    print(
        json.dumps(
            {
                k: (None if isinstance(row[k], float) and not np.isfinite(row[k]) else row[k])
                for k in keys
            }
        )
    )
    print(f"wrote {out / 'run.zarr'}, {out / 'summary.json'}, {out / 'footfall.png'}")
    return 0


def add_parser(sub) -> None:
    """Register ``walknet run`` on the CLI's subparsers."""
    run = sub.add_parser(
        "run", help="one hexapod at one velocity: record, summary.json, footfall.png"
    )
    common.add_options(run, "results/run")
    run.add_argument(
        "--velocity",
        type=cli_args.finite_float,
        default=0.3,
        help="commanded velocity, m/s (default 0.3)",
    )
    run.add_argument("--seed", type=int, default=0, help="start-posture seed")
    run.set_defaults(func=cmd_run)
