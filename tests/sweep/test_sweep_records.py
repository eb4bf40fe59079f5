"""Records as a choice, summaries computed in the chunk program, the background writer.

CPU, runs of 1–6 s. One SIGKILL + resume per records mode: a real ``walknet sweep spec``
subprocess is killed once two chunks are done, the sweep is resumed through ``cli.main`` in
this process, and the store and ``summary.csv`` must equal an uninterrupted run's.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from walknet_jax import cli, legs
from walknet_jax.analysis import gait
from walknet_jax.sweep import engine as E
from walknet_jax.sweep import records as sweep_records
from walknet_jax.sweep import store as sweep_store
from walknet_jax.sweep import writer as sweep_writer
from walknet_jax.sweep.spec import Axis, SpecError, SweepSpec
from walknet_jax.sweep.writer import ChunkWriter

pytestmark = pytest.mark.slow  # sweeps in every records mode, a SIGKILL and resume

ROOT = Path(__file__).resolve().parents[2]
#: 12 chunks of 7 runs (the last padded): 3 velocities × 2 masks × 14 start postures × 1 s.
KILL = {
    "name": "kill",
    "velocities": [0.2, 0.45, 0.7],
    "masks": ["", "R2"],
    "seeds": 14,
    "duration": 1.0,
    "transient": 0.0,
    "pose_stride": 5,
}
CHUNK = 7
#: every 3 and the run list both keep ≤ 3 runs per chunk: one compiled program for both. Each
#: mode costs a compile in the child and one here: the fast suite kills the run-list mode (its
#: writes are those of 'none' plus the records of a few runs) and, in test_sweep_engine, the
#: 'all' mode in the middle of a chunk's writes; the other modes are marked slow.
MODES = (
    "runs 0,2,5,30,31,83",
    pytest.param("none", marks=pytest.mark.slow),
    pytest.param("all", marks=pytest.mark.slow),
    pytest.param("every 3", marks=pytest.mark.slow),
)
#: Summary columns computed from the swing record alone (comparable with stored records).
SWING_COLUMNS = [
    "period_s", "swing_s", "stance_s", "duty", "delay31_s", "delay32_s", "delay21_s",
    "phase_L2", "phase_L3", "phase_R1", "phase_R2", "phase_R3", "tcs", "frac_3down",
    "frac_4down", "frac_5down", "phase_R_L2", "tripod_distance", "tetrapod_distance",
    "wave_distance", "n_steps", "delay31_chain_s", "frac_6down", "legs_down_mean",
]  # fmt: skip


def _spec_file(tmp_path: Path, records: str) -> Path:
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(KILL | {"records": records}))
    return path


def _done_chunks(out: Path) -> int:
    names = [p.name for p in (out / E.STORE / "done").iterdir()]
    return len([n for n in names if n.isdigit()])  # chunk files "0", "1", …


def _identical(a: Path, b: Path) -> None:
    da, db = sweep_store.open_dataset(a), sweep_store.open_dataset(b)
    for ds in (da, db):
        ds.attrs.pop("created_utc")
    xr.testing.assert_identical(da.load(), db.load())
    assert (a / "summary.csv").read_text() == (b / "summary.csv").read_text()


@pytest.mark.parametrize("records", MODES)
def test_sigkill_of_the_cli_then_resume_gives_the_uninterrupted_store(records, tmp_path):
    spec_file = _spec_file(tmp_path, records)
    killed, ref = tmp_path / "killed", tmp_path / "ref"
    argv = ["sweep", "spec", str(spec_file), "--chunk", str(CHUNK), "--no-progress"]
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env |= {"JAX_PLATFORMS": "cpu", "PYTHONPATH": str(ROOT), "WALKNET_COMPILE_CACHE": "off"}
    child = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "walknet_jax.cli",
            "--cpu-devices",
            "1",
            *argv,
            "--out",
            str(killed),
        ],
        env=env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 300
        while not ((killed / E.STORE / "done").is_dir() and _done_chunks(killed) >= 2):
            assert child.poll() is None, child.stderr.read().decode()[-3000:]
            assert time.monotonic() < deadline, "the sweep did not start"
            time.sleep(0.005)
        child.send_signal(signal.SIGKILL)
        assert child.wait(timeout=30) == -signal.SIGKILL
    finally:
        child.kill()
    done = sweep_store.open_dataset(killed)["done"].values
    assert 2 * CHUNK <= done.sum() < done.size  # killed mid-sweep
    assert not (killed / "summary.csv").exists()
    assert cli.main(argv + ["--out", str(killed), "--resume"]) == 0
    assert cli.main(argv + ["--out", str(ref)]) == 0
    _identical(killed, ref)
    ds = sweep_store.open_dataset(ref)
    expected = SweepSpec(**KILL, records=records).record_mask()
    np.testing.assert_array_equal(ds["has_record"].values.astype(bool), expected)
    assert ("swinging" in ds) == (records != "none")


@pytest.fixture(scope="module")
def varied(tmp_path_factory):
    """Walking, standing (0 m/s), amputated and one diverging run (NaN body height), 6 s."""
    n = 8
    heights = [0.2] * n
    heights[5] = float("nan")
    spec = SweepSpec(
        name="varied",
        velocities=[],
        masks=["", "", "L2", "R3+L1", "", "", "R2", ""],
        seeds=1,
        duration=6.0,
        transient=2.0,
        sampling="list",
        axes=[
            Axis("velocity", (0.0, 0.15, 0.3, 0.45, 0.6, 0.3, 0.5, 0.75)),
            Axis("stance.body_height", tuple(heights)),
        ],
        allow_nonfinite=True,
        records="runs 0,1,2,3,4,5,7",
    )
    out = tmp_path_factory.mktemp("varied")
    return spec, out, E.run_spec(spec, out, chunk_size=4, progress=False)


def test_stored_summaries_equal_numpy_summaries_of_the_stored_records(varied):
    spec, out, res = varied
    ds = sweep_store.open_dataset(out)
    dt = float(ds["time"][0])
    kept = np.flatnonzero(ds["has_record"].values)
    assert kept.tolist() == [0, 1, 2, 3, 4, 5, 7] and res.records.startswith("runs ")
    assert np.isnan(ds["foot_x"].values[6]).all()  # run 6 kept its summary row only
    assert np.isfinite(ds["speed_mps"].values[6])
    for i in kept:
        row = ds.isel(run=i)
        ref = gait.summarize(
            row["swinging"].values,
            dt,
            leg_mask=legs.parse_mask(str(row["amputated"].values)),
            transient=spec.transient,
        )
        if bool(row["diverged"]):
            assert i == 5 and ds["gait_class"].values[i] == "undefined"
            assert all(np.isnan(row[c]) for c in SWING_COLUMNS if c != "n_steps")
            continue
        for c in SWING_COLUMNS:
            np.testing.assert_allclose(row[c].values, ref[c], rtol=1e-5, atol=1e-6, err_msg=c)
        assert str(row["gait_class"].values) == ref["gait_class"]
        assert str(row["gait_class_delay"].values) == ref["gait_class_delay"]
        # Speed from the stored pose samples (every pose_stride samples) within 2 mm/s.
        t, x = ds["pose_time"].values, row["x"].values
        k = np.searchsorted(t, spec.transient - 1e-9)
        speed = (x[-1] - x[k]) / (t[-1] - t[k])
        assert abs(float(row["speed_mps"]) - speed) < 2e-3, (i, float(row["speed_mps"]), speed)
    assert ds["gait_class"].values[0] == "standing"  # 0 m/s: no step cycle
    assert res.summary.dtypes["tcs"] == np.float32 and res.summary["has_record"].sum() == 7


def test_summary_mode_keeps_no_time_axis_on_the_host():
    spec = SweepSpec(**KILL | {"seeds": 2}, records="none")
    n_t = spec.config().n_steps // spec.record_stride
    for res in E.iter_chunks(spec, spec.plan(), CHUNK, range(2)):
        arrays = [*res.summary.values(), res.start_phase, *res.records.values()]
        assert not res.records and max(a.ndim for a in arrays) <= 2
        assert all(n_t not in a.shape for a in arrays)


def test_hash_changes_only_where_the_stored_runs_do():
    small = SweepSpec(**KILL)
    same = [SweepSpec(**KILL, records=r) for r in ("all", "every 1", list(range(small.n_runs)))]
    assert {s.hash for s in same} == {small.hash}
    other = [SweepSpec(**KILL, records=r) for r in ("none", "every 2", "runs 1,2")]
    assert len({s.hash for s in other} | {small.hash}) == 4
    assert SweepSpec(**KILL, records="runs 2,1").hash == SweepSpec(**KILL, records=[1, 2]).hash


def test_default_keeps_few_records_from_100000_runs():
    small = SweepSpec(**KILL)
    assert small.record_mask().all()
    big = SweepSpec(name="big", velocities=np.linspace(0.05, 0.75, 200).tolist(), seeds=500)
    assert big.n_runs == sweep_records.ALL_BELOW
    mask = big.record_mask()
    runs = np.flatnonzero(mask)
    t = big.plan().table
    assert runs.size == sweep_records.MAX_DEFAULT and (t.loc[runs, "replicate"] == 0).all()
    v = np.sort(t["velocity"].unique())
    assert {v[0], v[100], v[-1]} <= set(t.loc[runs, "velocity"])  # slowest, middle, fastest
    assert big.hash != SweepSpec.from_dict(big.to_dict() | {"records": "all"}).hash
    assert sweep_records.canonical(mask).startswith("runs ")


@pytest.mark.parametrize(
    ("records", "match"),
    [
        ("some", r"SweepSpec.records: must be 'none', 'all', 'every K'"),
        ("every 0", r"SweepSpec.records: 'every K' needs K ≥ 1"),
        ("runs 3,84", r"SweepSpec.records: run 84 is out of range: the sweep has runs 0..83"),
        ([1, -2], r"SweepSpec.records: a run list must hold integers ≥ 0"),
    ],
)
def test_bad_records_choice_is_one_line_before_compiling(records, match, tmp_path, capsys):
    before = E.compile_count()
    with pytest.raises(SpecError, match=match):
        SweepSpec(**KILL, records=records)
    if isinstance(records, str):
        spec_file = _spec_file(tmp_path, "all")
        with pytest.raises(SystemExit, match="error: " + match):
            cli.main(["sweep", "spec", str(spec_file), "--records", records, "--out", "x"])
    assert E.compile_count() == before


def test_writer_raises_its_error_and_drops_later_items():
    seen = []

    def write(item):
        if item == 2:
            raise OSError("disk full")

    writer = ChunkWriter(write, seen.append, max_pending=1)
    with pytest.raises(OSError, match="disk full"):
        for item in range(6):
            writer.put(item)
            time.sleep(0.01)
        writer.close()
    assert seen == [0, 1]


def test_large_parts_written_by_worker_processes_are_the_inline_bytes(tmp_path):
    n = sweep_writer.POOL_ROWS
    rng = np.random.default_rng(0)
    frame = pd.DataFrame(
        {
            "run": np.arange(n),
            "amputated": np.where(rng.uniform(size=n) < 0.5, "", "L2"),
            "tcs": np.where(rng.uniform(size=n) < 0.1, np.nan, rng.uniform(size=n)).astype("f4"),
            "fell": rng.uniform(size=n) < 0.5,
        }
    )
    inline, pooled = tmp_path / "inline", tmp_path / "pooled"
    inline.mkdir(), pooled.mkdir()
    sweep_writer.write_part(inline, 3, frame)
    parts = sweep_writer.PartWriter(pooled, workers=2)
    future = parts.submit(3, frame)
    assert future is not None  # a worker process writes it
    future.result()
    parts.close()
    name = Path(sweep_writer.PARTS) / "000003.csv"
    assert (pooled / name).read_bytes() == (inline / name).read_bytes()


CACHE_CHILD = """
import json, os, sys
import jax
from walknet_jax.cli import compile_cache
got = compile_cache.enable(sys.argv[1] if len(sys.argv) > 1 else None)
print(json.dumps([None if got is None else str(got), jax.config.jax_compilation_cache_dir]))
"""


def test_compile_cache_directory_and_switches(tmp_path):
    def child(*args, **env):
        base = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
        base |= {"JAX_PLATFORMS": "cpu", "PYTHONPATH": str(ROOT), "HOME": str(tmp_path)}
        base.pop("XDG_CACHE_HOME", None)
        proc = subprocess.run(
            [sys.executable, "-c", CACHE_CHILD, *args],
            env=base | env,
            capture_output=True,
            text=True,
            check=True,
        )
        return json.loads(proc.stdout.strip().splitlines()[-1])

    default = str(tmp_path / ".cache" / "walknet_jax" / "xla")
    assert child() == [default, default] and Path(default).is_dir()
    assert child(WALKNET_COMPILE_CACHE=str(tmp_path / "c")) == [str(tmp_path / "c")] * 2
    assert child(WALKNET_COMPILE_CACHE="off") == [None, None]
    mine = str(tmp_path / "mine")
    assert child(JAX_COMPILATION_CACHE_DIR=mine) == [None, mine]  # the user's choice stands
