"""Writing a sweep's chunks into its store, off the critical path (DESIGN §8).

A fetched chunk (:class:`ChunkResult`) is written by :func:`write_chunk` — its records, start
postures and summary rows into the zarr regions of its runs, and its rows of ``summary.csv``
as a part file ``summary.parts/NNNNNN.csv`` (written to a temporary name and renamed) — and
only then marked done by :func:`mark_done`. :class:`ChunkWriter` does both in one background
thread with a bounded queue, chunk after chunk in the order they were queued (large parts are
formatted in worker processes, :class:`PartWriter`), so the device simulates the next chunks
while the host writes, and a kill at any moment leaves every chunk either done and complete or
not done (then re-run on resume).
"""

from __future__ import annotations

import collections
import dataclasses
import multiprocessing
import os
import queue
import threading
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

#: Name of the sweep's zarr store in its output directory.
STORE = "dataset.zarr"

PARTS = "summary.parts"
#: Chunks of at least this many runs have their summary.csv part written in worker processes.
POOL_ROWS = 16384


@dataclasses.dataclass
class ChunkResult:
    """One chunk on the host.

    Attributes:
        chunk: chunk index; runs: (b,) global run indices (contiguous, padding removed).
        summary: column → (b,) summary values (device dtypes; gait classes as int codes).
        start_phase: (b, 6) start postures, 0 AEP–1 PEP.
        record_runs: (k,) runs of this chunk with records; records: name → (k, …) arrays.
    """

    chunk: int
    runs: np.ndarray
    summary: dict
    start_phase: np.ndarray
    record_runs: np.ndarray
    records: dict


def summary_frame(res: ChunkResult, table: pd.DataFrame, columns: list, dtypes: dict, labels):
    """The chunk's rows of ``summary.csv`` (store dtypes, ``columns`` order).

    Args:
        res: the chunk.
        table: the plan's run table (``run`` ordered, with ``preset`` and ``has_record``).
        columns: the CSV columns.
        dtypes: store dtype of every summary column.
        labels: gait-class labels of the int codes.
    """
    rows = table.iloc[res.runs[0] : res.runs[-1] + 1]
    data = {}
    for col in columns:
        if col in dtypes:
            v = np.asarray(res.summary[col])
            v = np.asarray(labels)[v] if dtypes[col].kind == "U" else v
            data[col] = v.astype(dtypes[col])
        elif col in rows:
            data[col] = rows[col].to_numpy()
    return pd.DataFrame(data)


BOOLS = ("fell", "diverged", "has_record", "events_overflow")  # written as True / False


def write_part(out: Path, chunk: int, frame: pd.DataFrame) -> None:
    """``summary.parts/<chunk>.csv`` (no header), atomically (temporary file + rename)."""
    parts = Path(out) / PARTS
    parts.mkdir(exist_ok=True)
    frame = frame.astype({b: bool for b in BOOLS if b in frame})
    tmp = parts / f".{chunk:06d}.csv.tmp"
    frame.to_csv(tmp, header=False, index=False)
    os.replace(tmp, parts / f"{chunk:06d}.csv")


def write_chunk(group, res: ChunkResult, frame: pd.DataFrame, all_records: bool) -> None:
    """Records, start postures and summary columns of one chunk into the store (not ``done``)."""
    a, b = int(res.runs[0]), int(res.runs[-1]) + 1
    for name, values in res.records.items():
        if all_records:
            group[name][a:b] = values
        elif res.record_runs.size:
            sel = (res.record_runs,) + (slice(None),) * (values.ndim - 1)
            group[name].set_orthogonal_selection(sel, values)
    group["start_phase"][a:b] = res.start_phase
    for col in frame.columns:
        if col in res.summary:
            group[col][a:b] = frame[col].to_numpy()


class PartWriter:
    """Writes ``summary.csv`` parts: inline for small chunks, in worker processes (spawned, no
    JAX) for chunks of ≥ :data:`POOL_ROWS` rows, whose CSV formatting would otherwise take
    about as long as the device takes to simulate them."""

    def __init__(self, out: Path, workers: int | None = None):
        self.out = Path(out)
        self.workers = workers or max(1, min(4, (os.cpu_count() or 2) // 2))
        self._pool = None

    def submit(self, chunk: int, frame: pd.DataFrame):
        """Start writing the part of ``chunk``; returns a future, or None when already written."""
        if len(frame) < POOL_ROWS or self.workers < 2:
            write_part(self.out, chunk, frame)
            return None
        if self._pool is None:
            context = multiprocessing.get_context("spawn")  # the parent runs JAX threads
            self._pool = ProcessPoolExecutor(self.workers, mp_context=context)
        return self._pool.submit(write_part, self.out, chunk, frame)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)


def mark_done(group, res: ChunkResult) -> None:
    """Set the chunk's ``done`` flags: last, once all of it is on disk."""
    group["done"][int(res.runs[0]) : int(res.runs[-1]) + 1] = 1


def assemble_summary(out: Path, n_chunks: int, header: list, make_part) -> Path:
    """``summary.csv`` = header + the parts in chunk order (``make_part(c)`` writes a missing one).

    Written to a temporary name and renamed, so a reader never sees half a table.
    """
    out = Path(out)
    parts = out / PARTS
    tmp = out / ".summary.csv.tmp"
    with tmp.open("w") as f:
        f.write(",".join(header) + "\n")
        for c in range(n_chunks):
            part = parts / f"{c:06d}.csv"
            if not part.exists():
                make_part(c)
            f.write(part.read_text())
    os.replace(tmp, out / "summary.csv")
    return out / "summary.csv"


class ChunkWriter:
    """Runs ``write(item)`` and then ``finish(item)`` for queued items in one background thread.

    ``write`` may return a future (work still under way elsewhere); ``finish`` waits for it, so
    each item is finished — e.g. marked done — only after all of its writing, and items are
    finished in the order they were queued, with at most ``max_inflight`` futures open.
    ``put`` blocks while ``max_pending`` items wait (host memory stays bounded); an error in
    the thread is raised by the next ``put`` or by ``close``, and later items are dropped.
    """

    def __init__(self, write, finish, max_pending: int = 2, max_inflight: int = 4):
        self._write, self._finish, self._max_inflight = write, finish, max_inflight
        self._queue: queue.Queue = queue.Queue(maxsize=max_pending)
        self._open: collections.deque = collections.deque()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name="sweep-writer", daemon=True)
        self._thread.start()

    def _settle(self, all_open: bool) -> None:
        """Finish open items in order: those whose writing is over (all of them if asked)."""
        while self._open:
            item, future = self._open[0]
            busy = future is not None and not future.done()
            if busy and not all_open and len(self._open) <= self._max_inflight:
                return
            if future is not None:
                future.result()  # waits; re-raises the worker's error
            self._open.popleft()
            self._finish(item)

    def _loop(self) -> None:
        while (item := self._queue.get()) is not None:
            if self.error is None:
                try:
                    self._open.append((item, self._write(item)))
                    self._settle(all_open=False)
                except BaseException as err:  # noqa: BLE001 - re-raised in the caller's thread
                    self.error = err
        if self.error is None:
            try:
                self._settle(all_open=True)
            except BaseException as err:  # noqa: BLE001
                self.error = err

    def _raise(self) -> None:
        if self.error is not None:
            raise self.error

    def put(self, item) -> None:
        """Queue ``item`` (waits while the queue is full); re-raises a writer error."""
        self._raise()
        self._queue.put(item)

    def close(self) -> None:
        """Write and finish what is queued, stop the thread, re-raise a writer error."""
        self._queue.put(None)
        self._thread.join()
        self._raise()
