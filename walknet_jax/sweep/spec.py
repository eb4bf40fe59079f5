"""Sweep specifications: which configurations a sweep runs, validated before anything compiles.

A :class:`SweepSpec` names the axes of a sweep — commanded velocity, any Param by dotted path
(optionally one element of it: ``rules.gain[2]``), amputation masks and start-posture
replicates — how they combine (``grid``: Cartesian product; ``list``: zipped; ``random``:
``n_samples`` independent draws), and the static settings (preset, body, duration). It is
flattened to one ``run`` axis (:meth:`SweepSpec.plan`); run ``i`` draws its start posture from
``fold_in(key(seed), i)``, so its result never depends on chunking or device count (DESIGN §3).

Run order (grid): velocity outermost, then masks, then ``axes`` in order, start-posture
replicates innermost. Specs are plain JSON (:meth:`SweepSpec.to_json`, :func:`load_spec`);
:attr:`SweepSpec.hash` is a stable hash of the canonical JSON, stored in every dataset.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import re
from pathlib import Path

import jax
import numpy as np
import pandas as pd

from walknet_jax import legs, presets
from walknet_jax.struct import get_path, set_path
from walknet_jax.sweep import records as sweep_records
from walknet_jax.sweep.batch import MAX_SPEED
from walknet_jax.types import Config, Params

SAMPLING = ("grid", "list", "random")
#: Paths a spec may not sweep directly (they have their own fields: ``masks``, ``seeds``).
RESERVED = {"leg_mask": "masks", "start_phase": "seeds / random_start"}
#: Allowed closed ranges (low, high, unit) of Params with physical limits.
RANGES = {
    "velocity": (-MAX_SPEED, MAX_SPEED, "m/s"),
    "yaw_rate": (-10.0, 10.0, "rad/s"),
    "motivation.tau": (1e-3, math.inf, "s"),
    "motivation.channel_tau": (1e-3, math.inf, "s"),
    "motivation.min_swing_time": (0.0, 10.0, "s"),
    "stance.body_height": (0.01, 1.0, "m"),
    "rules.r3_window_placement": (0.0, 1.0, "1"),
    "rules.r3_contra_max_speed": (0.0, math.inf, "m/s"),
}
_PATH = re.compile(r"^([A-Za-z_][\w.]*?)(?:\[(\s*\d+\s*(?:,\s*\d+\s*)*)\])?$")


class SpecError(ValueError):
    """A sweep spec is invalid; the message names the field and what is allowed."""


class SweepError(RuntimeError):
    """The sweep cannot run as asked (store of another spec, bad chunk size, …)."""


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept Param.

    Attributes:
        path: dotted Params path, optionally indexing one element: ``'stance.body_height'``,
            ``'rules.gain[2]'`` (rule 3's gain), ``'rules.r3_shift[0,1]'``.
        values: values for ``grid`` / ``list`` sampling (and choices for ``random``): scalars,
            or nested lists broadcastable to the element's shape.
        low, high: uniform range for ``random`` sampling of a scalar element (instead of values).
        name: column name in the run table and dataset (default: path with ``._[],`` → ``_``).
        units: unit of the values in the dataset (``'s'``, ``'m'``; default: the unit
            :data:`RANGES` gives the path, else ``'1'``).
    """

    path: str
    values: tuple = ()
    low: float | None = None
    high: float | None = None
    name: str | None = None
    units: str | None = None

    @property
    def column(self) -> str:
        return self.name or re.sub(r"[^\w]+", "_", self.path).strip("_")

    def split(self) -> tuple[str, tuple[int, ...]]:
        """(dotted leaf path, element index) of :attr:`path`."""
        m = _PATH.match(self.path.strip())
        if not m:
            raise SpecError(f"axis path {self.path!r} is malformed: use 'a.b' or 'a.b[i]'")
        index = tuple(int(i) for i in m.group(2).split(",")) if m.group(2) else ()
        return m.group(1), index

    def to_dict(self) -> dict:
        d = {"path": self.path, "values": list(self.values)}
        d |= {k: float(getattr(self, k)) for k in ("low", "high") if getattr(self, k) is not None}
        d |= {"name": self.name} if self.name else {}
        return d | ({"units": self.units} if self.units else {})

    @property
    def unit(self) -> str:
        """:attr:`units`, else the unit of :data:`RANGES` for the path, else ``'1'``."""
        return self.units or RANGES.get(self.split()[0], (None, None, "1"))[2]


@dataclasses.dataclass(frozen=True)
class Plan:
    """A spec flattened to ``n_runs`` runs.

    Attributes:
        table: one row per run: ``run, config, replicate, seed, velocity, amputated`` and one
            column per axis (its value when scalar, else the index into ``Axis.values``).
        values: axis path → (leaf path, element index, (n_runs, *element) float32 per run).
        masks: (n_runs, 6) leg presence masks (1 = present).
    """

    table: pd.DataFrame
    values: dict
    masks: np.ndarray

    @property
    def n_runs(self) -> int:
        return len(self.table)


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs. Validated on construction (:class:`SpecError`), before any compile.

    Attributes:
        name: sweep name (dataset attrs, progress bar).
        preset: base parameters (``presets.PRESETS``).
        body: ``'kinematic'`` or ``'mjx'``; swing_net: 1, 2 or 3; n_substeps: MJX physics steps
            per control step.
        duration: simulated time per run, s (> 0); transient: s discarded before statistics,
            in [0, duration).
        record_stride: control steps per recorded sample (swing states, analysis resolution).
        pose_stride: recorded samples per stored ``foot_x`` / pose sample.
        velocities: commanded velocities, m/s, in [−2, 2] (empty: the preset's velocity).
        masks: amputation masks: names (``''`` intact, ``'L2'``, ``'L2+R3'``) or 6 presence
            values (1 present, 0 amputated) in order L1 L2 L3 R1 R2 R3; ≤ 5 legs removed.
        seeds: start-posture replicates per configuration (≥ 1).
        seed: base seed; run i's key is ``fold_in(key(seed), i)``.
        random_start: start posture of run i drawn from its key (False: the preset's posture).
        axes: further swept Params (:class:`Axis`).
        sampling: ``'grid'``, ``'list'`` (axes zipped; length-1 axes broadcast) or ``'random'``.
        n_samples: configurations drawn by ``'random'`` sampling (each × ``seeds``).
        allow_nonfinite: let axis values be NaN/inf (robustness tests of the divergence flag).
        records: which runs keep full records (``sweep.records``): ``None`` (default: all
            below 100,000 runs, else a few for the footfall figures), ``'none'``, ``'all'``,
            ``'every K'``, ``'runs I,J,…'`` or a list of run indices.
    """

    name: str = "sweep"
    preset: str = presets.DEFAULT_PRESET
    body: str = "kinematic"
    swing_net: int = 1
    n_substeps: int = 5
    duration: float = 20.0
    transient: float = 10.0
    record_stride: int = 1
    pose_stride: int = 10
    velocities: tuple = ()
    masks: tuple = ("",)
    seeds: int = 1
    seed: int = 0
    random_start: bool = True
    axes: tuple = ()
    sampling: str = "grid"
    n_samples: int = 0
    allow_nonfinite: bool = False
    records: str | tuple | None = None

    def __post_init__(self) -> None:
        fix = object.__setattr__
        try:
            fix(self, "velocities", tuple(float(v) for v in np.ravel(self.velocities)))
            axes = [a if isinstance(a, Axis) else _axis(a) for a in self.axes]
            norm = [tuple(np.asarray(v, float).tolist() for v in a.values) for a in axes]
        except (TypeError, ValueError) as err:
            raise SpecError(f"SweepSpec.velocities / axes values must be numbers: {err}") from None
        fix(self, "axes", tuple(dataclasses.replace(a, values=v) for a, v in zip(axes, norm)))
        fix(self, "masks", tuple(self.masks))
        if isinstance(self.records, list):
            fix(self, "records", tuple(self.records))
        self.validate()
        fix(self, "masks", tuple(legs.mask_name(m) for m in self.mask_arrays()))

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["velocities"] = list(self.velocities)
        d["masks"] = list(self.masks)
        d["axes"] = [a.to_dict() for a in self.axes]
        d["duration"], d["transient"] = float(self.duration), float(self.transient)
        d["records"] = list(self.records) if isinstance(self.records, tuple) else self.records
        return d

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict) -> SweepSpec:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise SpecError(f"unknown spec field(s) {unknown}; fields are {sorted(known)}")
        return cls(**d)

    @property
    def hash(self) -> str:
        """16 hex digits of the SHA-256 of the canonical JSON (order and float-format stable).

        ``records`` enters as what it stores (``sweep.records.canonical``), and not at all
        where every run keeps its records: choices that store the same data hash the same.
        """
        d = self.to_dict()
        stored = sweep_records.canonical(self.record_mask())
        d.pop("records")
        d |= {} if stored == "all" else {"records": stored}
        canon = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canon.encode()).hexdigest()[:16]

    @property
    def n_runs(self) -> int:
        """Runs of the sweep (as ``plan().n_runs``, without building the plan)."""
        choices = [len(self.masks)] + [len(a.values) for a in self.all_axes()]
        n_cfg = {"grid": math.prod(choices), "list": max(choices)}.get(self.sampling)
        return (self.n_samples if n_cfg is None else n_cfg) * self.seeds

    def record_mask(self) -> np.ndarray:
        """(n_runs,) bool: the runs that keep full records (``records``)."""
        return sweep_records.record_mask(
            self.records, self.n_runs, lambda: self.plan().table["velocity"].to_numpy()
        )

    def config(self) -> Config:
        """The static Config of every run (a sweep compiles once per Config)."""
        keep = ("body", "swing_net", "duration", "record_stride", "n_substeps")
        return Config(**{k: getattr(self, k) for k in keep})

    def base_params(self) -> Params:
        """The preset's Params with numpy float32 leaves (host side, cached: do not mutate)."""
        return _preset_numpy(self.preset)

    # ------------------------------------------------------------------ validation
    def mask_arrays(self) -> list[np.ndarray]:
        """(6,) presence masks of ``masks`` (1 = present), validated."""
        return [_mask(m, f"SweepSpec.masks[{i}]") for i, m in enumerate(self.masks)]

    def column_units(self) -> dict:
        """Unit of each axis column of the run table (``velocity`` in m/s)."""
        return {"velocity": "m/s"} | {a.column: a.unit for a in self.axes}

    def all_axes(self) -> list[Axis]:
        """``axes`` with the velocity axis first (when ``velocities`` is given)."""
        vel = [Axis("velocity", tuple(self.velocities))] if self.velocities else []
        return vel + list(self.axes)

    def validate(self) -> None:
        """Raise :class:`SpecError` naming the first bad field and its allowed range."""
        d, t = self.duration, self.transient
        _need(re.fullmatch(r"[\w.+-]+", str(self.name)), "name", "be a word (\\w . + -)", self.name)
        _need(self.preset in presets.PRESETS, "preset", f"be one of {presets.PRESETS}", self.preset)
        _need(self.body in ("kinematic", "mjx"), "body", "be 'kinematic' or 'mjx'", self.body)
        _need(self.swing_net in (1, 2, 3), "swing_net", "be 1, 2 or 3", self.swing_net)
        _need(_real(d) and math.isfinite(d) and d > 0, "duration", "be finite and > 0 s", d)
        _need(_real(t) and 0 <= t < d, "transient", f"lie in [0, duration = {d}) s", t)
        for field in ("record_stride", "pose_stride", "n_substeps", "seeds"):
            v = getattr(self, field)
            _need(isinstance(v, int) and v >= 1, field, "be an integer ≥ 1", v)
        ok = isinstance(self.seed, int) and 0 <= self.seed < 2**32
        _need(ok, "seed", "be an integer in [0, 2**32)", self.seed)
        n_rec, ps = round(d / Config.ctrl_dt) // self.record_stride, self.pose_stride
        _need(n_rec >= ps, "pose_stride", f"be ≤ the {n_rec} recorded samples", ps)
        _need(self.sampling in SAMPLING, "sampling", f"be one of {SAMPLING}", self.sampling)
        ok = isinstance(self.n_samples, int) and self.n_samples >= 1
        ok = ok if self.sampling == "random" else self.n_samples == 0
        _need(ok, "n_samples", "be ≥ 1 for random sampling, else 0", self.n_samples)
        _need(len(self.masks) >= 1, "masks", "hold at least one mask ('' = intact)", [])
        self.mask_arrays()
        both = self.velocities and "velocity" in [a.split()[0] for a in self.axes]
        _check(not both, "give velocity in SweepSpec.velocities or as an axis, not both")
        base, seen = _preset_numpy(self.preset), set()
        for i, ax in enumerate(self.all_axes()):
            i -= bool(self.velocities)
            field = "SweepSpec.velocities" if i < 0 else f"SweepSpec.axes[{i}]"
            self._check_axis(ax, field, base)
            _check(ax.column not in seen, f"{field}: duplicate axis column {ax.column!r}")
            seen.add(ax.column)
        if self.sampling == "list":
            lengths = {len(self.masks)} | {len(a.values) for a in self.all_axes()}
            _check(
                len(lengths - {1}) <= 1,
                "list sampling zips the axes: masks and axes need "
                f"one common length (or 1), got lengths {sorted(lengths)}",
            )
        try:
            sweep_records.check(self.records, self.n_runs)
        except sweep_records.RecordsError as err:
            raise SpecError(f"SweepSpec.records: {err}") from None

    def _check_axis(self, ax: Axis, field: str, base: Params) -> None:
        path, index = ax.split()
        _check(path not in RESERVED, f"{field}: sweep {path!r} via SweepSpec.{RESERVED.get(path)}")
        try:
            shape = np.shape(get_path(base, path))
        except KeyError as err:
            raise SpecError(f"{field}.path: {err.args[0]}") from None
        ok = len(index) <= len(shape) and all(0 <= j < n for j, n in zip(index, shape))
        _check(ok, f"{field}.path: index {list(index)} out of range for {path!r} of shape {shape}")
        elem = shape[len(index) :]
        if ax.low is not None or ax.high is not None:
            lo, hi = ax.low, ax.high
            _check(self.sampling == "random", f"{field}: low/high are for random sampling only")
            _check(not ax.values, f"{field}: give values or low/high, not both")
            _check(elem == (), f"{field}: low/high need a scalar; {path!r} has shape {elem}")
            ok = _real(lo) and _real(hi) and math.isfinite(lo) and math.isfinite(hi) and lo <= hi
            _check(ok, f"{field}: need finite low ≤ high, got low={lo}, high={hi}")
            vals = [np.float64(lo), np.float64(hi)]
        else:
            _check(len(ax.values) >= 1, f"{field} is empty: give at least one value for {path!r}")
            vals = [np.asarray(v, float) for v in ax.values]
        for j, v in enumerate(vals):
            at = f"{field}[{j}]" if field.endswith("velocities") else f"{field}.values[{j}]"
            try:
                np.broadcast_to(v, elem)
            except ValueError:
                raise SpecError(f"{at}: shape {v.shape} does not fit {path!r} {elem}") from None
            if path == "velocity" or not self.allow_nonfinite:
                _check(np.all(np.isfinite(v)), f"{at}: {path} must be finite, got {v.tolist()}")
            if path in RANGES and np.all(np.isfinite(v)):
                lo, hi, unit = RANGES[path]
                ok = np.all((v >= lo) & (v <= hi))
                _check(ok, f"{at}: {path} must lie in [{lo}, {hi}] {unit}, got {v.tolist()}")

    # ------------------------------------------------------------------ flattening
    def plan(self) -> Plan:
        """Flatten to runs (grid / list / random) with per-run values; see :class:`Plan`.

        Built once per spec and kept (do not mutate it).
        """
        if "_plan" not in self.__dict__:
            object.__setattr__(self, "_plan", self._flatten())
        return self.__dict__["_plan"]

    def _flatten(self) -> Plan:
        axes, masks = self.all_axes(), self.mask_arrays()
        choices = [len(masks)] + [len(a.values) for a in axes]
        if self.sampling == "grid":
            n_cfg = math.prod(choices)
            pick = np.stack(np.unravel_index(np.arange(n_cfg), choices), axis=1)
        elif self.sampling == "list":
            n_cfg = max(choices)
            pick = np.stack([np.arange(n_cfg) % c for c in choices], axis=1)
        else:
            n_cfg = self.n_samples
            rng = np.random.default_rng(np.random.SeedSequence([self.seed, 2013]))
            pick = np.stack([rng.integers(0, max(c, 1), n_cfg) for c in choices], axis=1)
            draws = [rng.uniform(a.low, a.high, n_cfg) if a.low is not None else None for a in axes]
        cfg = np.repeat(np.arange(n_cfg), self.seeds)
        rep = np.tile(np.arange(self.seeds), n_cfg)
        pick = pick[cfg]
        table = {"run": np.arange(cfg.size), "config": cfg, "replicate": rep}
        table["seed"] = self.seed * 100000 + rep  # as sweep.grid
        base = self.base_params()
        velocity, values = np.full(cfg.size, float(base.velocity)), {}
        for k, ax in enumerate(axes):
            path, index = ax.split()
            elem = np.shape(get_path(base, path))[len(index) :]
            if ax.low is not None:
                per_run = draws[k][cfg][:, None]
                column = per_run[:, 0]
            else:
                choice = np.stack([np.broadcast_to(v, elem) for v in ax.values])
                per_run = choice[pick[:, k + 1]]
                column = per_run if elem == () else pick[:, k + 1]
            values[ax.path] = (path, index, per_run.reshape((cfg.size,) + elem).astype(np.float32))
            if path == "velocity":
                velocity = column
            else:
                table[ax.column] = column
        mask_arr = np.stack(masks)[pick[:, 0]]
        names = np.asarray([legs.mask_name(m) for m in masks], object)
        table |= {"velocity": velocity, "amputated": names[pick[:, 0]]}
        order = ["run", "velocity", "seed", "amputated", "config", "replicate"]
        df = pd.DataFrame(table)[order + [c for c in table if c not in order]]
        return Plan(table=df, values=values, masks=mask_arr.astype(np.float32))

    def chunk_leaves(self, plan: Plan, idx: np.ndarray, base: Params | None = None) -> dict:
        """The leaves that differ between runs, for runs ``idx``: dotted path → (len(idx), …)
        float32 (``leg_mask`` and every axis' leaf; the other leaves are the preset's)."""
        base = self.base_params() if base is None else base
        n, leaves = len(idx), {"leg_mask": plan.masks[idx]}
        for path, index, per_run in plan.values.values():
            if path not in leaves:
                leaf = get_path(base, path)
                leaves[path] = np.array(np.broadcast_to(leaf, (n,) + leaf.shape))
            leaves[path][(slice(None),) + index] = per_run[idx]
        return leaves

    def chunk_params(self, plan: Plan, idx: np.ndarray, base: Params | None = None) -> Params:
        """Host-side batched Params (numpy, leading axis ``len(idx)``) of runs ``idx``."""
        base = self.base_params() if base is None else base
        n = len(idx)
        batched = jax.tree_util.tree_map(lambda x: np.broadcast_to(x, (n,) + x.shape), base)
        for path, leaf in self.chunk_leaves(plan, idx, base).items():
            batched = set_path(batched, path, leaf)
        return batched


def _check(ok, message: str) -> None:
    if not ok:
        raise SpecError(message)


def _mask(m, field: str) -> np.ndarray:
    if isinstance(m, str):
        mask = np.ones(legs.N_LEGS)
        for leg in [] if m.strip().lower() in ("", "none", "intact") else m.split("+"):
            try:
                mask[legs.leg_index(leg)] = 0.0
            except ValueError as err:
                raise SpecError(f"{field}: {err}") from None
    else:
        mask = np.asarray(m, float)
        names = " ".join(legs.LEG_NAMES)
        _check(
            mask.shape == (6,),
            f"{field}: a mask must have shape (6,) (legs {names}; 1 "
            f"present, 0 amputated), got shape {mask.shape}",
        )
        _check(np.all((mask == 0) | (mask == 1)), f"{field}: values must be 0 or 1, got {m}")
    _check(mask.sum() >= 1, f"{field} removes 6 legs; at most 5 of the 6 legs may be removed")
    return mask


def _need(ok, field: str, rule: str, got) -> None:
    _check(ok, f"SweepSpec.{field} must {rule}, got {got!r}")


def _real(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


@functools.lru_cache(maxsize=8)
def _preset_numpy(name: str) -> Params:
    tree = presets.get_preset(name)
    return jax.tree_util.tree_map(lambda x: np.asarray(x, np.float32), tree)


def _axis(d) -> Axis:
    if not isinstance(d, dict):
        raise SpecError(f"an axis must be an Axis or a dict with 'path', got {d!r}")
    known = {f.name for f in dataclasses.fields(Axis)}
    if "path" not in d or set(d) - known:
        raise SpecError(f"axis {d!r}: needs 'path'; allowed keys are {sorted(known)}")
    return Axis(**{**d, "values": tuple(d.get("values", ()))})


def load_spec(path: str | Path) -> SweepSpec:
    """Read a JSON spec file (fields of :class:`SweepSpec`; axes as dicts)."""
    try:
        d = json.loads(Path(path).read_text())
    except json.JSONDecodeError as err:
        raise SpecError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(d, dict):
        raise SpecError(f"{path}: a spec file holds one JSON object")
    return SweepSpec.from_dict(d)
