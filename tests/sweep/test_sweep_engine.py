"""Sweep engine: chunk / device invariance, compile once, SIGKILL + resume, validation
before compilation, divergence flag. CPU, 1 s runs; the 4-device and SIGKILL parts run in
subprocesses (XLA's host device count must be set before jax starts)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest
import xarray as xr
import zarr

from walknet_jax.sweep import engine as E
from walknet_jax.sweep import store as sweep_store
from walknet_jax.sweep.spec import Axis, SpecError, SweepSpec, load_spec

ROOT = Path(__file__).resolve().parents[2]
#: 5 velocities × 4 start postures = 20 runs of 1 s; chunks of 7 → 7 + 7 + 6 (last one padded).
BASE = {
    "name": "t",
    "velocities": [0.1, 0.25, 0.4, 0.55, 0.7],
    "seeds": 4,
    "duration": 1.0,
    "transient": 0.0,
    "pose_stride": 5,
}
EXACT = ("swinging", "start_phase", "fell", "diverged")  # bitwise for any chunking
CLOSE = ("body_x", "foot_x", "x", "y", "yaw")  # float rounding depends on XLA's batch width
GAIT = ("period_s", "swing_s", "stance_s", "duty", "delay31_s", "tcs", "frac_4down")
BACKEND_COMPILES = [0]


def _count(event, *_, **__):
    BACKEND_COMPILES[0] += event == "/jax/core/compile/backend_compile_duration"


jax.monitoring.register_event_duration_secs_listener(_count)


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    return env | {"JAX_PLATFORMS": "cpu", "PYTHONPATH": str(ROOT)} | extra


def _jsonable(d):
    axes = [a.to_dict() if isinstance(a, Axis) else a for a in d.get("axes", [])]
    return d | ({"axes": axes} if axes else {})


def _same_run(a, i, b, j):
    for k in EXACT:
        np.testing.assert_array_equal(a[k][i], b[k][j], err_msg=k)
    for k in CLOSE:
        np.testing.assert_allclose(a[k][i], b[k][j], atol=1e-5, err_msg=k)


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """The uninterrupted reference sweep (chunks of 7) and its compile counts."""
    out = tmp_path_factory.mktemp("ref")
    before = BACKEND_COMPILES[0]
    res = E.run_spec(SweepSpec(**BASE), out, chunk_size=7, progress=False)
    return out, res, BACKEND_COMPILES[0] - before


def test_no_recompilation_between_chunks(ref, tmp_path):
    out, res, _ = ref
    assert (res.n_chunks, res.chunks_run, res.n_runs) == (3, 3, 20)
    assert res.compiles <= 1  # one trace for three chunks, the last one padded
    # Another sweep with other values but the same static config: no compilation at all.
    before = (E.compile_count(), BACKEND_COMPILES[0])
    other = SweepSpec(**BASE | {"velocities": [0.3, 0.6]}, axes=[Axis("rules.gain[2]", (0.5, 2))])
    res2 = E.run_spec(other, tmp_path, chunk_size=7, progress=False)
    assert res2.n_chunks == 3 and res2.compiles == 0
    assert (E.compile_count(), BACKEND_COMPILES[0]) == before
    ds = sweep_store.open_dataset(out)
    assert bool(ds["done"].all()) and ds.attrs["spec_hash"] == SweepSpec(**BASE).hash
    assert ds["swinging"].shape == (20, 100, 6) and ds["foot_x"].shape == (20, 20, 6)
    assert ds["velocity"].attrs["units"] == "m/s" and json.loads(ds.attrs["spec"])["seeds"] == 4
    csv = (out / "summary.csv").read_text().splitlines()
    assert csv[0].startswith("run,preset,velocity,seed,amputated,period_s") and len(csv) == 21


@pytest.mark.slow
def test_config_identical_alone_in_chunk_of_7_and_256(ref):
    spec = SweepSpec(**BASE)
    c7 = E.run_in_memory(spec, chunk_size=7)
    c256 = E.run_in_memory(spec, chunk_size=256)
    stored = sweep_store.open_dataset(ref[0])
    for i in (0, 13, 19):
        alone = E.run_in_memory(spec, runs=[i], chunk_size=1)
        _same_run(c7, i, alone, 0)
        _same_run(c7, i, c256, i)
        np.testing.assert_array_equal(stored["swinging"][i], c7["swinging"][i])
        np.testing.assert_array_equal(stored["x"][i], c7["x"][i])  # same chunking: bitwise


SHARDED_CHILD = """
import json, sys, jax
from walknet_jax.sweep import engine as E
from walknet_jax.sweep.spec import SweepSpec
get, spread = jax.device_get, []
def device_get(out):  # record over how many devices each chunk's outputs lie
    spread.append(len(out["swinging"].sharding.device_set))
    return get(out)
jax.device_get = device_get
r = E.run_spec(SweepSpec(**json.loads(sys.argv[1])), sys.argv[2], chunk_size=8, progress=False)
print(json.dumps([len(jax.local_devices()), r.n_chunks, spread]))
"""


@pytest.mark.slow
def test_sharded_over_4_fake_cpu_devices(ref, tmp_path):
    code = SHARDED_CHILD
    env = _env(XLA_FLAGS="--xla_force_host_platform_device_count=4")
    proc = subprocess.run(
        [sys.executable, "-c", code, json.dumps(BASE), str(tmp_path)],
        check=False,
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == [4, 3, [4, 4, 4]]
    a, b = sweep_store.open_dataset(ref[0]), sweep_store.open_dataset(tmp_path)
    assert b.attrs["n_devices"] == 4 and b.attrs["chunk_size"] == 8
    for k in ("swinging", "start_phase", "diverged", "fell", *GAIT):
        np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)
    for k in ("foot_x", "x", "y", "yaw", "speed_mps"):
        np.testing.assert_allclose(a[k].values, b[k].values, atol=1e-5, err_msg=k)


SLOW_CHILD = """
import json, sys, time, zarr
from walknet_jax.sweep import engine as E
from walknet_jax.sweep.spec import SweepSpec
slow = zarr.Array.__setitem__
def setitem(self, key, value):  # ~2 s of writes per chunk: the kill lands inside a chunk
    time.sleep(0.04)
    slow(self, key, value)
zarr.Array.__setitem__ = setitem
E.run_spec(SweepSpec(**json.loads(sys.argv[1])), sys.argv[2], chunk_size=7, progress=False,
           on_chunk=lambda c, d, n: print("chunk", c, flush=True))
"""


@pytest.mark.slow
def test_sigkill_midway_then_resume_gives_identical_dataset(ref, tmp_path):
    child = subprocess.Popen(
        [sys.executable, "-c", SLOW_CHILD, json.dumps(BASE), str(tmp_path)],
        env=_env(),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().split() == ["chunk", "0"], child.stderr.read()[-3000:]
        time.sleep(0.5)  # chunk 1 is being written now
        child.send_signal(signal.SIGKILL)
        assert child.wait(timeout=30) == -signal.SIGKILL
    finally:
        child.kill()
    done = zarr.open_group(str(tmp_path / E.STORE), mode="r")["done"][:]
    assert done[:7].all() and not done[7:].any()  # killed in the middle of chunk 1:
    assert np.isfinite(zarr.open_array(str(tmp_path / E.STORE / "foot_x"))[7:14]).all()  # torn
    res = E.run_spec(SweepSpec(**BASE), tmp_path, chunk_size=7, progress=False)
    assert (res.chunks_skipped, res.chunks_run) == (1, 2)
    a, b = sweep_store.open_dataset(ref[0]), sweep_store.open_dataset(tmp_path)
    for ds in (a, b):
        ds.attrs.pop("created_utc")
    xr.testing.assert_identical(a.load(), b.load())
    assert (ref[0] / "summary.csv").read_text() == (tmp_path / "summary.csv").read_text()
    # A different spec is refused on this store, before anything compiles.
    with pytest.raises(E.SweepError, match="spec hash"):
        E.run_spec(SweepSpec(**BASE | {"seeds": 3}), tmp_path, progress=False)


BAD = [
    ({"velocities": [0.1, float("nan")]}, r"velocities\[1\]: velocity must be finite"),
    ({"velocities": [2.5]}, r"velocities\[0\]: velocity must lie in \[-2.0, 2.0\] m/s"),
    ({"duration": -1.0}, r"SweepSpec.duration must be finite and > 0 s, got -1.0"),
    ({"transient": 5.0}, r"transient must lie in \[0, duration = 1.0\) s"),
    ({"axes": [Axis("rules.nope", (1.0,))]}, r"axes\[0\].path: unknown parameter path"),
    ({"axes": [Axis("rules.gain[9]", (1.0,))]}, r"index \[9\] out of range"),
    ({"axes": [Axis("rules.gain[0]", ())]}, r"axes\[0\] is empty"),
    ({"velocities": []} | {"axes": [{"path": "velocity"}]}, r"axes\[0\] is empty"),
    ({"masks": []}, r"SweepSpec.masks must hold at least one mask"),
    ({"masks": [[1, 1, 0, 1, 1]]}, r"masks\[0\]: a mask must have shape \(6,\)"),
    ({"masks": ["", [0] * 6]}, r"masks\[1\] removes 6 legs; at most 5"),
    ({"masks": ["L1+L2+L3+R1+R2+R3"]}, r"at most 5 of the 6 legs"),
    ({"masks": ["L4"]}, r"unknown leg 'L4'"),
    ({"seeds": 0}, r"seeds must be an integer ≥ 1"),
    ({"axes": [Axis("motivation.tau", (-1.0,))]}, r"must lie in \[0.001, inf\] s"),
    ({"axes": [Axis("stance.body_height", (float("nan"),))]}, r"must be finite"),
    ({"bogus": 1}, r"unknown spec field"),
]


@pytest.mark.parametrize(("change", "match"), BAD)
def test_bad_input_raises_before_compilation(change, match, tmp_path):
    SweepSpec(**BASE)  # builds the preset once (its constructor runs small eager jax ops)
    before = (E.compile_count(), BACKEND_COMPILES[0])
    with pytest.raises(SpecError, match=match):
        SweepSpec.from_dict(BASE | change)
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(_jsonable(BASE | change)))
    with pytest.raises(SpecError, match=match):
        load_spec(path)
    assert (E.compile_count(), BACKEND_COMPILES[0]) == before


def test_diverging_configuration_is_flagged_and_others_unaffected(tmp_path):
    n = 7
    heights = [0.2] * n
    spec = SweepSpec(
        **BASE | {"velocities": [], "seeds": 1, "sampling": "list"},
        axes=[
            Axis("velocity", tuple(np.linspace(0.1, 0.7, n))),
            Axis("stance.body_height", tuple(heights)),
        ],
        allow_nonfinite=True,
    )
    heights[3] = float("nan")
    bad = SweepSpec(
        **spec.to_dict() | {"axes": [spec.axes[0], Axis("stance.body_height", tuple(heights))]}
    )
    good_out = E.run_in_memory(spec, chunk_size=7)
    bad_out = E.run_in_memory(bad, chunk_size=7)
    assert bad_out["diverged"].tolist() == [False] * 3 + [True] + [False] * 3
    assert not good_out["diverged"].any()
    for i in (0, 1, 2, 4, 5, 6):  # same chunk, same lanes: bitwise identical
        for k in (*EXACT, *CLOSE, "stability_margin"):
            np.testing.assert_array_equal(bad_out[k][i], good_out[k][i], err_msg=k)
    summary = E.run_spec(bad, tmp_path, chunk_size=7, progress=False).summary
    assert summary["diverged"].tolist() == bad_out["diverged"].tolist()
    assert summary.loc[3, ["period_s", "speed_mps", "tcs"]].isna().all()
    assert summary.drop(index=3)["speed_mps"].notna().all()
