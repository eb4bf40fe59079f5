"""The ``walknet`` console script (DESIGN §6.1): ``run``, ``sweep velocity``, ``sweep amputation``,
``sweep spec``, ``bench``, ``fit``, ``scenario``, ``plot``, ``info``, ``render``. The commands
that simulate take ``--preset`` and ``--out``; long work shows a progress bar; every ``--help``
states every option's default (``common.Parser``).

One module per subcommand, each with its ``add_parser(subparsers)`` and its handler:

- ``run`` — one hexapod at one velocity: record, summary, footfall diagram;
- ``sweep`` — ``sweep velocity``, ``sweep amputation`` and ``sweep spec`` through the engine;
- ``bench`` — closed-loop throughput of either body;
- ``fit`` — fit parameters to synthetic, fly or stick-insect targets;
- ``scenario`` — one behaviour of the seed's Section 4 and its verdict;
- ``plot`` — figures from an existing sweep store;
- ``render`` — a MuJoCo video and filmstrip of one walk;
- ``info`` — versions, backend and devices;

and what they share:

- ``common`` — the help formatter, the parser class, the simulating commands' options;
- ``args`` — argument validators and the one-line usage error;
- ``compile_cache`` — JAX's persistent compilation cache for the next run.
"""

from __future__ import annotations

import argparse
import sys

from walknet_jax import presets
from walknet_jax.cli import args as cli_args
from walknet_jax.cli import common
from walknet_jax.cli.args import UsageError


def build_parser() -> argparse.ArgumentParser:
    """The ``walknet`` parser: global options, then one module per subcommand."""
    from walknet_jax.cli import bench, fit, info, plot, render, run, scenario, sweep

    parser = common.Parser(
        prog="walknet", description="Walknet stick-insect walking controller in JAX"
    )
    parser.add_argument("--version", action=info.VersionAction)
    parser.add_argument(
        "--cpu-devices", type=cli_args.positive_int, default=None, help=common.CPU_DEVICES_HELP
    )
    parser.add_argument(
        "--no-compile-cache",
        action="store_true",
        help="do not keep compiled programs on disk for the next run (default: keep them in "
        "$WALKNET_COMPILE_CACHE or ~/.cache/walknet_jax/xla; cli/compile_cache.py)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for module in (run, sweep, bench, fit, scenario, info, plot, render):
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """The console script. Called with ``argv=None`` (the ``walknet`` script, ``python -m
    walknet_jax.cli``) it first splits the CPU into host devices (``host_devices``) and turns
    on the persistent compilation cache (``compile_cache``); called with an argument list
    (tests, other scripts) it leaves the process's devices and JAX's settings alone."""
    from walknet_jax.cli import bench, run, sweep

    args = build_parser().parse_args(argv)
    args.argv = sys.argv[1:] if argv is None else list(argv)  # for `sweep spec --processes`
    if argv is None:
        from walknet_jax import host_devices
        from walknet_jax.cli import compile_cache

        host_devices.request_cpu_devices(args.cpu_devices)
        if not args.no_compile_cache:
            compile_cache.enable()
    if args.func in (run.cmd_run, sweep.cmd_sweep, bench.cmd_bench) and args.preset is None:
        args.preset = common.MJX_PRESET if args.body == "mjx" else presets.DEFAULT_PRESET
    try:
        return args.func(args)
    except UsageError as err:
        prog = " ".join(
            ["walknet", args.command] + ([args.kind] if args.command == "sweep" else [])
        )
        print(f"{prog}: {err} (see {prog} --help)", file=sys.stderr, flush=True)
        raise
