"""Sweeps over several processes (jax.distributed, loopback coordinator, one CPU device each):
the store does not depend on the process count, a SIGKILL of one process resumes to the
identical store with 2 or 1 processes, and every failure is one line that loses nothing.

Every sweep runs as `walknet` subprocesses (a process's JAX backend can join only one
distributed system). Commands get generous timeouts: the 2-core test machine is shared."""

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from walknet_jax.sweep import engine as sweep_engine
from walknet_jax.sweep import join as sweep_join
from walknet_jax.sweep import launch as sweep_launch
from walknet_jax.sweep import lease as sweep_lease
from walknet_jax.sweep.processes import ProcessError
from walknet_jax.sweep.spec import SweepSpec

pytestmark = pytest.mark.slow  # starts several processes, each compiling its own programs

ROOT = Path(__file__).resolve().parents[2]
#: 4 velocities × 4 start postures = 16 runs of 1 s; chunks of 4: process 0 runs chunks 0 and
#: 2, process 1 chunks 1 and 3.
SPEC = {
    "name": "mp",
    "velocities": [0.15, 0.35, 0.55, 0.7],
    "seeds": 4,
    "duration": 1.0,
    "transient": 0.0,
    "pose_stride": 5,
}
CHUNK = ["--chunk", "4"]
TIMEOUT = 900  # s per command: imports and compiles take minutes on a loaded 2-core machine
#: Imported by every child (PYTHONPATH): slows zarr writes so that a kill lands inside a chunk.
SITECUSTOMIZE = """
import os
if os.environ.get("WALKNET_TEST_WRITE_DELAY"):
    import time, zarr
    _setitem, _delay = zarr.Array.__setitem__, float(os.environ["WALKNET_TEST_WRITE_DELAY"])
    def setitem(self, key, value):
        time.sleep(_delay)
        _setitem(self, key, value)
    zarr.Array.__setitem__ = setitem
"""
DROP = ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES", "JAX_COORDINATOR", "JAX_LOCAL_DEVICE_IDS", "WALKNET_")
DROP += ("SLURM_", "OMPI_")


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """Spec files, the child hook and a compilation cache shared by all children."""
    root = tmp_path_factory.mktemp("procs")
    (root / "hooks").mkdir()
    (root / "hooks" / "sitecustomize.py").write_text(SITECUSTOMIZE)
    (root / "spec.json").write_text(json.dumps(SPEC))
    (root / "other.json").write_text(json.dumps(SPEC | {"seeds": 3}))
    return root


def _env(work, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(DROP)}
    env |= {
        "JAX_PLATFORMS": "cpu",
        "PYTHONUNBUFFERED": "1",
        "PYTHONPATH": f"{work / 'hooks'}:{ROOT}",
    }
    return env | {"JAX_COMPILATION_CACHE_DIR": str(work / "jax-cache")} | extra


def _cmd(work, out, *args, spec="spec.json") -> list[str]:
    cli = [sys.executable, "-m", "walknet_jax.cli", "--cpu-devices", "1", "sweep", "spec"]
    return [*cli, str(work / spec), "--out", str(out), *CHUNK, "--no-progress", *args]


def _walknet(work, out, *args, spec="spec.json", **env) -> subprocess.CompletedProcess:
    return subprocess.run(
        _cmd(work, out, *args, spec=spec),
        env=_env(work, **env),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        check=False,
    )


def _store_files(out: Path) -> dict:
    """Every file of the store (creation time removed) → bytes."""
    store, files = out / sweep_engine.STORE, {}
    for f in sorted(store.rglob("*")):
        if f.is_file():
            data = f.read_bytes()
            if f.name in (".zattrs", ".zmetadata"):
                data = re.sub(rb'"created_utc": "[^"]*"', b"", data)
            files[str(f.relative_to(store))] = data
    return files


def assert_same_sweep(a: Path, b: Path) -> None:
    fa, fb = _store_files(a), _store_files(b)
    assert sorted(fa) == sorted(fb)
    for name in fa:
        assert fa[name] == fb[name], name
    assert (a / "summary.csv").read_bytes() == (b / "summary.csv").read_bytes()
    assert not (b / sweep_lease.LEASE).exists()


def _done(out: Path) -> np.ndarray:
    done = zarr.open_group(str(out / sweep_engine.STORE), mode="r")["done"][:]
    return done.reshape(-1, 4).all(axis=1)  # per chunk


def _one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr[-3000:]
    return lines[0]


@pytest.fixture(scope="module")
def ref(work):
    """The sweep by one process with one CPU device."""
    out = work / "ref"
    proc = _walknet(work, out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "4 of 4 chunks run now (0 already done)" in proc.stdout
    return out


@pytest.fixture(scope="module")
def partial(ref, work):
    """The reference store with chunks 2 and 3 not done (as after an interruption)."""
    out = work / "partial"
    shutil.copytree(ref / sweep_engine.STORE, out / sweep_engine.STORE)
    for c in (2, 3):
        (out / sweep_engine.STORE / "done" / str(c)).unlink()
    assert _done(out).tolist() == [True, True, False, False]
    return out


def test_two_processes_give_the_one_process_store(ref, work, tmp_path):
    proc = _walknet(work, tmp_path, "--processes", "2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "4 of 4 chunks run now on 2 processes (process 0 of 2: 2)" in proc.stdout
    log = (tmp_path / "logs" / "process-1.log").read_text()
    assert "4 of 4 chunks run now on 2 processes (process 1 of 2: 2)" in log
    assert_same_sweep(ref, tmp_path)


def _start_slow_launch(work, out) -> tuple[subprocess.Popen, int]:
    """A 2-process launch with slow writes; returns it and process 1's pid."""
    launch = subprocess.Popen(
        _cmd(work, out, "--processes", "2"),
        env=_env(work, WALKNET_TEST_WRITE_DELAY="0.05"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    for line in launch.stdout:
        if found := re.match(r"walknet: process 1 of 2: pid (\d+)", line):
            return launch, int(found.group(1))
    raise AssertionError(launch.communicate()[1][-3000:])


def _wait_for(path: Path, launch: subprocess.Popen) -> None:
    deadline = time.monotonic() + TIMEOUT
    while not path.exists():
        assert launch.poll() is None, launch.communicate()[1][-3000:]
        assert time.monotonic() < deadline, f"{path} did not appear"
        time.sleep(0.05)


@pytest.mark.parametrize("resume_with", [2, pytest.param(1, marks=pytest.mark.slow)])
def test_sigkill_of_one_process_then_resume(ref, work, tmp_path, resume_with):
    launch, pid1 = _start_slow_launch(work, tmp_path)
    try:
        _wait_for(tmp_path / sweep_engine.STORE / ".zmetadata", launch)
        if resume_with == 2:  # meanwhile, a second launch on the live sweep is refused
            with pytest.raises(sweep_lease.LeaseError, match="live sweep of 2 process") as err:
                sweep_engine.run_spec(SweepSpec(**SPEC), tmp_path, chunk_size=4, progress=False)
            assert "\n" not in str(err.value)
        _wait_for(tmp_path / sweep_engine.STORE / "done" / "1", launch)  # process 1's first chunk
        time.sleep(0.3)  # process 1 is writing chunk 3 now
        os.kill(pid1, signal.SIGKILL)
        _, stderr = launch.communicate(timeout=TIMEOUT)
    finally:
        launch.kill()
    assert launch.returncode == 128 + signal.SIGKILL
    lines = stderr.strip().splitlines()  # the launcher's line, last; no other error line
    assert re.match(r"error: process 1 of 2 was killed by SIGKILL; stopped the other", lines[-1])
    assert sum(line.startswith("error") for line in lines) == 1, stderr[-3000:]
    done = _done(tmp_path)
    assert done[1] and not done[3]
    more = ["--processes", "2"] if resume_with == 2 else []
    proc = _walknet(work, tmp_path, *more)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"({done.sum()} already done)" in proc.stdout
    assert_same_sweep(ref, tmp_path)


def test_a_process_that_cannot_reach_the_coordinator(partial, work, tmp_path):
    shutil.copytree(partial, tmp_path, dirs_exist_ok=True)
    before = _store_files(tmp_path)
    address = f"127.0.0.1:{sweep_launch.free_port()}"  # nobody listens there
    for pid, match in ((1, "cannot reach the coordinator at"), (0, "not all 2 processes joined")):
        args = ["--coordinator", address, "--num-processes", "2", "--process-id", str(pid)]
        started = time.monotonic()
        proc = _walknet(work, tmp_path, *args, "--join-timeout", "5")
        assert proc.returncode == 1
        line = _one_line(proc.stderr)
        assert line.startswith(f"error: process {pid} of 2") and match in line
        assert "within 5 s" in line and time.monotonic() - started < TIMEOUT
    assert _store_files(tmp_path) == before


def test_a_store_of_another_spec_stops_every_process(partial, work, tmp_path):
    shutil.copytree(partial, tmp_path, dirs_exist_ok=True)
    before = _store_files(tmp_path)
    proc = _walknet(work, tmp_path, "--processes", "2", spec="other.json")
    assert proc.returncode == 1
    line = _one_line(proc.stderr)
    assert re.match(r"error: \S+dataset.zarr holds sweep 'mp' with spec hash \w+; this spec", line)
    log = (tmp_path / "logs" / "process-1.log").read_text().strip().splitlines()
    assert log[-1].startswith("error: process 0 of 2: ") and "holds sweep 'mp'" in log[-1]
    assert _store_files(tmp_path) == before and not (tmp_path / sweep_lease.LEASE).exists()


DISAGREE = {  # process 1's environment, spec, output directory where they differ from 0's
    "count": ({"WALKNET_NUM_PROCESSES": "3"}, "spec.json", ".", "different process counts"),
    "spec": ({}, "other.json", ".", "disagree on the spec hash"),
    "directory": ({}, "spec.json", "elsewhere", "process 1 of 2 does not see"),
}
SLOW = pytest.mark.slow


@pytest.mark.parametrize(  # directory: process 1 waits 30 s for a slow shared file system
    "case", ["count", pytest.param("spec", marks=SLOW), pytest.param("directory", marks=SLOW)]
)
def test_processes_that_disagree_stop_with_one_line(partial, work, tmp_path, case):
    shutil.copytree(partial, tmp_path, dirs_exist_ok=True)
    before = _store_files(tmp_path)
    differ, spec1, out1, match = DISAGREE[case]
    address = f"127.0.0.1:{sweep_launch.free_port()}"
    children = []
    for pid, spec, out in ((0, "spec.json", tmp_path), (1, spec1, tmp_path / out1)):
        env = {"JAX_COORDINATOR_ADDRESS": address, "WALKNET_NUM_PROCESSES": "2"}
        env |= {"WALKNET_PROCESS_ID": str(pid)} | (differ if pid == 1 else {})
        children.append(
            subprocess.Popen(
                _cmd(work, out, spec=spec),
                env=_env(work, **env),
                cwd=ROOT,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
        )
    try:
        results = [c.communicate(timeout=TIMEOUT) for c in children]
    finally:
        for c in children:
            c.kill()
    for c, (_, stderr) in zip(children, results):
        assert c.returncode == 1, stderr[-3000:]
        assert match in _one_line(stderr)
    assert _store_files(tmp_path) == before


@pytest.mark.slow
def test_launcher_retries_when_the_coordinator_port_is_taken(ref, work, tmp_path, monkeypatch):
    shutil.copytree(ref / sweep_engine.STORE, tmp_path / sweep_engine.STORE)  # all chunks done
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        ports = [sweep_launch.free_port(), taken.getsockname()[1]]
        monkeypatch.setattr(sweep_launch, "free_port", ports.pop)  # the taken port first
        for key, value in _env(work).items():
            monkeypatch.setenv(key, value)
        argv = _cmd(work, tmp_path, "--processes", "2")[3:]
        assert sweep_launch.launch(argv, 2, tmp_path) == 0
    assert not ports
    log = (tmp_path / "logs" / "process-1.log").read_text()
    assert "0 of 4 chunks run now on 2 processes (process 1 of 2: 0) (4 already done)" in log
    assert_same_sweep(ref, tmp_path)


# ------------------------------------------------------------------------ without processes
def test_lease_refuses_a_live_sweep_and_takes_over_an_abandoned_one(tmp_path):
    first = sweep_lease.acquire(tmp_path, 2)  # this process: alive
    with pytest.raises(sweep_lease.LeaseError, match=r"live sweep of 2 process\(es\)"):
        sweep_lease.acquire(tmp_path, 1)
    path = tmp_path / sweep_lease.LEASE
    held = json.loads(path.read_text())
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        check=True,
        capture_output=True,
        text=True,
    )
    path.write_text(json.dumps(held | {"pid": int(dead.stdout)}))  # its holder has ended
    second = sweep_lease.acquire(tmp_path, 1)
    assert json.loads(path.read_text())["nonce"] == second.nonce
    first.release()  # not its lease any more: leaves it alone
    assert path.exists()
    path.write_text(json.dumps(held | {"host": "elsewhere"}))  # another host, recent heartbeat
    with pytest.raises(sweep_lease.LeaseError, match="on host elsewhere"):
        sweep_lease.acquire(tmp_path, 1)
    old = time.time() - sweep_lease.STALE_S - 1  # … whose heartbeat stopped: abandoned
    os.utime(path, (old, old))
    third = sweep_lease.acquire(tmp_path, 3)
    third.release()
    assert not path.exists()


SLURM = {  # a step of 2 nodes × 4 tasks, this task the 2nd on the 2nd node
    "SLURM_JOB_ID": "4242",
    "SLURM_STEP_NODELIST": "gpu[017-018]",
    "SLURM_NTASKS": "8",
    "SLURM_PROCID": "5",
    "SLURM_LOCALID": "1",
}


def test_process_settings_from_flags_environment_and_slurm(monkeypatch):
    for key in [k for k in os.environ if k.startswith(DROP)]:
        monkeypatch.delenv(key)
    assert sweep_join.settings() == (None, 1, 0, "single")
    assert sweep_join.settings("h:1", 2, 1) == ("h:1", 2, 1, "flags/env")
    monkeypatch.setenv("JAX_COORDINATOR_ADDRESS", "10.0.0.1:1234")
    monkeypatch.setenv("WALKNET_NUM_PROCESSES", "4")
    monkeypatch.setenv("WALKNET_PROCESS_ID", "3")
    assert sweep_join.settings() == ("10.0.0.1:1234", 4, 3, "flags/env")
    assert sweep_join.settings(process_id=2) == ("10.0.0.1:1234", 4, 2, "flags/env")
    monkeypatch.delenv("WALKNET_PROCESS_ID")
    with pytest.raises(ProcessError, match="needs --process-id / WALKNET_PROCESS_ID too"):
        sweep_join.settings()
    with pytest.raises(ProcessError, match="id 4 of 4"):
        sweep_join.settings(process_id=4)
    for key in ("JAX_COORDINATOR_ADDRESS", "WALKNET_NUM_PROCESSES"):
        monkeypatch.delenv(key)
    for key, value in SLURM.items():
        monkeypatch.setenv(key, value)
    port = 4242 % 4096 + 65535 - 4095  # JAX's port for this job
    assert sweep_join.settings() == (f"gpu017:{port}", 8, 5, "slurm")
    monkeypatch.setenv("SLURM_NTASKS", "1")  # one task: no jax.distributed
    assert sweep_join.settings() == (None, 1, 0, "single")


def test_launcher_passes_the_command_on_without_processes():
    argv = ["--cpu-devices", "1", "sweep", "spec", "s.json", "--processes", "4", "--out", "d"]
    assert sweep_launch.child_argv(argv) == argv[:5] + ["--out", "d"]
    assert sweep_launch.child_argv(["sweep", "spec", "s.json", "--processes=2"]) == argv[2:5]
    env = sweep_launch.child_env(1, 2, 5555)
    assert env["JAX_COORDINATOR_ADDRESS"] == env["JAX_COORDINATOR_BIND_ADDRESS"] == "127.0.0.1:5555"
    assert (env["WALKNET_NUM_PROCESSES"], env["WALKNET_PROCESS_ID"]) == ("2", "1")
    with pytest.raises(SystemExit, match="drop --coordinator"):
        sweep_launch.launch([*argv, "--process-id", "1"], 2, Path("unused"))
