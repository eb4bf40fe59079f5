"""Which runs of a sweep keep their full records: ``none``, ``all``, ``every K``, ``runs I,J,…``.

A sweep always stores one summary row per run (DESIGN §6.1 columns). Full records — the swing
states ``swinging`` (T, 6) and the pose samples ``foot_x``, ``x``, ``y``, ``yaw`` — are a
choice (``SweepSpec.records``, ``--records``):

- ``none``: summaries only;
- ``all``: every run;
- ``every K``: runs 0, K, 2K, …;
- ``runs I,J,…``: the listed runs;
- default (``None``): ``all`` below :data:`ALL_BELOW` runs; from :data:`ALL_BELOW` runs on,
  summaries plus the records of the first run at each commanded velocity — the runs the
  footfall figures of ``walknet sweep`` draw — at most :data:`MAX_DEFAULT` of them, spread
  evenly over the velocities (slowest, middle and fastest always among them).

:func:`record_mask` turns a choice into a (n_runs,) mask (stored as ``has_record``);
:func:`canonical` names what is stored, so that two choices that store the same runs (e.g. the
default and ``all`` for a small sweep, ``every 1`` and ``all``) give the same spec hash.
"""

from __future__ import annotations

import hashlib
import re

import numpy as np

#: Sweeps with fewer runs keep every run's records by default.
ALL_BELOW = 100_000
#: Most records the default keeps in a sweep of ≥ ALL_BELOW runs.
MAX_DEFAULT = 64
HELP = (
    "which runs keep full records (swing states, pose): 'none', 'all', 'every K' or "
    f"'runs I,J,...' (default: all below {ALL_BELOW:,} runs; from {ALL_BELOW:,} runs on, "
    f"summaries only plus the first run at each velocity, at most {MAX_DEFAULT}, for the "
    "footfall figures)"
)
_FORMS = "'none', 'all', 'every K' (K ≥ 1) or 'runs I,J,…'"
_EVERY = re.compile(r"^every\s*[ :=]?\s*(\d+)$")
_RUNS = re.compile(r"^runs\s*[ :=]?\s*(\d+(?:\s*,\s*\d+)*)\s*,?$")


class RecordsError(ValueError):
    """A records choice is malformed or names runs the sweep does not have."""


def parse(choice) -> tuple[str, object]:
    """``(kind, argument)`` of a records choice: ``('auto', None)``, ``('none', None)``,
    ``('all', None)``, ``('every', K)`` or ``('runs', (I, J, …))`` (sorted, unique).

    Args:
        choice: ``None`` (default), a string form, or a list of run indices.

    Raises:
        RecordsError: one line naming the accepted forms.
    """
    if choice is None:
        return "auto", None
    if isinstance(choice, (list, tuple)):
        if not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in choice):
            raise RecordsError(f"a run list must hold integers ≥ 0, got {list(choice)!r}")
        return "runs", tuple(sorted(set(choice)))
    if not isinstance(choice, str):
        raise RecordsError(f"must be {_FORMS}, got {choice!r}")
    text = choice.strip().lower()
    if text in ("none", "all"):
        return text, None
    if m := _EVERY.match(text):
        k = int(m.group(1))
        if k < 1:
            raise RecordsError(f"'every K' needs K ≥ 1, got {choice!r}")
        return "every", k
    if m := _RUNS.match(text):
        return "runs", tuple(sorted({int(i) for i in m.group(1).split(",")}))
    raise RecordsError(f"must be {_FORMS}, got {choice!r}")


def check(choice, n_runs: int) -> None:
    """Raise :class:`RecordsError` if ``choice`` is malformed or lists runs ≥ ``n_runs``."""
    kind, arg = parse(choice)
    if kind == "runs" and arg and arg[-1] >= n_runs:
        raise RecordsError(f"run {arg[-1]} is out of range: the sweep has runs 0..{n_runs - 1}")


def default_runs(velocity: np.ndarray) -> np.ndarray:
    """Run indices of the default subset: the first run at each velocity, ≤ MAX_DEFAULT.

    Args:
        velocity: (n_runs,) commanded velocity per run, m/s.
    """
    values, first = np.unique(np.asarray(velocity, float), return_index=True)  # sorted by v
    n = values.size
    if n > MAX_DEFAULT:
        keep = np.round(np.linspace(0, n - 1, MAX_DEFAULT)).astype(int)  # distinct: n > 64
        keep[np.argmin(np.abs(keep - n // 2))] = n // 2  # the middle one, as the CLI's picks
        first = first[keep]
    return np.sort(first)


def record_mask(choice, n: int, velocity=None) -> np.ndarray:
    """(n,) bool: which of the ``n`` runs keep records under ``choice`` (validated).

    Args:
        choice: a records choice (see :func:`parse`).
        n: runs in the sweep.
        velocity: callable returning the (n,) commanded velocity per run, m/s; called only
            for the default subset of a sweep of ≥ ALL_BELOW runs.
    """
    check(choice, n)
    kind, arg = parse(choice)
    if kind == "auto":
        kind = "all" if n < ALL_BELOW else "default"
    mask = np.zeros(n, bool)
    if kind == "all":
        mask[:] = True
    elif kind == "every":
        mask[::arg] = True
    elif kind == "runs":
        mask[list(arg)] = True
    elif kind == "default":
        mask[default_runs(velocity())] = True
    return mask


def canonical(mask: np.ndarray) -> str:
    """What is stored, as text: ``'all'``, ``'none'``, ``'every K'`` or ``'runs <digest>'``."""
    mask = np.asarray(mask, bool)
    runs = np.flatnonzero(mask)
    if runs.size == mask.size:
        return "all"
    if runs.size == 0:
        return "none"
    k = int(runs[1] - runs[0]) if runs.size > 1 else mask.size
    if runs[0] == 0 and np.array_equal(runs, np.arange(0, mask.size, k)):
        return f"every {k}"
    return "runs " + hashlib.sha256(runs.astype("<i8").tobytes()).hexdigest()[:16]
