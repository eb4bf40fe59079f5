"""``walknet bench``: closed-loop throughput (kinematic; mjx also times bare ``mjx.step``)."""

from __future__ import annotations

import argparse
import json

from walknet_jax import presets
from walknet_jax.cli import args as cli_args
from walknet_jax.cli import common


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


def add_parser(sub) -> None:
    """Register ``walknet bench`` on the CLI's subparsers."""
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
    bench.add_argument("--preset", default=None, choices=presets.PRESETS, help=common.PRESET_HELP)
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument(
        "--cpu-devices",
        type=cli_args.positive_int,
        default=argparse.SUPPRESS,
        help=common.CPU_DEVICES_HELP,
    )
    bench.set_defaults(func=cmd_bench)
