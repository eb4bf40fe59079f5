"""The ``walknet`` console script (DESIGN §6.1): ``run``, ``sweep velocity``, ``sweep amputation``,
``sweep spec``, ``bench``, ``fit``, ``scenario``, ``plot``, ``info``, ``render``. The commands
that simulate take ``--preset`` and ``--out``; long work shows a progress bar; every ``--help``
states every option's default (:class:`Parser`)."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from io import StringIO
from pathlib import Path

import numpy as np

from walknet_jax import presets
from walknet_jax.cli import args as cli_args
from walknet_jax.cli.args import UsageError
from walknet_jax.sweep import join as sweep_join
from walknet_jax.sweep.records import HELP as RECORDS_HELP

PRESET_HELP = (
    f"parameter preset: {', '.join(presets.PRESETS)} (default {presets.DEFAULT_PRESET!r}, the preset "
    "that reproduces the seed's gait continuum on the kinematic body, and 'tuned_mjx' with "
    "--body mjx; see docs/design.md §4.3)"
)
MJX_PRESET = "tuned_mjx"
#: Transient when --transient is not given: min(TRANSIENT_MAX, duration / 3), valid for any run.
TRANSIENT_MAX = 10.0
TRANSIENT_HELP = (
    f"seconds discarded before statistics (default: min({TRANSIENT_MAX:g} s, duration / 3))"
)
CPU_DEVICES_HELP = (
    "XLA host devices to split the CPU into; batched rollouts shard over them (default "
    "$WALKNET_CPU_DEVICES or one per core; ignored where XLA_FLAGS sets "
    "--xla_force_host_platform_device_count; no effect on a GPU)"
)


class DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that states every option's default: ``(default: X)`` is appended where the help
    text does not already say ``default``; a ``None`` default must be explained in the text."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, argparse.SUPPRESS) or action.nargs == 0:
            return text
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """``ArgumentParser`` with :class:`DefaultsFormatter`; ``add_subparsers`` hands the class
    on, so every subcommand, including those other modules register, prints its defaults."""

    def __init__(self, *args, formatter_class=DefaultsFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)

    def error(self, message: str):
        """A usage error: one line ``PROG: error: MESSAGE`` on stderr, exit status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _common(p: argparse.ArgumentParser, out_default: str) -> None:
    p.add_argument("--preset", default=None, choices=presets.PRESETS, help=PRESET_HELP)
    p.add_argument("--body", default="kinematic", choices=("kinematic", "mjx"), help="body model")
    p.add_argument(
        "--swing-net",
        type=int,
        default=1,
        choices=(1, 2, 3),
        help="Swing-net version (seed Sect. 3.1)",
    )
    p.add_argument(
        "--duration",
        type=cli_args.positive_seconds,
        default=60.0,
        help="simulated seconds per run (default 60)",
    )
    p.add_argument("--transient", type=cli_args.finite_float, default=None, help=TRANSIENT_HELP)
    p.add_argument(
        "--out",
        type=cli_args.out_dir,
        default=out_default,
        help=f"output directory (default {out_default})",
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _config(args):
    from walknet_jax.types import Config

    if not np.isfinite(args.duration) or args.duration <= 0:
        raise UsageError(f"--duration must be > 0 s, got {args.duration}")
    if args.transient is None:
        args.transient = min(TRANSIENT_MAX, args.duration / 3.0)
    if args.transient < 0 or args.transient >= args.duration:
        raise UsageError(f"--transient must lie in [0, duration) s, got {args.transient}")
    return Config(body=args.body, swing_net=args.swing_net, duration=args.duration)


def _figures(ds, summary, cfg, out: Path, transient: float, title: str) -> list[Path]:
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


def cmd_run(args) -> int:
    from walknet_jax import sweep
    from walknet_jax.analysis import io, plots

    cfg = _config(args)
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


def _run_engine(spec, out: Path, args, replace_other: bool):
    """``sweep.engine.run_spec`` with the CLI's errors; ``replace_other``: a store of another
    spec in ``out`` is replaced (else refused)."""
    from walknet_jax.sweep import engine as sweep_engine
    from walknet_jax.sweep import lease as sweep_lease
    from walknet_jax.sweep import processes as sweep_processes

    overwrite = getattr(args, "overwrite", False)
    if replace_other and not overwrite:
        stored = sweep_engine.stored_spec_hash(out)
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
    from walknet_jax.sweep import engine as sweep_engine
    from walknet_jax.sweep.spec import SpecError, SweepSpec

    cfg = _config(args)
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
    ds = sweep_engine.open_dataset(out)
    figures = _figures(ds, summary, cfg, out, args.transient, f"{args.preset}, {args.body}")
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


def cmd_bench(args) -> int:
    from walknet_jax.sweep import benchmark

    results = []
    for batch in args.batch:  # a list of batch sizes ≥ 1 (cli_args.batch_list)
        if args.body == "mjx":
            r = benchmark.mjx_throughput(batch, duration=args.duration, preset=args.preset)
        else:
            r = benchmark.kinematic_throughput(batch, duration=args.duration, preset=args.preset)
        results.append(r)
        if not args.json:
            print(benchmark.format_result(r), flush=True)
    if args.json:
        print(json.dumps(results[0] if len(results) == 1 else results))
    if args.plot:
        benchmark.plot_throughput(results, args.plot)
    return 0


def cmd_scenario(args) -> int:
    from walknet_jax import scenarios

    if args.list or not args.name:
        for sc in scenarios.all_scenarios():
            print(f"{sc.name:22s} [{sc.body}] {sc.summary}")
        return 0 if args.list else 2
    try:
        # Loading the registry imports the MJX body; its notice that MJX's optional warp
        # backend is absent is no part of a usage error's one line.
        with contextlib.redirect_stderr(StringIO()):
            scenarios.get(args.name)
    except KeyError as err:
        raise UsageError(f"argument name: {err.args[0]}") from None
    out = Path(args.out or f"results/scenarios/{args.name}")
    result = scenarios.run(args.name, out, quick=args.quick)
    print(f"{result.name}: {'PASS' if result.passed else 'FAIL'} — {result.claim}")
    for key, value in result.metrics.items():
        print(f"  {key}: {value}")
    print(f"wrote {out / 'result.json'}" + "".join(f", {f}" for f in result.figures))
    return 0 if result.passed else 1


def _stick_options(args) -> dict:
    """``--noise-seeds`` / ``--hard-duration`` (stick only) as ``stick_problem`` options."""
    options = {"n_seeds": args.noise_seeds, "hard_duration": args.hard_duration}
    options = {k: v for k, v in options.items() if v is not None}
    if options and args.target != "stick":
        raise UsageError("argument --noise-seeds/--hard-duration: apply to --target stick only")
    return options


def cmd_fit(args) -> int:
    from walknet_jax.fit import report as fit_report

    try:
        doc = fit_report.run(
            args.target,
            args.out,
            steps=args.steps,
            starts=args.starts,
            grad=args.grad,
            seed=args.seed,
            progress=not args.no_progress,
            hard_generations=args.hard_generations,
            hard_random=args.hard_random,
            problem_options=_stick_options(args),
        )
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    params = {k: round(v["value"], 4) for k, v in doc["fitted_params"].items()}
    losses = {"best_loss": doc["best_loss"], "hard_best_loss": doc.get("hard_best_loss")}
    print(json.dumps({"target": args.target} | losses | {"params": params}))
    print(f"wrote {Path(args.out) / 'fit.json'}, params.json, loss.png, before_after.png")
    return 0


def _add_run(sub) -> None:
    run = sub.add_parser(
        "run", help="one hexapod at one velocity: record, summary.json, footfall.png"
    )
    _common(run, "results/run")
    run.add_argument(
        "--velocity",
        type=cli_args.finite_float,
        default=0.3,
        help="commanded velocity, m/s (default 0.3)",
    )
    run.add_argument("--seed", type=int, default=0, help="start-posture seed")
    run.set_defaults(func=cmd_run)


def _add_sweep(sub) -> None:
    sw = sub.add_parser("sweep", help="batched sweeps: velocity, amputation")
    sw_sub = sw.add_subparsers(dest="kind", required=True)
    for kind, help_ in (
        ("velocity", "velocity × start postures → continuum and delay 3-1 figures"),
        ("amputation", "masks × velocities → walk/fail matrix"),
    ):
        p = sw_sub.add_parser(kind, help=help_)
        _common(p, f"results/{kind}")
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


def _add_bench(sub) -> None:
    bench = sub.add_parser(
        "bench", help="closed-loop throughput (kinematic; mjx also times bare mjx.step)"
    )
    bench.add_argument("--body", default="kinematic", choices=("kinematic", "mjx"), help="body")
    bench.add_argument(
        "--batch",
        type=cli_args.batch_list,
        default="4096",
        help="configurations per batch, or a,b,c",
    )
    bench.add_argument(
        "--plot", default=None, help="write a throughput-vs-batch PNG here (default: no plot)"
    )
    bench.add_argument(
        "--duration",
        type=cli_args.positive_seconds,
        default=2.0,
        help="simulated seconds per timing run",
    )
    bench.add_argument("--preset", default=None, choices=presets.PRESETS, help=PRESET_HELP)
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument(
        "--cpu-devices",
        type=cli_args.positive_int,
        default=argparse.SUPPRESS,
        help=CPU_DEVICES_HELP,
    )
    bench.set_defaults(func=cmd_bench)


def _add_fit(sub) -> None:
    fit = sub.add_parser(
        "fit",
        help="fit parameters to synthetic, fly or stick-insect targets (docs/design.md §7)",
        description="Multi-start fit (optax Adam, gradient clipping, bounded parameters, early "
        "stopping, resumable checkpoint in --out) of a relaxed, truncated Walknet rollout "
        "(tuned preset, kinematic body) to target gait statistics (fly, stick; then CMA-ES on "
        "the hard controller's statistics) or, for synthetic, to foot-x and swing trajectories "
        "of 0.6 s windows simulated with known rule parameters (rule-1 gain, rule-2 window "
        "start, rule-3 gain: parameter recovery); writes DIR/fit.json, params.json, loss.png, "
        "before_after.png.",
    )
    fit.add_argument("--target", required=True, choices=("synthetic", "fly", "stick"))
    fit.add_argument("--out", type=cli_args.out_dir, default="results/fit", help="output directory")
    positive = cli_args.positive_int
    fit.add_argument("--steps", type=positive, default=120, help="optimiser steps (default 120)")
    fit.add_argument(
        "--starts", type=positive, default=8, help="random starts, vmapped (default 8)"
    )
    fit.add_argument(
        "--grad",
        default=None,
        choices=("es", "ad", "mix"),
        help="gradient: 'es' smoothed estimate, 'ad' autodiff (short horizons only) or 'mix' "
        "(autodiff as a control variate of 'es', docs/fitting.md); default: 'ad' for synthetic "
        "(0.6 s windows), 'es' for fly and stick",
    )
    fit.add_argument("--seed", type=int, default=0, help="seed of starts and ES perturbations")
    _add_fit_hard_stage(fit)
    fit.add_argument("--no-progress", action="store_true", help="hide the progress line")
    fit.set_defaults(func=cmd_fit)


def _add_fit_hard_stage(fit: argparse.ArgumentParser) -> None:
    """``walknet fit`` options of the hard-controller (CMA-ES) stage."""
    fit.add_argument(
        "--hard-generations",
        type=cli_args.non_negative_int,
        default=40,
        help="CMA-ES generations per start of the hard-controller stage (fly, stick; 0: none; "
        "default 40)",
    )
    fit.add_argument(
        "--hard-random",
        type=cli_args.non_negative_int,
        default=0,
        help="extra random starts of the hard stage (besides the 2 best relaxed ones and the "
        "preset; default 0)",
    )
    fit.add_argument(
        "--noise-seeds",
        type=cli_args.positive_int,
        default=None,
        help="stick: PEP-jitter noise seeds per hard-loss evaluation (and as many other seeds "
        "for the validation; default 8; a GPU affords 64)",
    )
    fit.add_argument(
        "--hard-duration",
        type=cli_args.positive_seconds,
        default=None,
        help="stick: simulated seconds per hard-loss run (default 30)",
    )


def _add_scenario(sub) -> None:
    sc = sub.add_parser(
        "scenario",
        help="the seed's Section-4 behaviours: backward, standing, curve, disturbances, …",
        description="Run one behaviour of the seed's Section 4 and judge its claim; writes "
        "DIR/result.json and the scenario's figure(s). Exit status 1 when the claim is not met.",
    )
    sc.add_argument("name", nargs="?", help="scenario name (see --list)")
    sc.add_argument("--list", action="store_true", help="list the scenarios and exit")
    sc.add_argument(
        "--out",
        type=cli_args.out_dir,
        default=None,
        help="output directory (default results/scenarios/NAME)",
    )
    sc.add_argument("--quick", action="store_true", help="the small version the tests run")
    sc.set_defaults(func=cmd_scenario)


def build_parser() -> argparse.ArgumentParser:
    """The ``walknet`` parser: global options, then one builder per subcommand."""
    from walknet_jax.cli import info
    from walknet_jax.cli import plot as plot_cli
    from walknet_jax.cli import render as render_cli

    parser = Parser(prog="walknet", description="Walknet stick-insect walking controller in JAX")
    parser.add_argument("--version", action=info.VersionAction)
    parser.add_argument(
        "--cpu-devices", type=cli_args.positive_int, default=None, help=CPU_DEVICES_HELP
    )
    parser.add_argument(
        "--no-compile-cache",
        action="store_true",
        help="do not keep compiled programs on disk for the next run (default: keep them in "
        "$WALKNET_COMPILE_CACHE or ~/.cache/walknet_jax/xla; compile_cache.py)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_add_run, _add_sweep, _add_bench, _add_fit, _add_scenario):
        add(sub)
    info.add_parser(sub)
    plot_cli.add_parser(sub)
    render_cli.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """The console script. Called with ``argv=None`` (the ``walknet`` script, ``python -m
    walknet_jax.cli``) it first splits the CPU into host devices (``host_devices``) and turns
    on the persistent compilation cache (``compile_cache``); called with an argument list
    (tests, other scripts) it leaves the process's devices and JAX's settings alone."""
    args = build_parser().parse_args(argv)
    args.argv = sys.argv[1:] if argv is None else list(argv)  # for `sweep spec --processes`
    if argv is None:
        from walknet_jax import host_devices
        from walknet_jax.cli import compile_cache

        host_devices.request_cpu_devices(args.cpu_devices)
        if not args.no_compile_cache:
            compile_cache.enable()
    if args.func in (cmd_run, cmd_sweep, cmd_bench) and args.preset is None:
        args.preset = MJX_PRESET if args.body == "mjx" else presets.DEFAULT_PRESET
    try:
        return args.func(args)
    except UsageError as err:
        prog = " ".join(
            ["walknet", args.command] + ([args.kind] if args.command == "sweep" else [])
        )
        print(f"{prog}: {err} (see {prog} --help)", file=sys.stderr, flush=True)
        raise


if __name__ == "__main__":
    sys.exit(main())
