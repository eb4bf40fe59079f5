"""``walknet sweep velocity``, ``sweep amputation`` and ``sweep spec``: batched sweeps through
the sweep engine into DIR/dataset.zarr, DIR/summary.csv and their figures (DESIGN §6.1, §8)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from walknet_jax import presets
from walknet_jax.cli import args as cli_args
from walknet_jax.cli import common
from walknet_jax.cli.args import UsageError
from walknet_jax.sweep import join as sweep_join
from walknet_jax.sweep.records import HELP as RECORDS_HELP


def write_figures(ds, summary, cfg, out: Path, transient: float, title: str) -> list[Path]:
    """A sweep's figures in ``out``: footfall diagrams at the slowest, middle and fastest
    velocity, the continuum map (more than one velocity) and delay 3-1 against period (seed
    Figs. 2 and 6); returns their paths."""
    from walknet_jax import legs
    from walknet_jax.analysis import plots

    written = []
    dt = cfg.ctrl_dt * cfg.record_stride
    # Footfall diagrams: slowest, middle and fastest velocity (first start posture each, of
    # the runs that kept their records).
    order = summary[summary["has_record"]].sort_values(["velocity", "run"])
    order = order.drop_duplicates("velocity")
    picks = order.iloc[[0, len(order) // 2, -1]] if len(order) >= 3 else order
    for _, row in picks.iterrows():
        i = int(row["run"])
        path = out / f"footfall_v{row['velocity']:.3f}.png"
        plots.footfall_diagram(
            ds["swinging"].isel(run=i).values,
            dt,
            leg_mask=legs.parse_mask(row["amputated"]),
            t_start=transient,
            t_end=min(transient + 10.0, cfg.duration),
            title=f"{title}, v = {row['velocity']:.3f} m/s",
            path=path,
        )
        written.append(path)
    if summary["velocity"].nunique() > 1:
        path = out / "continuum.png"
        plots.continuum_map(summary["velocity"].to_numpy(), summary, path=path, title=title)
        written.append(path)
    path = out / "delay31_vs_period.png"
    plots.delay31_vs_period(
        summary["period_s"].to_numpy(),
        summary["delay31_chain_s"].to_numpy(),
        color=summary["velocity"].to_numpy(),
        color_label="velocity (m/s)",
        title=title,
        path=path,
    )
    written.append(path)
    return written


def _run_engine(spec, out: Path, args, replace_other: bool):
    """``sweep.engine.run_spec`` with the CLI's errors; ``replace_other``: a store of another
    spec in ``out`` is replaced (else refused)."""
    from walknet_jax.sweep import engine as sweep_engine
    from walknet_jax.sweep import lease as sweep_lease
    from walknet_jax.sweep import processes as sweep_processes
    from walknet_jax.sweep import store as sweep_store

    overwrite = getattr(args, "overwrite", False)
    if replace_other and not overwrite:
        stored = sweep_store.stored_spec_hash(out)
        overwrite = stored is not None and stored != spec.hash
    try:
        return sweep_engine.run_spec(
            spec, out, chunk_size=args.chunk, progress=not args.no_progress, overwrite=overwrite
        )
    except (sweep_engine.SweepError, sweep_processes.ProcessError, sweep_lease.LeaseError) as err:
        raise SystemExit(f"error: {err}") from None


def _speed_line(res) -> str:
    """``… in W s (R runs/s, E M env-steps/s, compile C s)`` of a SweepResult."""
    return (
        f"in {res.wall_s:.1f} s ({res.runs_per_s:,.1f} runs/s, "
        f"{res.env_steps_per_s:,.0f} env-steps/s, compile {res.compile_s:.1f} s)"
    )


def _sweep(args, masks, name: str) -> int:
    import jax

    from walknet_jax import legs, sweep
    from walknet_jax.sweep import store as sweep_store
    from walknet_jax.sweep.spec import SpecError, SweepSpec

    cfg = common.config(args)
    spec = args.velocities
    if spec is None:  # 16 velocities over the preset's documented range
        lo, hi = presets.VELOCITY_RANGE[args.preset]
        spec = f"{lo}:{hi}:16"
    try:
        velocities = sweep.parse_values(spec)
        sweep.validate_velocities(velocities)
    except ValueError as err:
        raise UsageError(f"argument --velocities: {err}") from None
    try:
        spec = SweepSpec(
            name=name,
            preset=args.preset,
            body=args.body,
            swing_net=args.swing_net,
            duration=args.duration,
            transient=args.transient,
            velocities=tuple(velocities),
            masks=tuple(legs.mask_name(m) for m in (masks or [np.ones(6)])),
            seeds=args.seeds,
            seed=args.seed,
            records=args.records,
        )
    except (ValueError, SpecError) as err:
        raise UsageError(str(err)) from None
    n_dev = len(jax.local_devices())
    args.chunk = -(-args.chunk // n_dev) * n_dev  # a multiple of the device count
    out = Path(args.out)
    res = _run_engine(spec, out, args, replace_other=True)
    summary = res.summary
    ds = sweep_store.open_dataset(out)
    figures = write_figures(ds, summary, cfg, out, args.transient, f"{args.preset}, {args.body}")
    if name == "amputation":
        from walknet_jax.analysis import plots

        walk = summary.assign(
            walks=(summary["fell"] == 0) & (summary["speed_mps"] > 0.5 * summary["velocity"])
        )
        table_ = walk.groupby(["amputated", "velocity"])["walks"].mean().unstack()
        table_.to_csv(out / "walk_matrix.csv")
        plots.amputation_matrix(table_, path=out / "amputation_matrix.png")
        figures.append(out / "amputation_matrix.png")
    print(
        f"{len(summary)} runs {_speed_line(res)}; records: {res.records}; wrote "
        f"{out / 'summary.csv'}, {res.path}, " + ", ".join(str(f) for f in figures)
    )
    return 0


def cmd_sweep(args) -> int:
    from walknet_jax import legs

    if args.kind == "velocity":
        return _sweep(args, None, "velocity")
    if args.masks == "all":
        masks = legs.all_masks(2)
    else:
        try:
            masks = [legs.parse_mask(m) for m in args.masks.split(",")]
        except ValueError as err:
            raise UsageError(f"argument --masks: {err}") from None
    return _sweep(args, masks, "amputation")


def cmd_sweep_spec(args) -> int:
    from walknet_jax.sweep import engine as sweep_engine
    from walknet_jax.sweep import launch as sweep_launch
    from walknet_jax.sweep.spec import SpecError, SweepSpec, load_spec

    out = Path(args.out)
    if args.processes is not None:  # N local processes of this command (docs/multiprocess.md)
        return sweep_launch.launch(getattr(args, "argv", sys.argv[1:]), args.processes, out)
    procs = sweep_join.connect_cli(args)  # before JAX starts: jax.distributed for N processes
    try:
        spec = load_spec(args.file)
        changes = {"preset": args.preset, "records": args.records}
        changes = {k: v for k, v in changes.items() if v is not None}
        if changes:
            spec = SweepSpec.from_dict(spec.to_dict() | changes)
    except OSError as err:
        raise UsageError(f"argument file: {err}") from None
    except SpecError as err:  # names the SweepSpec field
        raise UsageError(str(err)) from None
    if args.resume and not (out / sweep_engine.STORE).exists():
        raise UsageError(f"argument --resume: {out / sweep_engine.STORE} does not exist")
    res = _run_engine(spec, out, args, replace_other=False)
    on = f" on {procs.count} processes ({procs.name}: {procs.mine[0]})" if procs.count > 1 else ""
    print(
        f"{res.n_runs} runs, {res.chunks_run} of {res.n_chunks} chunks run now{on} "
        f"({res.chunks_skipped} already done) {_speed_line(res)}; records: {res.records}; "
        f"wrote {res.path}, {out / 'summary.csv'}, {out / 'spec.json'}"
    )
    return 0


def add_parser(sub) -> None:
    """Register ``walknet sweep`` (``velocity``, ``amputation``, ``spec``) on the CLI's
    subparsers."""
    sw = sub.add_parser("sweep", help="batched sweeps: velocity, amputation")
    sw_sub = sw.add_subparsers(dest="kind", required=True)
    for kind, help_ in (
        ("velocity", "velocity × start postures → continuum and delay 3-1 figures"),
        ("amputation", "masks × velocities → walk/fail matrix"),
    ):
        p = sw_sub.add_parser(kind, help=help_)
        common.add_options(p, f"results/{kind}")
        p.add_argument(
            "--velocities",
            default=None,
            help="start:stop:count or a,b,c (m/s); default: 16 over the preset's range "
            "(tuned 0.05–0.75, seed2013 and hector2021 0.05–0.6)",
        )
        p.add_argument(
            "--seeds",
            type=cli_args.positive_int,
            default=4,
            help="start postures per configuration",
        )
        p.add_argument("--seed", type=int, default=0, help="base seed")
        p.add_argument(
            "--chunk",
            type=cli_args.positive_int,
            default=256,
            help="runs per compiled batch (default 256)",
        )
        p.add_argument("--records", default=None, help=RECORDS_HELP)
        if kind == "amputation":
            p.add_argument(
                "--masks", default="all", help="'all' (22 masks, ≤ 2 legs) or L2,R3,L2+R3"
            )
        p.set_defaults(func=cmd_sweep)
    _add_sweep_spec(sw_sub)


def _add_sweep_spec(sw_sub) -> None:
    spec = sw_sub.add_parser(
        "spec",
        help="generic sweep from a JSON SweepSpec file (chunked, sharded, resumable)",
        description="Run the sweep a JSON file describes (fields of walknet_jax.sweep.spec."
        "SweepSpec) into DIR/dataset.zarr, DIR/summary.csv and DIR/spec.json.",
        epilog="Resume: re-running the same command after an interruption skips the finished "
        "chunks and yields the identical dataset. A store made by a different spec is refused "
        "(use another --out, or --overwrite).",
    )
    spec.add_argument("file", help="JSON spec file")
    spec.add_argument(
        "--out", type=cli_args.out_dir, default="results/spec", help="output directory"
    )
    spec.add_argument(
        "--preset",
        default=None,
        choices=presets.PRESETS,
        help="override the spec's preset (default: the spec's own, else "
        f"{presets.DEFAULT_PRESET!r})",
    )
    spec.add_argument(
        "--chunk",
        type=cli_args.positive_int,
        default=None,
        help="runs per batch (default: auto)",
    )
    spec.add_argument(
        "--records", default=None, help=RECORDS_HELP + "; overrides the spec's 'records'"
    )
    spec.add_argument(
        "--resume", action="store_true", help="require an existing store in --out to continue"
    )
    spec.add_argument("--overwrite", action="store_true", help="discard an existing store")
    spec.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    sweep_join.add_arguments(spec)  # --processes, --coordinator, … (docs/multiprocess.md)
    spec.set_defaults(func=cmd_sweep_spec)
