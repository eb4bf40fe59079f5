"""A sweep over several processes and hosts: ``jax.distributed``, one store, any process count.

``walknet sweep spec FILE --out DIR`` runs unchanged as N processes (one per GPU or per host):
each calls :func:`connect` (``jax.distributed.initialize``) before JAX starts, simulates its
share of the chunks on its local devices (``jax.local_devices()``) and writes them into the one
zarr store in DIR, which must lie on a file system all processes share. Zarr chunks along
``run`` are the sweep's chunks, so the processes write disjoint files; run ``i`` draws from
``fold_in(key(seed), i)`` and chunk ``c`` always holds the same runs, so the store does not
depend on the process count.

Where the settings come from (first found): the flags ``--coordinator HOST:PORT``,
``--num-processes N``, ``--process-id I``; the environment ``JAX_COORDINATOR_ADDRESS``,
``WALKNET_NUM_PROCESSES``, ``WALKNET_PROCESS_ID``; a SLURM step or an Open MPI job, detected
as JAX detects them (``SLURM_NTASKS`` > 1 …; JAX then picks the coordinator, and one GPU per
task from ``SLURM_LOCALID``). Nothing found, or N = 1: one process, no ``jax.distributed``.

How :func:`~walknet_jax.sweep.engine.run_spec` runs under N processes (:func:`coordinated`,
:func:`share`, :func:`finish`; messages travel through the coordination service's key-value
store, which needs no cross-process device collectives):

1. all processes check that they run the same spec (hash) with the same ``overwrite``;
2. process 0 takes the directory's lease (``sweep.lease``: one live sweep per directory), opens
   or creates the store and lists its unfinished chunks; the others wait, then open the store;
3. once every process has opened it, process ``p`` takes unfinished chunks ``p, p + N, …``;
4. after every process has written its chunks, process 0 checks that all done flags are set
   and writes ``summary.csv``; the others return no summary.

A process whose step fails tells the others; they stop at their next step with its one-line
message, all processes end together (JAX's shutdown needs all of them), and nothing written is
lost: a rerun, with any process count, finishes the missing chunks. A process that dies
outright is noticed by JAX's heartbeats (within 100 s), which stop the rest.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import sys
import time
from pathlib import Path

import jax

from walknet_jax.sweep import lease as sweep_lease
from walknet_jax.sweep.spec import SweepError
from walknet_jax.sweep.writer import STORE

ENV_COORDINATOR, ENV_COUNT, ENV_ID = (
    "JAX_COORDINATOR_ADDRESS",
    "WALKNET_NUM_PROCESSES",
    "WALKNET_PROCESS_ID",
)
#: Seconds a process waits for all processes to join the coordinator (flag ``--join-timeout``).
JOIN_TIMEOUT_S = 120.0
#: Seconds the others wait for process 0 to open or create the store.
SETUP_TIMEOUT_S = 3600.0
#: Seconds a process waits for the others' chunks (a dead process ends the wait much sooner:
#: JAX's heartbeats stop every process).
END_TIMEOUT_S = 7 * 24 * 3600.0
#: Exit status of a process 0 that cannot listen on the coordinator's port (the launcher retries).
PORT_IN_USE = 75


class ProcessError(RuntimeError):
    """The processes of a sweep cannot work together (one-line message)."""


class Relayed(ProcessError):
    """Another process failed; the message is its own."""


@dataclasses.dataclass
class Processes:
    """This process's place in the sweep.

    Attributes:
        index: process id, 0 … count − 1 (0 creates the store and writes the summary).
        count: number of processes; coordinator: ``HOST:PORT`` (None for one process).
    """

    index: int = 0
    count: int = 1
    coordinator: str | None = None
    prefix: str = "walknet"
    calls: int = 0
    nonce: str | None = None
    mine: tuple = (0, 0)  # (chunks, runs) this process runs in the current call
    ends: dict = dataclasses.field(default_factory=dict)

    @property
    def first(self) -> bool:
        return self.index == 0

    @property
    def name(self) -> str:
        return f"process {self.index} of {self.count}"

    # ---------------------------------------------------------------- key-value messages
    @property
    def client(self):
        # The coordination service's key-value store (no public accessor in jax ≤ 0.11).
        from jax._src import distributed

        return distributed.global_state.client

    def put(self, key: str, value) -> None:
        """Publish ``value`` (JSON) as this process's entry under ``key``."""
        self.client.key_value_set(f"{self.prefix}/{key}/{self.index}", json.dumps(value))

    def gather(self, key, timeout_s, what, who=None, check=None, failures=True) -> dict:
        """Wait until the processes ``who`` (default all) have published ``key``.

        Raises :class:`ProcessError` with the first failure another process published (unless
        ``failures`` is False), when ``check(entries)`` raises, or after ``timeout_s``.
        """
        who = list(range(self.count)) if who is None else list(who)
        deadline, pause = time.monotonic() + timeout_s, 0.05
        while True:
            got = self._entries(key)
            if failures:
                self._raise_failure()
            if check is not None:
                check(got)
            if all(p in got for p in who):
                return got
            if time.monotonic() > deadline:
                missing = [p for p in who if p not in got]
                raise ProcessError(
                    f"{self.name}: waited {timeout_s:.0f} s for {what} of process(es) {missing}"
                )
            time.sleep(pause)
            pause = min(2 * pause, 1.0)

    def _entries(self, key: str) -> dict[int, object]:
        pairs = self.client.key_value_dir_get(f"{self.prefix}/{key}/")
        return {int(k.rsplit("/", 1)[1]): json.loads(v) for k, v in pairs}

    def _raise_failure(self) -> None:
        failed = self._entries("fail")
        causes = [p for p in sorted(failed) if not failed[p]["relay"]] or sorted(failed)
        if causes:
            raise Relayed(failed[causes[0]]["message"])

    def fail(self, err: BaseException, relay: bool) -> None:
        """Tell the others this process stopped, then wait until every process has ended."""
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        if not relay:
            message = f"{self.name}: {message}"
        with contextlib.suppress(Exception):  # the coordinator is gone: JAX ends the process
            self.put("fail", {"message": message, "relay": relay})
            self.put("end", {"failed": True})
            try:  # usually the others stop at once; say so only when they keep working
                self.gather("end", 10.0, "the end", failures=False)
            except ProcessError:
                print(
                    f"{self.name} stopped ({message}); waiting for the others to end their chunks",
                    file=sys.stderr,
                    flush=True,
                )
                self.gather("end", END_TIMEOUT_S, "the end", failures=False)

    # ---------------------------------------------------------------- one run_spec call
    def run(self, fn, spec, out: Path, kwargs: dict):
        """Call ``fn(spec, out, **kwargs)`` (``run_spec``) as this process's part of the sweep."""
        self.calls += 1
        self.prefix, self.mine, self.ends = f"walknet/sweep{self.calls}", (0, 0), {}
        lease = None
        try:
            if self.count > 1:
                self._agree(spec, bool(kwargs.get("overwrite", False)))
            if self.first:
                lease = sweep_lease.acquire(out, self.count)
                self.nonce = lease.nonce
            else:
                setup = self.gather("setup", SETUP_TIMEOUT_S, "the store", who=[0])[0]
                self._see_store(out, setup["nonce"])
                kwargs = kwargs | {"overwrite": False}  # process 0 discarded the old store
            result = fn(spec, out, **kwargs)
        except BaseException as err:
            if self.count > 1:
                clean = isinstance(err, (SweepError, ProcessError, sweep_lease.LeaseError))
                error = err if clean else RuntimeError(f"{type(err).__name__}: {err}")
                self.fail(error, relay=isinstance(err, Relayed))
            raise
        finally:
            if lease is not None:
                lease.release()
        return self._totals(result)

    def _agree(self, spec, overwrite: bool) -> None:
        self.put("hello", {"spec": spec.hash, "name": spec.name, "overwrite": overwrite})
        views = self.gather("hello", SETUP_TIMEOUT_S, "the spec")
        for field, what in (("spec", "spec hash"), ("overwrite", "--overwrite")):
            values = {p: v[field] for p, v in sorted(views.items())}
            if len(set(values.values())) > 1:
                listed = ", ".join(f"process {p}: {v}" for p, v in values.items())
                raise ProcessError(
                    f"the processes disagree on the {what} ({listed}): start every process "
                    "with the same spec file and options"
                )

    def _see_store(self, out: Path, nonce: str) -> None:
        """Wait until process 0's lease and complete store are visible here (shared file
        systems may show new files late); a store seen incomplete would be discarded."""
        lease, deadline = out / sweep_lease.LEASE, time.monotonic() + 30.0
        while (sweep_lease.read(lease) or {}).get("nonce") != nonce or not (
            out / STORE / ".zmetadata"
        ).exists():
            if time.monotonic() > deadline:
                raise ProcessError(
                    f"{self.name} does not see {lease} and {out / STORE} that process 0 wrote: "
                    "all processes need the output directory on one shared file system"
                )
            time.sleep(0.5)

    def _totals(self, result):
        if self.count == 1 or not self.ends:
            return result
        chunks = sum(e["chunks"] for e in self.ends.values())
        runs = sum(e["runs"] for e in self.ends.values())
        rate = runs / result.wall_s if result.wall_s > 0 else float("nan")
        return dataclasses.replace(
            result,
            chunks_run=chunks,
            chunks_skipped=result.n_chunks - chunks,
            runs_per_s=rate,
        )


_CURRENT: list[Processes | None] = [None]


def set_current(procs: Processes) -> None:
    """Make ``procs`` this process's place in every following sweep (``sweep.join.connect``)."""
    _CURRENT[0] = procs


def current() -> Processes:
    """This process's :class:`Processes`: from :func:`connect`, from a ``jax.distributed``
    the caller initialised, or one process."""
    if _CURRENT[0] is None:
        if jax.distributed.is_initialized():
            from jax._src import distributed

            state = distributed.global_state
            _CURRENT[0] = Processes(
                state.process_id, state.num_processes, state.coordinator_address
            )
        else:
            return Processes()
    return _CURRENT[0]


def coordinated(run_spec):
    """Decorator of ``run_spec``: under N processes it runs as described in the module doc."""

    @functools.wraps(run_spec)
    def run(spec, out, **kwargs):
        return current().run(run_spec, spec, Path(out), kwargs)

    return run


def share(todo: list[int], chunk_size: int, n_runs: int) -> list[int]:
    """This process's unfinished chunks: ``todo[p::N]`` of process 0's list ``todo``.

    Process 0 publishes its list; every process waits until all have opened the store (so no
    process writes before the others have read it) and takes its share.
    """
    procs = current()
    if procs.count > 1:
        if procs.first:
            procs.put("setup", {"todo": todo, "chunk_size": chunk_size, "nonce": procs.nonce})
        setup = procs.gather("setup", SETUP_TIMEOUT_S, "the store", who=[0])[0]
        if setup["chunk_size"] != chunk_size:
            raise ProcessError(
                f"{procs.name} reads chunk size {chunk_size}, process 0 {setup['chunk_size']}: "
                "all processes need the output directory on one shared file system"
            )
        procs.put("opened", True)
        procs.gather("opened", SETUP_TIMEOUT_S, "the opening of the store")
        todo = setup["todo"][procs.index :: procs.count]
    runs = sum(min(chunk_size, n_runs - c * chunk_size) for c in todo)
    procs.mine = (len(todo), runs)
    return todo


def finish(out: Path, write_summary):
    """After every process's chunks: process 0 checks the done flags and calls
    ``write_summary(out)``; other processes return None."""
    procs = current()
    if procs.count == 1:
        return write_summary(out)
    chunks, runs = procs.mine
    procs.put("end", {"chunks": chunks, "runs": runs})
    procs.ends = procs.gather("end", END_TIMEOUT_S, "the chunks")
    if not procs.first:
        procs.gather("summary", END_TIMEOUT_S, "the summary", who=[0])
        return None
    deadline = time.monotonic() + 60.0  # shared file systems may show new files late
    while (summary := write_summary(out)) is None and time.monotonic() < deadline:
        time.sleep(2.0)
    if summary is None:
        raise ProcessError(
            f"every process finished its chunks, but {out} misses some of them: all processes "
            "need the output directory on one shared file system"
        )
    procs.put("summary", True)
    return summary
