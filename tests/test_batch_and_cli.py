"""vmap over ≥ 1024 configurations, per-run determinism, the CLI, and README ↔ CI consistency."""

import json
import re
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from walknet_jax import cli, legs, presets, rollout, sweep
from walknet_jax.types import Config

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_vmap_over_1024_configurations_matches_single_runs():
    params = presets.get_preset("tuned")
    n = 1024
    batched, table = sweep.grid(params, np.linspace(0.05, 0.6, 256), 4, seed=3)
    cfg = Config(duration=2.0)
    rec = sweep.run_batched(batched, cfg, chunk_size=n, progress=False, seed=3)
    assert rec.swinging.shape == (n, 200, 6)
    assert np.all(np.isfinite(rec.x))
    # Body displacement follows each run's own velocity.
    v = table["velocity"].to_numpy()
    assert np.corrcoef(rec.x[:, -1], v)[0, 1] > 0.99
    # A run gives the same result alone as inside the batch (and inside another chunking).
    for i in (0, 517, 1023):
        one = jax.tree_util.tree_map(lambda x, i=i: x[i], batched)
        single = rollout.rollout(one, cfg, jax.random.fold_in(jax.random.key(3), i))
        np.testing.assert_allclose(np.asarray(single.x), rec.x[i], atol=1e-5)
        np.testing.assert_array_equal(np.asarray(single.swinging), rec.swinging[i])
    rec7 = sweep.run_batched(batched, cfg, chunk_size=7, progress=False, seed=3)
    np.testing.assert_array_equal(rec7.swinging, rec.swinging)


def test_grid_validation_errors():
    params = presets.get_preset("tuned")
    with pytest.raises(ValueError, match="finite"):
        sweep.grid(params, [0.1, float("nan")], 1)
    with pytest.raises(ValueError, match="velocity must lie"):
        sweep.grid(params, [5.0], 1)
    with pytest.raises(ValueError, match="seeds"):
        sweep.grid(params, [0.1], 0)
    with pytest.raises(ValueError, match="start:stop:count"):
        sweep.parse_values("0.1:0.2")
    with pytest.raises(ValueError, match="unknown leg"):
        legs.parse_mask("L4")
    with pytest.raises(ValueError, match="unknown preset"):
        presets.get_preset("nope")


def test_cli_run_writes_outputs(tmp_path):
    out = tmp_path / "run"
    assert (
        cli.main(
            [
                "run",
                "--velocity",
                "0.4",
                "--duration",
                "15",
                "--transient",
                "5",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "period_s",
        "swing_s",
        "stance_s",
        "duty",
        "delay31_s",
        "phase_R1",
        "tcs",
        "frac_3down",
        "frac_4down",
        "frac_5down",
        "speed_mps",
        "fell",
        "diverged",
    ):
        assert key in summary
    assert summary["velocity"] == pytest.approx(0.4)
    assert summary["speed_mps"] == pytest.approx(0.4, rel=0.4)
    assert (out / "footfall.png").stat().st_size > 10_000
    ds = xr.open_zarr(out / "run.zarr")
    assert ds["swinging"].shape == (1, 1500, 6)
    assert ds["foot_x"].attrs["units"] == "m"
    assert ds.attrs["preset"] == "tuned" and "git_sha" in ds.attrs and "config" in ds.attrs


def test_cli_sweep_velocity_writes_dataset_and_figures(tmp_path):
    out = tmp_path / "sweep"
    assert (
        cli.main(
            [
                "sweep",
                "velocity",
                "--velocities",
                "0.1,0.5",
                "--seeds",
                "2",
                "--duration",
                "15",
                "--transient",
                "5",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    table = pd.read_csv(out / "summary.csv")
    required = [
        "run",
        "preset",
        "velocity",
        "seed",
        "amputated",
        "period_s",
        "swing_s",
        "stance_s",
        "duty",
        "delay31_s",
        "delay32_s",
        "delay21_s",
        "phase_L2",
        "phase_L3",
        "phase_R1",
        "phase_R2",
        "phase_R3",
        "tcs",
        "frac_3down",
        "frac_4down",
        "frac_5down",
        "speed_mps",
        "fell",
        "diverged",
    ]
    assert [c for c in required if c not in table.columns] == []
    assert len(table) == 4
    assert table.groupby("velocity")["period_s"].median().is_monotonic_decreasing
    for name in ("continuum.png", "delay31_vs_period.png", "dataset.zarr"):
        assert (out / name).exists()
    assert len(list(out.glob("footfall_v*.png"))) == 2


@pytest.mark.slow
def test_cli_sweep_amputation_matrix(tmp_path):
    out = tmp_path / "amp"
    assert (
        cli.main(
            [
                "sweep",
                "amputation",
                "--masks",
                "L2,R3,L2+R3",
                "--velocities",
                "0.2",
                "--seeds",
                "1",
                "--duration",
                "12",
                "--transient",
                "4",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    matrix = pd.read_csv(out / "walk_matrix.csv", index_col=0)
    assert set(matrix.index.astype(str)) == {"L2", "R3", "L2+R3"}
    assert (out / "amputation_matrix.png").exists()


def test_cli_rejects_bad_input(capsys):
    with pytest.raises(SystemExit):
        cli.main(["sweep", "velocity", "--velocities", "0.1,nan", "--no-progress"])
    with pytest.raises(SystemExit):
        cli.main(["run", "--duration", "-1"])
    with pytest.raises(SystemExit):
        cli.main(["run", "--preset", "unknown"])


def test_cli_help_lists_presets():
    result = subprocess.run(
        [sys.executable, "-m", "walknet_jax.cli", "run", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "seed2013" in result.stdout and "tuned" in result.stdout


def test_readme_test_command_is_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```(?:bash|sh)?\n(.*?)```", readme, flags=re.DOTALL)
    commands = [line.strip() for block in blocks[:2] for line in block.splitlines() if line.strip()]
    assert len(commands) == 2, commands
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[1] in ci
    assert "walknet sweep velocity" in commands[0]


def test_cli_bench_prints_one_json_object(capsys, tmp_path):
    assert (
        cli.main(
            [
                "bench",
                "--batch",
                "8",
                "--duration",
                "0.2",
                "--json",
                "--plot",
                str(tmp_path / "bench.png"),
            ]
        )
        == 0
    )
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["batch"] == 8 and result["device"] and result["env_steps_per_s"] > 0
    assert (tmp_path / "bench.png").exists()


def test_cli_scenario_list_names_every_behaviour_of_section_4(capsys):
    from walknet_jax import scenarios

    assert cli.main(["scenario", "--list"]) == 0
    listed = [line.split()[0] for line in capsys.readouterr().out.strip().splitlines()]
    expected = [
        "backward",
        "standing",
        "curve",
        "disturbance",
        "random-start",
        "amputation",
        "rule6",
        "searching",
        "levator-reflex",
        "obstacle",
    ]
    assert listed == expected
    assert [sc.name for sc in scenarios.all_scenarios()] == expected
    with pytest.raises(SystemExit, match="unknown scenario 'nope'.*backward"):
        cli.main(["scenario", "nope"])
