"""``walknet sweep spec … --processes N``: N local processes of one sweep, loopback coordinator.

For a multi-GPU host (process ``i`` drives accelerator ``i``: ``JAX_LOCAL_DEVICE_IDS=i``) or
for splitting a CPU (each process gets ``cores // N`` CPU devices unless ``--cpu-devices`` or
``WALKNET_CPU_DEVICES`` says otherwise). The launcher runs the same command line without
``--processes`` in every child, with ``JAX_COORDINATOR_ADDRESS`` = ``127.0.0.1:PORT`` (a free
port; the coordinator binds to the loopback interface only), ``WALKNET_NUM_PROCESSES`` and
``WALKNET_PROCESS_ID``. Process 0 keeps the terminal (progress bar, messages); process ``i`` >
0 writes to ``OUT/logs/process-i.log``. If a child dies (a signal, a crash), the launcher stops
the others at once and says so in one line; children that end with an error message end
together by themselves. Exit status: process 0's, else the first failing child's.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from walknet_jax import host_devices
from walknet_jax.sweep.processes import ENV_COORDINATOR, ENV_COUNT, ENV_ID, PORT_IN_USE

#: Seconds between SIGTERM and SIGKILL when the launcher stops its children.
STOP_GRACE_S = 10.0


def free_port() -> int:
    """A TCP port free on the loopback interface now (the coordinator retries if it is taken)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def child_argv(argv: list[str]) -> list[str]:
    """``argv`` without ``--processes N`` / ``--processes=N``."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == "--processes":
            skip = True
        elif not a.startswith("--processes="):
            out.append(a)
    return out


def child_env(i: int, n: int, port: int) -> dict:
    env = dict(os.environ)
    address = f"127.0.0.1:{port}"
    env.update({ENV_COORDINATOR: address, ENV_COUNT: str(n), ENV_ID: str(i)})
    env["JAX_COORDINATOR_BIND_ADDRESS"] = address
    env.setdefault("JAX_LOCAL_DEVICE_IDS", str(i))  # one accelerator per process
    env.setdefault(host_devices.ENV, str(max(1, host_devices.default_cpu_devices() // n)))
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def _stop(children: list[subprocess.Popen]) -> None:
    for c in children:
        if c.poll() is None:
            c.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for c in children:
        try:
            c.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            c.kill()
            c.wait()


def _how(code: int) -> str:
    if code < 0:
        return f"was killed by {signal.Signals(-code).name}"
    return f"exited with status {code}"


def _start(argv, n: int, port: int, logs: Path) -> list[subprocess.Popen]:
    children = []
    for i in range(n):
        cmd = [sys.executable, "-m", "walknet_jax.cli", *argv]
        if i == 0:
            out = None
        else:
            cmd.append("--no-progress")
            out = open(logs / f"process-{i}.log", "a")  # noqa: SIM115 - closed below
            out.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} walknet {' '.join(argv)}\n")
            out.flush()
        children.append(
            subprocess.Popen(cmd, env=child_env(i, n, port), stdout=out, stderr=out or None)
        )
        if out is not None:
            out.close()
        where = "this terminal" if i == 0 else logs / f"process-{i}.log"
        print(f"walknet: process {i} of {n}: pid {children[-1].pid}, output: {where}", flush=True)
    return children


def _supervise(children: list[subprocess.Popen], out: Path) -> int:
    """Wait for the children; stop all when one dies. Returns the exit status."""
    n = len(children)
    while True:
        codes = [c.poll() for c in children]
        crashed = [i for i, c in enumerate(codes) if c is not None and c not in (0, 1)]
        if crashed:
            i = crashed[0]
            _stop(children)
            if codes[i] != PORT_IN_USE:
                print(
                    f"error: process {i} of {n} {_how(codes[i])}; stopped the other processes. "
                    f"The finished chunks in {out} are kept: rerun the same command (with any "
                    "number of processes) to finish the sweep",
                    file=sys.stderr,
                    flush=True,
                )
            return 128 - codes[i] if codes[i] < 0 else codes[i]  # as a shell reports a signal
        if all(c is not None for c in codes):
            return codes[0] or next((c for c in codes if c), 0)
        time.sleep(0.2)


def _stop_on_sigterm(children):
    def handler(*_):
        _stop(children)
        sys.exit(143)

    return handler


def launch(argv: list[str], n: int, out: Path) -> int:
    """Run ``walknet <argv>`` as ``n`` local processes of one sweep; returns the exit status."""
    if n < 1:
        raise SystemExit(f"error: --processes must be ≥ 1, got {n}")
    argv = child_argv(argv)
    own = ("--coordinator", "--num-processes", "--process-id")
    if any(a.split("=")[0] in own for a in argv):
        raise SystemExit(
            "error: --processes starts its own processes and coordinator: drop "
            "--coordinator, --num-processes and --process-id"
        )
    logs = Path(out) / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    for _ in range(3):  # a port taken between free_port() and the coordinator's bind: retry
        children = _start(argv, n, free_port(), logs)
        previous = signal.signal(signal.SIGTERM, _stop_on_sigterm(children))
        try:
            code = _supervise(children, Path(out))
        except KeyboardInterrupt:  # Ctrl-C reached the children too (same process group)
            _stop(children)
            return 130
        finally:
            signal.signal(signal.SIGTERM, previous)
        if code != PORT_IN_USE:
            return code
        print("walknet: the coordinator's port was taken; retrying with another", flush=True)
    return code
