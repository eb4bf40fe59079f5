"""Sweep engine: a SweepSpec executed in chunks of one compiled, sharded program, into zarr.

DESIGN §8. The runs of a :class:`~walknet_jax.sweep_spec.SweepSpec` are cut into chunks of
``chunk_size`` runs (a multiple of the local device count; the last chunk is padded by repeating
its last run). Every chunk goes through the same jitted, vmapped rollout, its batch axis sharded
over all local devices (``jax.make_mesh`` + ``NamedSharding``): one compilation per sweep
(:func:`compile_count` counts traces). Run ``i`` uses ``fold_in(key(seed), i)`` for its start
posture, so its result does not depend on chunking or device count.

Storage (``OUT/dataset.zarr``, zarr format 2, readable with ``xarray.open_zarr``): a template
with every variable is written first, then each chunk's region, then its ``done`` flags (one
file per chunk, written atomically last). Re-running the same spec skips done chunks and yields
the identical dataset; a store made by a different spec (other hash) is refused. Per-run
summary metrics (DESIGN §6.1, ``gait.summarize`` on the host) are variables of the store and
``OUT/summary.csv`` (and ``summary.parquet`` when pyarrow is installed).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import shutil
import time
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import xarray as xr
import zarr
from tqdm.auto import tqdm

from walknet_jax import gait, host_devices, io, legs
from walknet_jax.rollout import simulate
from walknet_jax.sweep_spec import SweepSpec

STORE = "dataset.zarr"
#: Most runs per device in one chunk (CPU: larger batches do not run faster).
MAX_PER_DEVICE = {"cpu": 256, "gpu": 4096}
#: Rough per-run working memory of one body's scan state, bytes (memory-aware chunk size).
STATE_BYTES = {"kinematic": 64 * 1024, "mjx": 4 * 1024 * 1024}
_TRACES = [0]


class SweepError(RuntimeError):
    """The sweep cannot run as asked (store of another spec, bad chunk size, …)."""


def compile_count() -> int:
    """How many times the chunk program has been traced (= compiled) in this process."""
    return _TRACES[0]


@functools.partial(jax.jit, static_argnames=("cfg", "pose_stride", "random_start"))
def _program(params, run_index, seed, *, cfg, pose_stride, random_start):
    """One chunk: (B,) runs → what the analysis needs (B leading; T recorded samples)."""
    _TRACES[0] += 1  # Python side effect: runs only while tracing
    base = jax.random.key(seed)
    keys = jax.vmap(lambda i: jax.random.fold_in(base, i))(run_index)
    if random_start:  # as sweep.start_phases: 0 = AEP .. 1 = PEP, per run from its key
        params = params.replace(start_phase=jax.vmap(lambda k: jax.random.uniform(k, (6,)))(keys))
    rec = jax.vmap(lambda p, k: simulate(p, cfg, k)[1])(params, keys)
    sub = slice(pose_stride - 1, None, pose_stride)
    out = {k: getattr(rec, k)[:, sub] for k in ("foot_x", "x", "y", "yaw")}
    return out | {
        "swinging": (rec.swinging > 0.5).astype(jnp.uint8),  # NaN → 0 (stance)
        "body_x": rec.x,
        "stability_margin": rec.stability_margin,
        "start_phase": params.start_phase,
        "fell": jnp.any(rec.fell > 0.5, axis=1),
        "diverged": jnp.any(rec.diverged > 0.5, axis=1),
    }


def auto_chunk_size(spec: SweepSpec, n_runs: int, devices=None, memory_bytes=None) -> int:
    """Memory-aware chunk size: a multiple of the device count, ≤ needed for ``n_runs``.

    Per run: the full Record (48 float32 per sample, twice: device and host) plus the body's
    scan state; the budget is half the device memory (GPU) or a quarter of the host RAM.
    """
    devices = devices or jax.local_devices()
    n_dev, kind = len(devices), devices[0].platform
    n_rec = spec.config().n_steps // spec.record_stride
    per_run = 2 * 48 * 4 * n_rec + STATE_BYTES[spec.body]
    if memory_bytes is None:
        stats = devices[0].memory_stats() if kind != "cpu" else None
        if stats and "bytes_limit" in stats:
            memory_bytes = stats["bytes_limit"] // 2
        else:
            memory_bytes = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 4
    per_device = int(np.clip(memory_bytes // (per_run * n_dev), 1, MAX_PER_DEVICE.get(kind, 4096)))
    return min(per_device, math.ceil(n_runs / n_dev)) * n_dev


def iter_chunks(spec, plan, chunk_size, chunks, devices=None, order=None):
    """Yield ``(chunk index, global runs (b,), host outputs)`` for the chunks, in order.

    Chunk ``c`` holds the runs ``order[c·chunk_size : (c+1)·chunk_size]`` (``order`` default:
    all runs), padded to ``chunk_size``. The next chunk is dispatched before the current one is
    fetched, so device work and host work overlap.
    """
    devices = devices or jax.local_devices()
    if chunk_size < 1 or chunk_size % len(devices):
        raise SweepError(
            f"chunk_size must be a positive multiple of the {len(devices)} devices, got {chunk_size}"
        )
    batch, replicated = host_devices.mesh_sharding(devices)
    cfg, base = spec.config(), spec.base_params()
    order = np.arange(plan.n_runs) if order is None else np.asarray(order, int)
    static = {"cfg": cfg, "pose_stride": spec.pose_stride, "random_start": spec.random_start}
    seed = jax.device_put(np.uint32(spec.seed), replicated)

    def launch(c):
        runs = order[c * chunk_size : (c + 1) * chunk_size]
        idx = np.concatenate([runs, np.full(chunk_size - runs.size, runs[-1])])  # pad
        params = jax.device_put(spec.chunk_params(plan, idx, base), batch)
        index = jax.device_put(idx.astype(np.uint32), batch)
        return c, runs, _program(params, index, seed, **static)

    chunks = list(chunks)
    pending = launch(chunks[0]) if chunks else None
    for k in range(len(chunks)):
        c, runs, out = pending
        pending = launch(chunks[k + 1]) if k + 1 < len(chunks) else None
        host = jax.device_get(out)
        yield c, runs, {key: np.asarray(v)[: runs.size] for key, v in host.items()}


def run_in_memory(spec: SweepSpec, runs=None, chunk_size=None, devices=None) -> dict:
    """Execute (a subset of) a spec without storage; returns host arrays with a leading run axis.

    Args:
        spec: the sweep; runs: global run indices to execute (default all), any order.
        chunk_size: runs per compiled batch (default :func:`auto_chunk_size`).
        devices: devices to shard over (default all local devices).

    Returns:
        dict of arrays (len(runs), ...): ``swinging`` (T, 6) uint8, ``body_x`` and
        ``stability_margin`` (T,) m, ``foot_x`` (T_pose, 6) m, ``x, y`` (T_pose,) m, ``yaw``
        (T_pose,) rad, ``start_phase`` (6,), ``fell`` and ``diverged`` (bool).
    """
    plan = spec.plan()
    order = np.arange(plan.n_runs) if runs is None else np.asarray(runs, int)
    chunk = chunk_size or auto_chunk_size(spec, order.size, devices)
    chunks = range(math.ceil(order.size / chunk))
    parts = [out for _, _, out in iter_chunks(spec, plan, chunk, chunks, devices, order)]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


# ---------------------------------------------------------------------------------- storage
def summarize_chunk(spec: SweepSpec, masks: np.ndarray, out: dict) -> list[dict]:
    """DESIGN §6.1 summary per run of one chunk (host, ``gait.summarize``); NaN if diverged."""
    dt, rows = spec.config().ctrl_dt * spec.record_stride, []
    for i in range(out["swinging"].shape[0]):
        row = gait.summarize(
            out["swinging"][i],
            dt,
            leg_mask=masks[i],
            body_x=out["body_x"][i],
            stability_margin=out["stability_margin"][i],
            fell=out["fell"][i],
            diverged=out["diverged"][i],
            transient=spec.transient,
        )
        if row["diverged"]:
            row = {k: (np.nan if isinstance(v, float) else v) for k, v in row.items()}
            row |= {"n_steps": 0, "gait_class": "undefined", "gait_class_delay": "undefined"}
        rows.append(row)
    return rows


def _summary_dtypes(spec: SweepSpec) -> dict:
    n = spec.config().n_steps // spec.record_stride
    out = {"swinging": np.zeros((1, n, 6), np.uint8), "body_x": np.zeros((1, n))}
    out |= {"stability_margin": np.zeros((1, n)), "fell": [False], "diverged": [False]}
    row = summarize_chunk(spec, np.ones((1, 6)), out)[0]
    kinds = {bool: "u1", int: "i8", float: "f8", str: "<U24"}
    return {k: np.dtype(kinds[type(v)]) for k, v in row.items()}


def _create_store(path: Path, spec: SweepSpec, plan, chunk: int, n_dev: int) -> zarr.Group:
    cfg, n = spec.config(), plan.n_runs
    n_t = cfg.n_steps // spec.record_stride
    dt = cfg.ctrl_dt * spec.record_stride
    g = zarr.open_group(str(path), mode="w", zarr_format=2)

    def add(name, dims, shape, dtype, attrs, data=None):
        dtype = np.dtype(dtype)
        chunks = tuple(chunk if d == "run" else s for d, s in zip(dims, shape))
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
    for name in ("swinging", "foot_x", "x", "y", "yaw"):
        dims, units, long_name = io.RECORD_VARIABLES[name]
        dims = ("run",) + (dims if name == "swinging" else ("pose_time",) + dims[1:])
        shape = tuple({"run": n, "time": n_t, "pose_time": pose_t.size, "leg": 6}[d] for d in dims)
        dtype = "u1" if name == "swinging" else "f4"
        add(name, dims, shape, dtype, {"units": units, "long_name": long_name})
    add("start_phase", ("run", "leg"), (n, 6), "f4", {"long_name": "start posture, 0 AEP–1 PEP"})
    for col, dtype in _summary_dtypes(spec).items():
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
        )
    )
    zarr.consolidate_metadata(str(path))  # last: a store without .zmetadata is incomplete
    return zarr.open_group(str(path), mode="r+", zarr_format=2)


def _open_store(path: Path, spec: SweepSpec, overwrite: bool) -> zarr.Group | None:
    if path.exists() and (overwrite or not (path / ".zmetadata").exists()):
        shutil.rmtree(path)  # overwrite, or a template interrupted before it was complete
    if not path.exists():
        return None
    for partial in path.rglob("*.partial"):  # temp files of a write killed mid-way
        partial.unlink()
    g = zarr.open_group(str(path), mode="r+", zarr_format=2)
    old = g.attrs.get("spec_hash")
    if old != spec.hash:
        raise SweepError(
            f"{path} holds sweep {g.attrs.get('sweep')!r} with spec hash {old}; this spec has "
            f"hash {spec.hash}. Refusing to mix them: use another output directory or overwrite."
        )
    return g


@dataclasses.dataclass
class SweepResult:
    """What :func:`run_spec` did.

    Attributes:
        path: the zarr store; summary: one row per run (DESIGN §6.1 columns first).
        n_runs, chunk_size, n_chunks: the sweep's size; chunks_run, chunks_skipped: this call.
        wall_s: wall time of this call, s; runs_per_s: runs executed per second of it.
        compiles: traces of the chunk program during this call (1 for a fresh process).
    """

    path: Path
    summary: pd.DataFrame | None
    n_runs: int
    chunk_size: int
    n_chunks: int
    chunks_run: int
    chunks_skipped: int
    wall_s: float
    runs_per_s: float
    compiles: int


def run_spec(
    spec: SweepSpec,
    out: str | Path,
    *,
    chunk_size: int | None = None,
    progress: bool = True,
    overwrite: bool = False,
    on_chunk=None,
    devices=None,
) -> SweepResult:
    """Execute ``spec`` into ``out/dataset.zarr`` (+ ``summary.csv``, ``spec.json``), resumably.

    Args:
        spec: a validated sweep spec.
        out: output directory.
        chunk_size: runs per compiled batch, a multiple of the device count (default
            :func:`auto_chunk_size`); an existing store keeps the chunk size it was made with.
        progress: show a tqdm bar (runs, runs/s, ETA); overwrite: discard an existing store.
        on_chunk: optional callback ``f(chunk_index, chunks_done, n_chunks)`` after each chunk.
        devices: devices to shard over (default all local devices).

    Raises:
        SweepError: the store was made by another spec, or the chunk size does not fit.
    """
    if chunk_size is not None and not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise SweepError(
            f"chunk_size must be an integer ≥ 1 (or None: automatic), got {chunk_size!r}"
        )
    start, traces0 = time.perf_counter(), compile_count()
    devices = devices or jax.local_devices()
    out, plan = Path(out), spec.plan()
    path, n = out / STORE, plan.n_runs
    group = _open_store(path, spec, overwrite)
    if group is not None:
        stored = int(group.attrs["chunk_size"])
        if chunk_size not in (None, stored):
            warnings.warn(f"{path} was made with chunk_size {stored}; using it", stacklevel=2)
        if int(group.attrs["n_devices"]) != len(devices):
            warnings.warn(
                f"{path} was started on {group.attrs['n_devices']} devices, now "
                f"{len(devices)}: new chunks may differ from old ones in the last float bits",
                stacklevel=2,
            )
        if group.attrs.get("git_sha") != io.git_sha():
            warnings.warn(f"{path} was started by code {group.attrs.get('git_sha')}", stacklevel=2)
        chunk_size = stored
    chunk_size = chunk_size or auto_chunk_size(spec, n, devices)
    if chunk_size % len(devices):
        raise SweepError(f"chunk_size {chunk_size} is no multiple of the {len(devices)} devices")
    n_chunks = math.ceil(n / chunk_size)
    if group is None:
        out.mkdir(parents=True, exist_ok=True)
        group = _create_store(path, spec, plan, chunk_size, len(devices))
    (out / "spec.json").write_text(spec.to_json() + "\n")
    done = np.asarray(group["done"][:], bool)
    todo = [c for c in range(n_chunks) if not done[c * chunk_size : (c + 1) * chunk_size].all()]
    n_todo = sum(min(chunk_size, n - c * chunk_size) for c in todo)
    bar = tqdm(total=n, initial=n - n_todo, unit="run", desc=spec.name, disable=not progress)
    for k, (c, runs, res) in enumerate(iter_chunks(spec, plan, chunk_size, todo, devices)):
        a, b = runs[0], runs[-1] + 1
        rows = pd.DataFrame(summarize_chunk(spec, plan.masks[a:b], res))
        for name in ("swinging", "foot_x", "x", "y", "yaw", "start_phase"):
            group[name][a:b] = res[name]
        for col in rows.columns:
            group[col][a:b] = rows[col].to_numpy().astype(group[col].dtype)
        group["done"][a:b] = 1  # last: the chunk counts only once all of it is on disk
        bar.update(b - a)
        bar.set_postfix(chunk=f"{k + 1}/{len(todo)}")
        if on_chunk is not None:
            on_chunk(c, n_chunks - len(todo) + k + 1, n_chunks)
    bar.close()
    summary = write_summary(out)
    wall = time.perf_counter() - start
    return SweepResult(
        path=path,
        summary=summary,
        n_runs=n,
        chunk_size=chunk_size,
        n_chunks=n_chunks,
        chunks_run=len(todo),
        chunks_skipped=n_chunks - len(todo),
        wall_s=wall,
        runs_per_s=n_todo / wall if wall > 0 else float("nan"),
        compiles=compile_count() - traces0,
    )


def open_dataset(out: str | Path) -> xr.Dataset:
    """The sweep's xarray Dataset (lazy) from ``out/dataset.zarr`` or a store path."""
    path = Path(out)
    return xr.open_zarr(path if path.suffix == ".zarr" else path / STORE, consolidated=True)


def write_summary(out: str | Path) -> pd.DataFrame | None:
    """``summary.csv`` (+ ``.parquet`` with pyarrow) from a complete store; None if unfinished."""
    ds = open_dataset(out)
    if not bool(ds["done"].all()):
        return None
    spec = SweepSpec.from_dict(json.loads(ds.attrs["spec"]))
    first = ["run", "preset", "velocity", "seed", "amputated"]
    cols = first + list(_summary_dtypes(spec)) + list(spec.plan().table.columns)
    cols = list(dict.fromkeys(c for c in cols if c in ds or c in first))  # unique, in order
    df = ds[cols[:1] + cols[2:]].to_dataframe().reset_index()
    df = df.astype({"fell": bool, "diverged": bool}).assign(preset=ds.attrs["preset"])[cols]
    df.to_csv(Path(out) / "summary.csv", index=False)
    try:
        df.to_parquet(Path(out) / "summary.parquet", index=False)
    except ImportError:
        pass  # pyarrow / fastparquet not installed: CSV only
    return df
