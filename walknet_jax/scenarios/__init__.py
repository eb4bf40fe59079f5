"""The behaviours of the seed's Section 4 as a scenario library.

A scenario is one behaviour the seed claims for Walknet (backward walking, standing, curve
walking, disturbances, random starts, amputation, rule 6, searching …). Each lives in its own
module of this package and registers itself with ``@scenario``: a function
``run(out: Path, quick: bool) -> ScenarioResult`` that builds the configuration and any
perturbation, simulates it, writes its figure(s) to ``out``, and returns the numbers its claim is
judged by. ``quick=True`` is the small version the CPU tests use; ``quick=False`` the full one
behind ``results/scenarios/``. ``walknet scenario NAME --out DIR`` runs one, ``--list`` lists
them.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
from collections.abc import Callable
from pathlib import Path

#: Modules of this package that define scenarios, in the order ``walknet scenario --list`` uses.
SCENARIO_MODULES = (
    "backward",
    "standing",
    "curve",
    "disturbance",
    "random_start",
    "amputation",
    "rule6",
    "searching",
)


@dataclasses.dataclass
class ScenarioResult:
    """What one scenario run found.

    Attributes:
        name: scenario name.
        claim: the seed's claim in one sentence, with the number it is judged by.
        passed: whether the measured numbers meet the claim.
        metrics: the measured numbers (JSON-serialisable), with units in the keys.
        figures: paths of the figures written.
    """

    name: str
    claim: str
    passed: bool
    metrics: dict
    figures: list[Path] = dataclasses.field(default_factory=list)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["figures"] = [str(f) for f in self.figures]
        return d


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A registered scenario: its name, one-line summary, body and run function."""

    name: str
    summary: str
    body: str
    run: Callable[[Path, bool], ScenarioResult]


_REGISTRY: dict[str, Scenario] = {}


def scenario(name: str, summary: str, body: str = "kinematic"):
    """Decorator registering ``run(out, quick) -> ScenarioResult`` as scenario ``name``.

    Args:
        name: CLI name (lowercase, ``-`` separated).
        summary: one line for ``walknet scenario --list`` and the README.
        body: ``'kinematic'``, ``'mjx'`` or ``'both'``.
    """

    def register(fn):
        if name in _REGISTRY:
            raise ValueError(f"scenario {name!r} registered twice")
        _REGISTRY[name] = Scenario(name, summary, body, fn)
        return fn

    return register


def _load_all() -> None:
    for module in SCENARIO_MODULES:
        try:
            importlib.import_module(f"{__name__}.{module}")
        except ModuleNotFoundError as err:
            if err.name != f"{__name__}.{module}":
                raise


def all_scenarios() -> list[Scenario]:
    """Every registered scenario, in the order of ``SCENARIO_MODULES`` (then of registration).

    The registry fills in import order, which depends on who imported a module first (a test
    collection imports them in file order), hence the explicit sort.
    """
    _load_all()
    order = {f"{__name__}.{m}": i for i, m in enumerate(SCENARIO_MODULES)}
    registered = list(_REGISTRY.values())
    return sorted(
        registered,
        key=lambda sc: (order.get(sc.run.__module__, len(order)), registered.index(sc)),
    )


def get(name: str) -> Scenario:
    """The scenario called ``name``; a ``KeyError`` lists the known names."""
    _load_all()
    if name not in _REGISTRY:
        known = ", ".join(sc.name for sc in all_scenarios()) or "(none)"
        raise KeyError(f"unknown scenario {name!r}; known: {known}")
    return _REGISTRY[name]


def run(name: str, out: str | Path, quick: bool = False) -> ScenarioResult:
    """Run scenario ``name`` into ``out`` (created) and write ``out/result.json``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result = get(name).run(out, quick)
    (out / "result.json").write_text(json.dumps(result.to_json(), indent=2, default=float))
    return result
