"""A sweep's store ``OUT/dataset.zarr``: its template, resuming it, reading it back (DESIGN §8).

zarr format 2, readable with ``xarray.open_zarr``. :func:`create` writes the template first:
every variable with its units (``(run,)`` axes and summary metrics, the chosen records, the
``done`` flags) and the provenance attributes (``io.provenance``: versions, device, config, the
spec and its hash). The engine then writes each chunk's region and, last, its done flags (one
file per chunk, written atomically). :func:`open_existing` reopens a store to resume it and
refuses one made by another spec (other hash); a template interrupted before it was complete
is discarded. :func:`open_dataset` and :func:`write_summary` read a finished store back: the
lazy Dataset, and ``OUT/summary.csv`` (and ``summary.parquet`` when pyarrow is installed).
"""

from __future__ import annotations

import json
import math
import shutil
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr
import zarr

from walknet_jax import legs
from walknet_jax.analysis import gait, io
from walknet_jax.sweep import program as sweep_program
from walknet_jax.sweep import records as sweep_records
from walknet_jax.sweep import writer as sweep_writer
from walknet_jax.sweep.spec import SweepError, SweepSpec
from walknet_jax.sweep.writer import STORE


def summary_dtypes() -> dict:
    """Store dtype of every summary column (``gait_device.SUMMARY_COLUMNS`` order, then
    ``events_overflow``): floats float32 (the device's precision), counts int32, flags uint8,
    gait classes text."""
    from walknet_jax.analysis import gait_device

    probe = gait.summarize(np.zeros((4, 6)), 0.01, body_x=np.zeros(4), transient=0.0)
    probe[gait_device.OVERFLOW] = False
    kinds = {bool: "u1", int: "i4", float: "f4", str: "<U24"}
    return {k: np.dtype(kinds[type(v)]) for k, v in probe.items()}


def summary_columns(spec: SweepSpec) -> list[str]:
    """Columns of ``summary.csv``: run, preset, velocity, seed, amputated, the summary
    columns, the rest of the plan's run table, ``has_record``."""
    first = ["run", "preset", "velocity", "seed", "amputated"]
    cols = first + list(summary_dtypes()) + list(spec.plan().table.columns) + ["has_record"]
    return list(dict.fromkeys(cols))  # unique, in order


def create(path: Path, spec: SweepSpec, plan, chunk: int, n_dev: int) -> zarr.Group:
    """Write the template of a new store at ``path`` for ``plan`` (chunks of ``chunk`` runs on
    ``n_dev`` devices) and return it open for writing (its metadata consolidated last: a store
    without ``.zmetadata`` is incomplete)."""
    cfg, n = spec.config(), plan.n_runs
    n_t = cfg.n_steps // spec.record_stride
    dt = cfg.ctrl_dt * spec.record_stride
    has_record = spec.record_mask()
    stored = sweep_records.canonical(has_record)
    g = zarr.open_group(str(path), mode="w", zarr_format=2)

    def add(name, dims, shape, dtype, attrs, data=None, run_chunk=chunk):
        dtype = np.dtype(dtype)
        chunks = tuple(run_chunk if d == "run" else s for d, s in zip(dims, shape))
        fill = np.nan if dtype.kind == "f" else None
        a = g.create_array(name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill)
        a.attrs.update({"_ARRAY_DIMENSIONS": list(dims)} | attrs)
        if data is not None:
            a[...] = np.asarray(data, dtype)

    add("run", ("run",), (n,), "i8", {"long_name": "run index"}, np.arange(n))
    add("time", ("time",), (n_t,), "f8", {"units": "s"}, (np.arange(n_t) + 1) * dt)
    pose_t = (np.arange(n_t // spec.pose_stride) + 1) * dt * spec.pose_stride
    add("pose_time", ("pose_time",), pose_t.shape, "f8", {"units": "s"}, pose_t)
    add("leg", ("leg",), (6,), "<U2", {"long_name": "leg"}, list(legs.LEG_NAMES))
    for col in plan.table.columns.drop("run"):
        v = plan.table[col].to_numpy()
        v = v.astype("<U24") if v.dtype == object else v
        add(col, ("run",), (n,), v.dtype, {"units": spec.column_units().get(col, "1")}, v)
    add("leg_mask", ("run", "leg"), (n, 6), "u1", {"long_name": "leg present"}, plan.masks)
    long = "run keeps full records (swinging, foot_x, x, y, yaw); its summary row always"
    add("has_record", ("run",), (n,), "u1", {"long_name": long}, has_record)
    # Records: chunks of the sweep's chunk size where every run keeps them, else one run per
    # zarr chunk (only the kept runs are written; the others read as fill: NaN, swinging 0).
    record_chunk = chunk if stored == "all" else 1
    for name in sweep_program.RECORD_NAMES if stored != "none" else ():
        dims, units, long_name = io.RECORD_VARIABLES[name]
        dims = ("run",) + (dims if name == "swinging" else ("pose_time",) + dims[1:])
        shape = tuple({"run": n, "time": n_t, "pose_time": pose_t.size, "leg": 6}[d] for d in dims)
        dtype = "u1" if name == "swinging" else "f4"
        attrs = {"units": units, "long_name": long_name}
        add(name, dims, shape, dtype, attrs, run_chunk=record_chunk)
    add("start_phase", ("run", "leg"), (n, 6), "f4", {"long_name": "start posture, 0 AEP–1 PEP"})
    for col, dtype in summary_dtypes().items():
        units = io.SUMMARY_UNITS.get(col, "" if dtype.kind == "U" else "1")
        add(col, ("run",), (n,), dtype, {"units": units, "long_name": f"summary: {col}"})
    add("done", ("run",), (n,), "u1", {"long_name": "run finished and written"})
    g.attrs.update(
        io.provenance(
            cfg,
            preset=spec.preset,
            seed=spec.seed,
            sweep=spec.name,
            spec=spec.to_json(None),
            spec_hash=spec.hash,
            chunk_size=chunk,
            n_runs=n,
            n_devices=n_dev,
            transient_s=spec.transient,
            records=stored,
        )
    )
    zarr.consolidate_metadata(str(path))  # last: a store without .zmetadata is incomplete
    return zarr.open_group(str(path), mode="r+", zarr_format=2)


def open_existing(path: Path, spec: SweepSpec, overwrite: bool) -> zarr.Group | None:
    """The store at ``path`` open for resuming, or None where there is none (after
    ``overwrite``, or an incomplete template, it is removed). Temp files of a killed write are
    deleted.

    Raises:
        SweepError: the store was made by another spec.
    """
    parts = path.parent / sweep_writer.PARTS
    if path.exists() and (overwrite or not (path / ".zmetadata").exists()):
        shutil.rmtree(path)  # overwrite, or a template interrupted before it was complete
        shutil.rmtree(parts, ignore_errors=True)
        (path.parent / "summary.csv").unlink(missing_ok=True)
    if not path.exists():
        return None
    temps = [*path.rglob("*.partial"), *parts.glob(".*.tmp"), *path.parent.glob(".*.tmp")]
    for partial in temps:  # temp files of a write killed mid-way
        partial.unlink()
    g = zarr.open_group(str(path), mode="r+", zarr_format=2)
    old = g.attrs.get("spec_hash")
    if old != spec.hash:
        raise SweepError(
            f"{path} holds sweep {g.attrs.get('sweep')!r} with spec hash {old}; this spec has "
            f"hash {spec.hash}. Refusing to mix them: use another output directory or overwrite."
        )
    return g


def stored_chunk_size(group, path: Path, chunk_size: int | None, n_devices: int) -> int:
    """Chunk size of the existing store ``group`` at ``path``, with a warning for each way this
    call differs from the one that made it (chunk size, device count, code version)."""
    stored = int(group.attrs["chunk_size"])
    if chunk_size not in (None, stored):
        warnings.warn(f"{path} was made with chunk_size {stored}; using it", stacklevel=3)
    if int(group.attrs["n_devices"]) != n_devices:
        warnings.warn(
            f"{path} was started on {group.attrs['n_devices']} devices, now "
            f"{n_devices}: new chunks may differ from old ones in the last float bits",
            stacklevel=3,
        )
    if group.attrs.get("git_sha") != io.git_sha():
        warnings.warn(f"{path} was started by code {group.attrs.get('git_sha')}", stacklevel=3)
    return stored


def n_chunks_done(group, chunk_size: int) -> int:
    """Chunks whose runs are all done in ``group``."""
    done = np.asarray(group["done"][:], bool)
    return sum(bool(done[a : a + chunk_size].all()) for a in range(0, done.size, chunk_size))


def stored_spec_hash(out: str | Path) -> str | None:
    """Spec hash of the complete store in ``out`` (None where there is none)."""
    path = Path(out) / STORE
    if not (path / ".zmetadata").exists():
        return None
    return zarr.open_group(str(path), mode="r", zarr_format=2).attrs.get("spec_hash")


def open_dataset(out: str | Path) -> xr.Dataset:
    """The sweep's xarray Dataset (lazy) from ``out/dataset.zarr`` or a store path."""
    path = Path(out)
    return xr.open_zarr(path if path.suffix == ".zarr" else path / STORE, consolidated=True)


def write_summary(out: str | Path) -> pd.DataFrame | None:
    """``summary.csv`` (+ ``.parquet`` with pyarrow) from a complete store; None if unfinished.

    The CSV is the chunks' part files in order (written as each chunk was stored; a missing
    part, e.g. of a store from older code, is made from the store); the returned table is read
    from the store.
    """
    out = Path(out)
    ds = open_dataset(out)
    if not bool(ds["done"].all()):
        return None
    spec = SweepSpec.from_dict(json.loads(ds.attrs["spec"]))
    cols = [c for c in summary_columns(spec) if c in ds or c == "preset"]
    chunk = int(ds.attrs["chunk_size"])

    def frame(a: int, b: int) -> pd.DataFrame:
        df = ds[[c for c in cols if c != "preset"]].isel(run=slice(a, b)).to_dataframe()
        df = df.reset_index().assign(preset=ds.attrs["preset"])[cols]
        return df.astype({b: bool for b in sweep_writer.BOOLS})

    def make_part(c: int) -> None:
        sweep_writer.write_part(out, c, frame(c * chunk, (c + 1) * chunk))

    sweep_writer.assemble_summary(out, math.ceil(ds.sizes["run"] / chunk), cols, make_part)
    df = frame(0, ds.sizes["run"])
    try:
        df.to_parquet(out / "summary.parquet", index=False)
    except ImportError:
        pass  # pyarrow / fastparquet not installed: CSV only
    return df
