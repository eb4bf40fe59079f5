"""Batch rollouts sharded over several XLA host (CPU) devices give the one-device Record.

The device count is fixed when JAX starts, so the sharded run is a subprocess with
``--xla_force_host_platform_device_count=2``; this test process keeps its own devices."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import host_devices, presets
from walknet_jax.rollout import Record, batch_params, rollout_batch
from walknet_jax.types import Config

pytestmark = pytest.mark.slow  # subprocesses with several host devices, each compiling

ROOT = Path(__file__).resolve().parents[1]
CFG = Config(duration=1.0, record_stride=5)

CHILD = """
import sys, jax, jax.numpy as jnp, numpy as np
from walknet_jax import presets
from walknet_jax.rollout import Record, batch_params, rollout_batch
from walknet_jax.types import Config
out = {}
for b in (3, 8, 9):  # 3: fewer than 4 per device (not sharded); 9: padded to 10
    p = batch_params(presets.get_preset("tuned"), b)
    p = p.replace(velocity=jnp.linspace(0.05, 0.6, 16, dtype=jnp.float32)[:b])
    rec = rollout_batch(p, Config(duration=1.0, record_stride=5), jax.random.split(jax.random.key(0), 16)[:b])
    out.update({f"{b}_{f}": np.asarray(getattr(rec, f)) for f in Record.__dataclass_fields__})
    out[f"{b}_spread"] = len(rec.x.sharding.device_set)
out["n"] = len(jax.local_devices())
np.savez(sys.argv[1], **out)
"""


def _record(b):
    p = batch_params(presets.get_preset("tuned"), b)
    p = p.replace(velocity=jnp.linspace(0.05, 0.6, 16, dtype=jnp.float32)[:b])
    return rollout_batch(p, CFG, jax.random.split(jax.random.key(0), 16)[:b])


def test_two_host_devices_give_the_one_device_record(tmp_path):
    assert len(jax.local_devices()) == 1
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    env.update(JAX_PLATFORMS="cpu", XLA_FLAGS="--xla_force_host_platform_device_count=2")
    out = tmp_path / "rec.npz"
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(out)],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    child = np.load(out)
    assert int(child["n"]) == 2
    for b, spread in ((3, 1), (8, 2), (9, 2)):  # 9: padded to 10, sharded, cut back to 9
        assert int(child[f"{b}_spread"]) == spread, b
        rec = _record(b)
        for f in Record.__dataclass_fields__:
            np.testing.assert_array_equal(
                child[f"{b}_{f}"], np.asarray(getattr(rec, f)), f"{b} {f}"
            )


def test_request_cpu_devices_leaves_a_running_backend_and_user_flags_alone(monkeypatch):
    jax.devices()  # the backend runs: the device count can no longer change
    assert host_devices.request_cpu_devices(2) is None
    assert len(jax.local_devices()) == 1
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=3")
    assert host_devices.request_cpu_devices(2) is None


def test_walknet_bench_asks_for_cpu_devices_unless_xla_flags_set_them():
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    env["JAX_PLATFORMS"] = "cpu"
    cmd = [sys.executable, "-m", "walknet_jax.cli", "bench", "--batch", "8", "--duration", "0.1"]
    for xla_flags, n in ((None, 2), ("--xla_force_host_platform_device_count=1", 1)):
        if xla_flags:
            env["XLA_FLAGS"] = xla_flags  # the user's choice wins over --cpu-devices
        proc = subprocess.run(
            [*cmd, "--json", "--cpu-devices", "2"],
            check=False,
            env=env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert json.loads(proc.stdout.strip().splitlines()[-1])["n_devices"] == n
