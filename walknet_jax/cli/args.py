"""Checked ``walknet`` arguments: argparse ``type=`` validators and the one-line usage error.

Bad input ends the command before anything is compiled, with one line on stderr that names the
flag and exit status 2 (argparse's convention for usage errors), e.g. ``walknet bench: error:
argument --batch: must be an integer ≥ 1 or a list a,b,c of them, got '0' (see walknet bench
--help)``. Checks that need more than the flag's own text (a store that must exist, a flag that
applies to one target only, a velocity range) raise :class:`UsageError` in the command, before
it simulates; ``cli.main`` prints it in the same form.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path


class UsageError(SystemExit):
    """A usage error found after parsing: exit status 2, ``str(err)`` = ``error: MESSAGE``.

    ``cli.main`` prints it as ``walknet COMMAND: error: MESSAGE (see …)`` and re-raises it;
    callers of the command functions (tests) can match the message
    (``pytest.raises(SystemExit, match=)``).
    """

    def __init__(self, message: str):
        super().__init__(2)
        self.message = message

    def __str__(self) -> str:
        return f"error: {self.message}"


def positive_int(text: str) -> int:
    """An integer ≥ 1 (batch sizes, seeds, steps, chunk sizes)."""
    return _integer(text, 1)


def non_negative_int(text: str) -> int:
    """An integer ≥ 0 (counts where 0 means none)."""
    return _integer(text, 0)


def _integer(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer ≥ {low}, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be an integer ≥ {low}, got {text!r}")
    return value


def batch_list(text: str) -> list[int]:
    """``'4096'`` or ``'256,1024,4096'``: batch sizes, each ≥ 1."""
    try:
        values = [int(part) for part in str(text).split(",")]
    except ValueError:
        values = []
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(
            f"must be an integer ≥ 1 or a list a,b,c of them, got {text!r}"
        )
    return values


def finite_float(text: str) -> float:
    """A finite number (velocities, m/s; transients, s)."""
    return _number(text, -math.inf, "a finite number")


def positive_seconds(text: str) -> float:
    """A finite duration > 0 s."""
    return _number(text, 0.0, "a number of seconds > 0")


def _number(text: str, above: float, requirement: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > above):
        raise argparse.ArgumentTypeError(f"must be {requirement}, got {text!r}")
    return value


def out_dir(text: str) -> str:
    """An output directory: refused where it, or a folder above it, is an existing file."""
    path = Path(text)
    for part in (path, *path.parents):
        if part.exists() and not part.is_dir():
            where = "is" if part == path else f"lies under {str(part)!r}, which is"
            raise argparse.ArgumentTypeError(
                f"{text!r} {where} an existing file; --out names a directory"
            )
    return text
