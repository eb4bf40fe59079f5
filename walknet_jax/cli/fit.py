"""``walknet fit``: fit parameters to synthetic, fly or stick-insect targets (DESIGN §7)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from walknet_jax.cli import args as cli_args
from walknet_jax.cli.args import UsageError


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


def add_parser(sub) -> None:
    """Register ``walknet fit`` on the CLI's subparsers."""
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
