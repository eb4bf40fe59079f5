"""Joining the processes of a sweep: ``jax.distributed.initialize`` with clear errors.

:func:`settings` finds the coordinator, the process count and this process's id (flags, then
environment, then SLURM / Open MPI as JAX detects them; see ``sweep.processes``);
:func:`connect` calls ``jax.distributed.initialize`` (before anything starts JAX's backends)
and checks that all processes were started for the same count. JAX's own join ends the
process with a multi-line fatal log when it times out; :func:`connect` waits for it in a
thread with its own deadline (``--join-timeout``, default 120 s) and raises
:class:`JoinTimeout` with one line instead, saying whether the
coordinator could not be reached at all or was reached but not every process came.
"""

from __future__ import annotations

import argparse
import errno
import os
import socket
import sys
import threading

import jax

from walknet_jax.sweep import processes as P


class JoinFailed(P.ProcessError):
    """``jax.distributed.initialize`` did not complete; JAX's half-made state cannot be shut
    down cleanly: end the process with ``os._exit``."""


class JoinTimeout(JoinFailed):
    """Not all processes joined in time (JAX's join is still waiting in its thread)."""


class PortInUse(JoinFailed):
    """Process 0 cannot listen on the coordinator's port."""


def _cluster():
    """JAX's SLURM / Open MPI detector that finds its environment here, or None."""
    from jax._src import clusters  # JAX's own detection (no public API)

    for env in (clusters.SlurmCluster, clusters.OmpiCluster):
        if env.is_env_present():
            return env
    return None


def settings(coordinator=None, num_processes=None, process_id=None) -> tuple:
    """``(coordinator or None, count, index, source)``; ``count == 1``: a single process.

    ``source`` is ``'flags/env'``, the cluster's name (``'slurm'``, ``'ompi'``: JAX picks the
    coordinator there, and ``coordinator`` is only for messages) or ``'single'``.
    """
    coordinator = coordinator or os.environ.get(P.ENV_COORDINATOR)
    count = num_processes if num_processes is not None else _env_int(P.ENV_COUNT)
    index = process_id if process_id is not None else _env_int(P.ENV_ID)
    if coordinator is None and count is None and index is None:
        env = _cluster()
        if env is None or env.get_process_count() <= 1:
            return None, 1, 0, "single"
        try:
            port = os.environ.get("JAX_COORDINATOR_PORT")
            where = env.get_coordinator_address(timeout_secs=None, override_coordinator_port=port)
        except Exception:  # noqa: BLE001 - only for messages
            where = "(chosen by JAX)"
        return where, env.get_process_count(), env.get_process_id(), env.name
    missing = [
        name
        for name, v in (
            (f"--coordinator / {P.ENV_COORDINATOR}", coordinator),
            (f"--num-processes / {P.ENV_COUNT}", count),
            (f"--process-id / {P.ENV_ID}", index),
        )
        if v is None
    ]
    if missing:
        raise P.ProcessError(f"a sweep over several processes needs {', '.join(missing)} too")
    if count < 1 or not 0 <= index < count:
        raise P.ProcessError(f"need 0 ≤ process id < process count, got id {index} of {count}")
    if ":" not in coordinator:
        raise P.ProcessError(f"the coordinator must be HOST:PORT, got {coordinator!r}")
    return coordinator, count, index, "flags/env" if count > 1 else "single"


def _env_int(name: str) -> int | None:
    value = os.environ.get(name)
    if value in (None, ""):
        return None
    try:
        return int(value)
    except ValueError:
        raise P.ProcessError(f"${name} must be an integer, got {value!r}") from None


def _reachable(address: str) -> bool:
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=3.0):
            return True
    except (OSError, ValueError):
        return False


def _port_taken(coordinator: str) -> bool:
    """Whether process 0 cannot bind the coordinator's port (JAX may crash on that)."""
    port = int(coordinator.rpartition(":")[2])
    bind = os.environ.get("JAX_COORDINATOR_BIND_ADDRESS", f"[::]:{port}")
    host, _, bind_port = bind.rpartition(":")
    family = socket.AF_INET6 if ":" in host.strip("[]") else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((host.strip("[]"), int(bind_port)))
    except OSError as err:
        return err.errno == errno.EADDRINUSE
    return False


def _initialize(coordinator, count, index, source, timeout_s: float) -> None:
    box: dict = {}
    explicit = source == "flags/env"
    where = f"process {index} of {count}"
    if index == 0 and explicit and _port_taken(coordinator):
        raise PortInUse(f"{where}: the coordinator cannot listen on {coordinator}: port in use")

    def join():
        try:
            jax.distributed.initialize(
                coordinator if explicit else None,
                count if explicit else None,
                index if explicit else None,
                initialization_timeout=int(timeout_s) + 60,  # ours fires first
            )
        except Exception as err:  # noqa: BLE001 - reported below
            box["error"] = err

    if "JAX_ENABLE_PREEMPTION_SERVICE" not in os.environ:  # it swallows SIGTERM (kill, scancel)
        jax.config.update("jax_enable_preemption_service", False)
    thread = threading.Thread(target=join, name="walknet-join", daemon=True)
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():
        if index != 0 and not _reachable(coordinator):
            raise JoinTimeout(
                f"{where} cannot reach the coordinator at {coordinator} within {timeout_s:.0f} s: "
                "start process 0 (it serves the coordinator) and check address, port and firewall"
            )
        raise JoinTimeout(
            f"{where}: not all {count} processes joined the coordinator at {coordinator} within "
            f"{timeout_s:.0f} s: start ids 0-{count - 1}, all with the same process count"
        )
    if "error" in box:
        text = str(box["error"]).strip().splitlines()[0]
        if "Failed to start RPC server" in text:
            raise PortInUse(f"{where}: the coordinator cannot listen on {coordinator} ({text})")
        raise JoinFailed(f"{where}: jax.distributed.initialize failed: {text}")


def _agree_on_count(procs: P.Processes, timeout_s: float) -> None:
    procs.prefix = "walknet/join"
    procs.put("hello", {"count": procs.count, "host": socket.gethostname(), "pid": os.getpid()})

    def same_count(got):
        counts = {p: v["count"] for p, v in sorted(got.items())}
        if len(set(counts.values())) > 1:
            listed = ", ".join(f"process {p} for {c}" for p, c in counts.items())
            raise P.ProcessError(
                f"the processes were started for different process counts ({listed}): give "
                "every process the same --num-processes"
            )

    procs.gather("hello", timeout_s, "the join", check=same_count)


def connect(coordinator=None, num_processes=None, process_id=None, join_timeout=None):
    """Join the sweep's processes (call before anything starts JAX's backends).

    Args:
        coordinator: ``HOST:PORT`` of process 0's coordinator; num_processes, process_id: the
            count and this process's id (each default: environment, then SLURM / Open MPI).
        join_timeout: seconds to wait for all processes (default :data:`JOIN_TIMEOUT_S`).

    Returns:
        this process's :class:`~walknet_jax.sweep.processes.Processes` (one process: count 1).

    Raises:
        ProcessError: inconsistent settings or different process counts;
        JoinFailed: JAX's join failed (:class:`PortInUse`: the coordinator's port is taken;
        :class:`JoinTimeout`: not all processes joined in time): end with ``os._exit``.
    """
    timeout_s = float(P.JOIN_TIMEOUT_S if join_timeout is None else join_timeout)
    if P.current().count > 1:
        return P.current()
    where, count, index, source = settings(coordinator, num_processes, process_id)
    if count == 1:
        return P.current()
    _initialize(where, count, index, source, timeout_s)
    procs = P.Processes(index, count, where)
    _agree_on_count(procs, timeout_s)
    P.set_current(procs)
    return procs


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The multi-process flags of ``walknet sweep spec`` (docs/multiprocess.md)."""
    p.add_argument(
        "--processes",
        type=int,
        default=None,
        metavar="N",
        help="start N local processes with a loopback coordinator (one per GPU on a multi-GPU "
        "host; on a CPU each gets cores/N CPU devices); default: this process only",
    )
    default = "default ${}, else SLURM / Open MPI, else one process"
    p.add_argument(
        "--coordinator",
        metavar="HOST:PORT",
        help="process 0's coordinator address; " + default.format(P.ENV_COORDINATOR),
    )
    p.add_argument(
        "--num-processes",
        type=int,
        metavar="N",
        help="process count; " + default.format(P.ENV_COUNT),
    )
    p.add_argument(
        "--process-id", type=int, metavar="I", help="this process's id; " + default.format(P.ENV_ID)
    )
    p.add_argument(
        "--join-timeout",
        type=float,
        default=P.JOIN_TIMEOUT_S,
        metavar="S",
        help="seconds to wait for all processes to join the coordinator (default %(default)s)",
    )


def connect_cli(args) -> P.Processes:
    """:func:`connect` from ``walknet sweep spec`` flags; errors end the process with one line
    (status 1; :data:`~walknet_jax.sweep.processes.PORT_IN_USE` when the port is taken)."""
    try:
        return connect(args.coordinator, args.num_processes, args.process_id, args.join_timeout)
    except JoinFailed as err:
        print(f"error: {err}", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(P.PORT_IN_USE if isinstance(err, PortInUse) else 1)  # JAX cannot shut down
    except P.ProcessError as err:
        raise SystemExit(f"error: {err}") from None
