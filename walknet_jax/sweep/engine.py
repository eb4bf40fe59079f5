"""Sweep engine: a SweepSpec executed in chunks of compiled, sharded programs, into zarr.

DESIGN §8–9. The runs of a :class:`~walknet_jax.sweep.spec.SweepSpec` are cut into chunks of
``chunk_size`` runs (a multiple of the local device count; the last chunk is padded by
repeating its last run). Every chunk goes through the same two jitted programs
(``sweep.program``: the vmapped closed loops, then the gait analysis of every run, both on the
device), their batch axis sharded over all local devices (``jax.make_mesh`` +
``NamedSharding``): one compilation per sweep (:func:`compile_count` counts them). Run ``i``
uses ``fold_in(key(seed), i)`` for its start posture, so its result does not depend on chunking
or device count.

Pipeline (:func:`run_chunks`): :func:`prepare` compiles while the store's template is written;
:func:`launch` dispatches chunk k + 1 before :func:`fetch` waits for chunk k, and a background
writer (``sweep.writer``) writes chunk k − 1 and then its done flags, so neither the host's
copies nor the zarr writes hold up the device. Only the summary rows and the chosen records
(``SweepSpec.records``, ``sweep.records``) leave the device.

Storage (``sweep.store``: ``OUT/dataset.zarr``, zarr format 2, ``xarray.open_zarr``): a template
with every variable is written first, then each chunk's region, then its ``done`` flags (one
file per chunk, written atomically last). Re-running the same spec skips done chunks and yields
the identical dataset; a store made by a different spec (other hash) is refused. Per-run
summary metrics (DESIGN §6.1) are (run,) variables of the store and ``OUT/summary.csv`` (and
``summary.parquet`` when pyarrow is installed); ``has_record`` says which runs have records.

Under N processes (``jax.distributed``; ``sweep.processes``, ``docs/multiprocess.md``) every
process runs its share of the chunks on its local devices into the same store; the store does
not depend on the process count, and a resume may use any count.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import os
import time
from pathlib import Path

import jax
import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from walknet_jax import host_devices
from walknet_jax.struct import set_path
from walknet_jax.sweep import processes as sweep_processes
from walknet_jax.sweep import program as sweep_program
from walknet_jax.sweep import records as sweep_records
from walknet_jax.sweep import store as sweep_store
from walknet_jax.sweep import writer as sweep_writer
from walknet_jax.sweep.spec import SweepError, SweepSpec
from walknet_jax.sweep.writer import STORE, ChunkResult

#: One background thread: a sweep's compilation runs while its store is created.
_BACKGROUND = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="sweep-prepare")

#: Most runs per device in one chunk (CPU: ~2,048 per device is the fastest batch; GPU: the
#: kinematic and MJX closed loops still gain up to 65,536, ``results/benchmarks.md``).
MAX_PER_DEVICE = {"cpu": 1024, "gpu": 65536}
#: Per-run working memory of one body's scan state, bytes (memory-aware chunk size): about 5×
#: the closed loops' device peak per configuration at 65,536 (17 KB kinematic, 50 KB MJX).
STATE_BYTES = {"kinematic": 64 * 1024, "mjx": 256 * 1024}
#: Device bytes per record sample and run: the simulation's outputs and the gait analysis'
#: scratch, twice what XLA reported for 3,000 samples on the CPU (17 + 35 B, 2026-12-20).
SAMPLE_BYTES = 104


def compile_count() -> int:
    """How many times the chunk program has been traced (= compiled) in this process."""
    return sweep_program.trace_count()


def auto_chunk_size(spec: SweepSpec, n_runs: int, devices=None, memory_bytes=None) -> int:
    """Memory-aware chunk size: a multiple of the device count, ≤ needed for ``n_runs``.

    Per run: the sampled record and the analysis' scratch on the device
    (:data:`SAMPLE_BYTES` per sample) plus the body's scan state; the budget is half the
    device memory (GPU) or a quarter of the host RAM. The chunks are balanced: the fewest
    chunks of at most that size, all of one size.
    """
    devices = devices or jax.local_devices()
    n_dev, kind = len(devices), devices[0].platform
    per_run = SAMPLE_BYTES * (spec.config().n_steps // spec.record_stride) + STATE_BYTES[spec.body]
    if memory_bytes is None:
        stats = devices[0].memory_stats() if kind != "cpu" else None
        if stats and "bytes_limit" in stats:
            memory_bytes = stats["bytes_limit"] // 2
        else:
            memory_bytes = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 4
    per_device = int(np.clip(memory_bytes // (per_run * n_dev), 1, MAX_PER_DEVICE.get(kind, 4096)))
    n_chunks = math.ceil(n_runs / (per_device * n_dev))
    return math.ceil(math.ceil(n_runs / n_chunks) / n_dev) * n_dev


# ------------------------------------------------------------------------ the chunk pipeline
@dataclasses.dataclass
class Runner:
    """What every chunk of one sweep shares on the device (built once by :func:`prepare`).

    Attributes:
        spec, plan: the sweep; order: (n,) runs in execution order; chunk_size: runs per chunk.
        layout: the chunk program's static settings; batch, replicated: shardings.
        base: the preset's Params broadcast to the chunk, on the devices (the leaves that vary
            between runs are replaced per chunk); seed: () uint32 on the devices.
        has_record: (n_runs,) bool, runs that keep records; lanes: record lanes per chunk (R).
        compile_s: seconds spent tracing and compiling the chunk programs (0: cached).
        programs: the compiled ``(simulate, analyse)`` pair (``sweep.program.compile_chunk``).
        timeline: chunk → [dispatch began, dispatch returned, fetch returned], s of
            ``time.perf_counter()`` (for one chunk, the last two bracket its device time).
    """

    spec: SweepSpec
    plan: object
    order: np.ndarray
    chunk_size: int
    layout: sweep_program.Layout
    batch: object
    replicated: object
    base: object
    seed: object
    has_record: np.ndarray
    lanes: int
    compile_s: float = 0.0
    timeline: dict = dataclasses.field(default_factory=dict)
    programs: tuple = ()


def prepare(spec, plan, chunk_size, devices=None, order=None, records="store") -> Runner:
    """Validate the chunking and put what all chunks share on the devices.

    Args:
        records: ``'store'`` (the spec's records choice: ``all``, ``none`` or a subset) or
            ``'full'`` (every lane's whole record, for :func:`run_in_memory`).
    """
    devices = devices or jax.local_devices()
    if chunk_size < 1 or chunk_size % len(devices):
        raise SweepError(
            f"chunk_size must be a positive multiple of the {len(devices)} devices, got {chunk_size}"
        )
    batch, replicated = host_devices.mesh_sharding(devices)
    order = np.arange(plan.n_runs) if order is None else np.asarray(order, int)
    has_record = spec.record_mask() if records == "store" else np.ones(plan.n_runs, bool)
    per_chunk = np.add.reduceat(has_record[order], np.arange(0, order.size, chunk_size))
    mode = {"all": "all", "none": "none"}.get(sweep_records.canonical(has_record), "subset")
    layout = sweep_program.Layout(
        cfg=sweep_program.sweep_config(spec, plan),
        pose_stride=spec.pose_stride,
        random_start=spec.random_start,
        dt=spec.config().ctrl_dt * spec.record_stride,
        transient=float(spec.transient),
        records="full" if records == "full" else mode,
        batch=batch,
    )
    base = jax.tree_util.tree_map(
        lambda x: jax.device_put(np.broadcast_to(x, (chunk_size,) + x.shape), batch),
        spec.base_params(),
    )
    seed = jax.device_put(np.uint32(spec.seed), replicated)
    lanes = int(per_chunk.max()) if mode == "subset" else 1
    r = Runner(spec, plan, order, chunk_size, layout, batch, replicated, base, seed,
               has_record, lanes)  # fmt: skip
    first = _arguments(r, 0)[0]
    r.programs, r.compile_s = sweep_program.compile_chunk(layout, *first)
    return r


def _arguments(r: Runner, c: int):
    """``((params, run_index, record_lanes, seed), runs, lanes)`` of chunk ``c`` on the
    devices; the runs are padded to ``chunk_size`` by repeating the last one."""
    runs = r.order[c * r.chunk_size : (c + 1) * r.chunk_size]
    idx = np.concatenate([runs, np.full(r.chunk_size - runs.size, runs[-1])])
    params = r.base
    leaves = r.spec.chunk_leaves(r.plan, idx, r.spec.base_params())
    for path, leaf in jax.device_put(leaves, r.batch).items():
        params = set_path(params, path, leaf)
    lanes = np.flatnonzero(r.has_record[runs])
    padded = np.zeros(r.lanes, np.int32)  # (R,) lanes whose records return ('subset')
    if r.layout.records == "subset":
        padded[: lanes.size] = lanes
    index = jax.device_put(idx.astype(np.uint32), r.batch)
    return (params, index, jax.device_put(padded, r.replicated), r.seed), runs, lanes


def launch(r: Runner, c: int):
    """Dispatch chunk ``c`` (asynchronous); returns ``(c, runs, record runs, device output)``."""
    start = time.perf_counter()
    (params, index, lanes_dev, seed), runs, lanes = _arguments(r, c)
    simulate, analyse = r.programs
    out = analyse(simulate(params, index, seed), lanes_dev)
    r.timeline[c] = [start, time.perf_counter()]
    return c, runs, runs[lanes], out


def fetch(r: Runner, launched) -> ChunkResult:
    """Wait for a launched chunk and bring its rows (and records) to the host, padding cut."""
    c, runs, record_runs, out = launched
    host = jax.device_get(out)  # the only device → host copy of the chunk
    r.timeline[c].append(time.perf_counter())
    b, k = runs.size, record_runs.size
    from walknet_jax.analysis import gait_device

    columns = (*gait_device.SUMMARY_COLUMNS, gait_device.OVERFLOW)
    summary = {name: np.asarray(host[name])[:b] for name in columns}
    names = set(host) - set(summary) - {"start_phase"}
    if r.layout.records == "full":
        names |= {"fell", "diverged"}
    width = b if r.layout.records in ("all", "full") else k
    records = {name: np.asarray(host[name])[:width] for name in sorted(names)}
    return ChunkResult(c, runs, summary, np.asarray(host["start_phase"])[:b], record_runs, records)


def iter_chunks(spec, plan, chunk_size, chunks, devices=None, order=None, records="store"):
    """Yield the :class:`ChunkResult` of each of ``chunks``, in order.

    Chunk ``c`` holds the runs ``order[c·chunk_size : (c+1)·chunk_size]`` (``order`` default:
    all runs). The next chunk is dispatched before the current one is fetched, so the device
    never waits for the host.
    """
    r = prepare(spec, plan, chunk_size, devices, order, records)
    yield from pipeline(r, chunks)


def pipeline(r: Runner, chunks):
    """:func:`launch` chunk k + 1, then :func:`fetch` chunk k, for each of ``chunks``."""
    chunks = list(chunks)
    pending = launch(r, chunks[0]) if chunks else None
    for k in range(len(chunks)):
        current = pending
        pending = launch(r, chunks[k + 1]) if k + 1 < len(chunks) else None
        yield fetch(r, current)


def run_in_memory(spec: SweepSpec, runs=None, chunk_size=None, devices=None) -> dict:
    """Execute (a subset of) a spec without storage; returns host arrays with a leading run axis.

    Args:
        spec: the sweep; runs: global run indices to execute (default all), any order.
        chunk_size: runs per compiled batch (default :func:`auto_chunk_size`).
        devices: devices to shard over (default all local devices).

    Returns:
        dict of arrays (len(runs), ...): ``swinging`` (T, 6) uint8, ``body_x`` and
        ``stability_margin`` (T,) m, ``foot_x`` (T_pose, 6) m, ``x, y`` (T_pose,) m, ``yaw``
        (T_pose,) rad, ``start_phase`` (6,), ``fell`` and ``diverged`` (bool); and
        ``summary``, the runs' summary rows (DataFrame, DESIGN §6.1 columns).
    """
    from walknet_jax.analysis import gait_device

    plan = spec.plan()
    order = np.arange(plan.n_runs) if runs is None else np.asarray(runs, int)
    chunk = chunk_size or auto_chunk_size(spec, order.size, devices)
    chunks = range(math.ceil(order.size / chunk))
    parts = list(iter_chunks(spec, plan, chunk, chunks, devices, order, records="full"))
    out = {k: np.concatenate([p.records[k] for p in parts]) for k in parts[0].records}
    out["start_phase"] = np.concatenate([p.start_phase for p in parts])
    rows = {k: np.concatenate([p.summary[k] for p in parts]) for k in parts[0].summary}
    return out | {"summary": gait_device.to_frame(rows)}


@dataclasses.dataclass
class SweepResult:
    """What :func:`run_spec` did.

    Attributes:
        path: the zarr store; summary: one row per run (DESIGN §6.1 columns first; None on
            processes other than 0 of a multi-process sweep).
        n_runs, chunk_size, n_chunks: the sweep's size; chunks_run, chunks_skipped: this call
            (all processes together).
        wall_s: wall time of this call, s; runs_per_s: runs executed per second of it.
        compiles: traces of the chunk program during this call (1 for a fresh process).
        compile_s: seconds of that tracing and compiling (part of ``wall_s``).
        records: which runs kept full records (``sweep.records.canonical``).
        env_steps_per_s: control steps of one hexapod executed per second of ``wall_s``.
        timeline: per chunk run, s since the call began: [its dispatch began, returned, its
            fetch returned].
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
    compile_s: float = 0.0
    records: str = "all"
    env_steps_per_s: float = float("nan")
    timeline: dict = dataclasses.field(default_factory=dict)


def _todo(group, chunk_size: int, n: int) -> tuple[list[int], int]:
    """(this process's chunks not yet done, the runs in them) of a store of ``n`` runs."""
    done = np.asarray(group["done"][:], bool)
    n_chunks = math.ceil(n / chunk_size)
    todo = [c for c in range(n_chunks) if not done[c * chunk_size : (c + 1) * chunk_size].all()]
    todo = sweep_processes.share(todo, chunk_size, n)  # processes: this process's chunks
    return todo, sum(min(chunk_size, n - c * chunk_size) for c in todo)


def _result(spec, path, group, summary, sizes, todo, runner, clock) -> SweepResult:
    """``SweepResult`` of a finished ``run_spec``: ``sizes`` = (runs, chunk size, chunks),
    ``todo`` = (chunks run, runs in them), ``clock`` = (start time, traces at the start)."""
    (n, chunk_size, n_chunks), (todo, n_todo), (start, traces0) = sizes, todo, clock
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
        compile_s=runner.compile_s if runner else 0.0,
        records=group.attrs.get("records", "all"),
        env_steps_per_s=n_todo * spec.config().n_steps / wall if wall > 0 else float("nan"),
        timeline={
            c: [t - start for t in ts] for c, ts in (runner.timeline if runner else {}).items()
        },
    )


@sweep_processes.coordinated  # processes: agree, lease, process 0 prepares the store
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
        on_chunk: optional callback ``f(chunk_index, chunks_done, n_chunks)`` after each chunk
            is on disk (called from the writer thread).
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
    group = sweep_store.open_existing(path, spec, overwrite)
    if group is not None:
        chunk_size = sweep_store.stored_chunk_size(group, path, chunk_size, len(devices))
    per_process = math.ceil(n / sweep_processes.current().count)  # processes: each gets chunks
    chunk_size = chunk_size or auto_chunk_size(spec, per_process, devices)
    if chunk_size % len(devices):
        raise SweepError(f"chunk_size {chunk_size} is no multiple of the {len(devices)} devices")
    n_chunks = math.ceil(n / chunk_size)
    # Compile (and place the batch on the devices) while the store's template is written.
    busy = group is None or not np.asarray(group["done"][:], bool).all()
    preparing = _BACKGROUND.submit(prepare, spec, plan, chunk_size, devices) if busy else None
    if group is None:
        out.mkdir(parents=True, exist_ok=True)
        group = sweep_store.create(path, spec, plan, chunk_size, len(devices))
    (out / "spec.json").write_text(spec.to_json() + "\n")
    todo, n_todo = _todo(group, chunk_size, n)
    bar = tqdm(
        total=n, initial=n - n_todo, unit="run", unit_scale=n >= 10_000, desc=spec.name,
        disable=not progress, smoothing=0.1,
    )  # fmt: skip
    runner = preparing.result() if preparing else None
    run_chunks(runner, group, out, todo, bar, on_chunk)
    bar.close()
    summary = sweep_processes.finish(
        out, sweep_store.write_summary
    )  # processes: all done, then process 0
    return _result(spec, path, group, summary, (n, chunk_size, n_chunks), (todo, n_todo),
                   runner, (start, traces0))  # fmt: skip


def run_chunks(runner: Runner, group, out, todo, bar, on_chunk=None) -> None:
    """Simulate, fetch and write the chunks ``todo`` of ``runner``'s sweep into ``group``.

    The device runs chunk k + 1 while the host fetches chunk k and a background
    :class:`~walknet_jax.sweep.writer.ChunkWriter` writes chunk k − 1 (then its done flags).
    """
    if not todo:
        return
    from walknet_jax.analysis import gait_device

    spec, plan, chunk_size = runner.spec, runner.plan, runner.chunk_size
    columns, dtypes = sweep_store.summary_columns(spec), sweep_store.summary_dtypes()
    table = plan.table.assign(preset=spec.preset, has_record=runner.has_record)
    all_records = runner.layout.records == "all"
    n_chunks, written = (
        math.ceil(plan.n_runs / chunk_size),
        [sweep_store.n_chunks_done(group, chunk_size)],
    )

    parts = sweep_writer.PartWriter(out)

    def write(res: ChunkResult):
        frame = sweep_writer.summary_frame(res, table, columns, dtypes, gait_device.GAIT_CLASSES)
        sweep_writer.write_chunk(group, res, frame, all_records)
        return parts.submit(res.chunk, frame)

    def finish(res: ChunkResult) -> None:  # after all of the chunk is on disk
        sweep_writer.mark_done(group, res)
        written[0] += 1
        bar.update(res.runs.size)
        if on_chunk is not None:
            on_chunk(res.chunk, written[0], n_chunks)

    writer = sweep_writer.ChunkWriter(write, finish)
    try:
        for res in pipeline(runner, todo):
            writer.put(res)
    finally:
        try:
            writer.close()
        finally:
            parts.close()
