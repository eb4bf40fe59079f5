"""What the ``walknet`` subcommands share: help that states every default, the one-line usage
error, the options of the commands that simulate and the ``Config`` they make (DESIGN §6.1)."""

from __future__ import annotations

import argparse

import numpy as np

from walknet_jax import presets
from walknet_jax.cli import args as cli_args
from walknet_jax.cli.args import UsageError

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


def add_options(p: argparse.ArgumentParser, out_default: str) -> None:
    """The options of ``run`` and ``sweep velocity / amputation``: preset, body, Swing-net,
    duration, transient, output directory, progress bar."""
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


def config(args):
    """The run's ``Config`` from the parsed options; sets the default transient
    (min(TRANSIENT_MAX, duration / 3)) and refuses a transient outside [0, duration)."""
    from walknet_jax.types import Config

    if not np.isfinite(args.duration) or args.duration <= 0:
        raise UsageError(f"--duration must be > 0 s, got {args.duration}")
    if args.transient is None:
        args.transient = min(TRANSIENT_MAX, args.duration / 3.0)
    if args.transient < 0 or args.transient >= args.duration:
        raise UsageError(f"--transient must lie in [0, duration) s, got {args.transient}")
    return Config(body=args.body, swing_net=args.swing_net, duration=args.duration)
