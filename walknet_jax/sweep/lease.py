"""One live sweep per output directory: a lease file with a heartbeat.

A sweep (one process or many) holds ``OUT/sweep.lock`` while it runs: a JSON file naming the
host, the pid of the process that took it (process 0), the process count and a random nonce;
its modification time is refreshed every :data:`HEARTBEAT_S` seconds by a daemon thread. A
second launch on the same directory while the first is alive is refused (its processes would
repeat the first one's chunks and remove its half-written files). A sweep that was killed
leaves its lease behind; it counts as stale, and a rerun takes it over, when

- its holder ran on this host and that pid is gone (or a zombie), at once, or
- its heartbeat is older than :data:`STALE_S` seconds (any host; clocks agree within seconds).

The lease says nothing about the store's content: resuming with any process count is allowed,
a chunk is done when its done flags are set. The lease is removed when the sweep ends, also on
an error.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import socket
import threading
import time
import uuid
from pathlib import Path

LEASE = "sweep.lock"
#: Seconds between heartbeats (mtime refreshes) of a live lease.
HEARTBEAT_S = 10.0
#: Seconds without a heartbeat after which a lease counts as abandoned.
STALE_S = 60.0


class LeaseError(RuntimeError):
    """The output directory is held by a live sweep."""


@dataclasses.dataclass
class Lease:
    """A held lease; :meth:`release` ends it (idempotent).

    Attributes:
        path: the lease file; nonce: this holder's random id (also written into the file).
    """

    path: Path
    nonce: str
    _stop: threading.Event = dataclasses.field(default_factory=threading.Event)

    def beat(self) -> None:
        """Refresh the heartbeat every :data:`HEARTBEAT_S` s until released (daemon thread)."""

        def loop():
            while not self._stop.wait(HEARTBEAT_S):
                try:
                    os.utime(self.path)
                except OSError:
                    return

        threading.Thread(target=loop, name="walknet-lease", daemon=True).start()

    def release(self) -> None:
        self._stop.set()
        held = read(self.path)
        if held is not None and held.get("nonce") == self.nonce:
            self.path.unlink(missing_ok=True)


def read(path: Path) -> dict | None:
    """The lease's JSON (plus ``age_s``: seconds since its last heartbeat), None if absent."""
    try:
        held = json.loads(path.read_text())
        held["age_s"] = time.time() - path.stat().st_mtime
    except FileNotFoundError:
        return None
    except (OSError, ValueError):  # torn or foreign file: judge it by its age only
        try:
            return {"age_s": time.time() - path.stat().st_mtime}
        except FileNotFoundError:
            return None
    return held


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    try:  # a zombie (killed, not yet reaped by its parent) is dead
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def is_live(held: dict) -> bool:
    """Whether a lease (from :func:`read`) belongs to a sweep that is still running."""
    if held["age_s"] > STALE_S:
        return False
    if held.get("host") == socket.gethostname() and isinstance(held.get("pid"), int):
        return _pid_alive(held["pid"])
    return True


def describe(held: dict) -> str:
    n = held.get("processes", "?")
    return (
        f"a live sweep of {n} process(es) (started {held.get('started_utc', '?')} on host "
        f"{held.get('host', '?')}, pid {held.get('pid', '?')}, heartbeat {held['age_s']:.0f} s ago)"
    )


def acquire(out: Path, n_processes: int) -> Lease:
    """Take ``out/sweep.lock`` (creating ``out``), or raise :class:`LeaseError` if it is live.

    Args:
        out: the sweep's output directory; n_processes: processes of this launch (recorded).
    """
    out.mkdir(parents=True, exist_ok=True)
    path, nonce = out / LEASE, uuid.uuid4().hex
    mine = {
        "nonce": nonce,
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "processes": n_processes,
        "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    for _ in range(5):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            held = read(path)
            if held is not None and is_live(held):
                raise LeaseError(
                    f"{out} is being written by {describe(held)}: wait for it to end or stop "
                    f"it; a stopped sweep resumes with any process count (its {LEASE} counts "
                    f"as stale {STALE_S:.0f} s after the last heartbeat)"
                ) from None
            tmp = path.with_name(f"{LEASE}.{nonce}.tmp")
            tmp.write_text(json.dumps(mine))
            os.replace(tmp, path)  # take over the stale lease
            time.sleep(0.2)  # another launch replacing it at the same moment: one of us wins
            if (read(path) or {}).get("nonce") == nonce:
                break
            continue
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(mine))
        break
    else:
        raise LeaseError(f"{path}: could not take the lease (other launches keep replacing it)")
    lease = Lease(path, nonce)
    lease.beat()
    return lease
