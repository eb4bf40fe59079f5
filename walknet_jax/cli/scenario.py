"""``walknet scenario``: run one behaviour of the seed's Section 4 and judge its claim."""

from __future__ import annotations

import contextlib
from io import StringIO
from pathlib import Path

from walknet_jax.cli import args as cli_args
from walknet_jax.cli.args import UsageError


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


def add_parser(sub) -> None:
    """Register ``walknet scenario`` on the CLI's subparsers."""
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
