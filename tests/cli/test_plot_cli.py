"""``walknet plot``: every kind drawn from a small sweep store, axes labelled from its units."""

import matplotlib

matplotlib.use("Agg")

import argparse

import numpy as np
import pytest

from walknet_jax import cli
from walknet_jax.analysis import dataset_plots as dp
from walknet_jax.cli import plot as plot_cli
from walknet_jax.sweep import engine as sweep_engine
from walknet_jax.sweep.spec import SweepSpec

SPEC = SweepSpec(
    name="plot_test",
    duration=5.0,
    transient=1.0,
    velocities=(0.2, 0.5),
    masks=("", "L2"),
    seeds=1,
    axes=({"path": "rules.r2_start", "values": [0.25, 0.3], "units": "s"},),
)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    out = tmp_path_factory.mktemp("plot_store")
    sweep_engine.run_spec(SPEC, out, progress=False)
    return out


def args_for(store, **kw):
    parser = argparse.ArgumentParser()
    plot_cli.add_parser(parser.add_subparsers())
    argv = ["plot", str(store)] + [t for k, v in kw.items() for t in (f"--{k}", str(v))]
    return parser.parse_args(argv)


def test_the_store_carries_the_axis_units(store):
    ds = dp.open_store(store)
    assert ds["rules_r2_start"].attrs["units"] == "s"
    assert ds["velocity"].attrs["units"] == "m/s"
    assert ds["delay31_chain_s"].attrs["units"] == "s"
    assert dp.axis_names(ds) == ["amputated", "config", "replicate", "rules_r2_start", "seed",
                                 "velocity"]  # fmt: skip


@pytest.mark.parametrize(
    "kind, extra",
    [
        ("map", {"x": "velocity", "y": "rules_r2_start", "color": "tcs"}),
        ("map", {"x": "rules_r2_start", "color": "period_s"}),
        ("footfall", {"run": 5}),
        ("delay31", {"where": 'amputated == ""', "color": "velocity"}),
        ("amputation", {"x": "velocity"}),
    ],
)
def test_each_kind_writes_a_figure(store, tmp_path, kind, extra):
    out = tmp_path / f"{kind}.png"
    argv = ["plot", str(store), "--kind", kind, "--out", str(out)]
    argv += [t for k, v in extra.items() for t in (f"--{k}", str(v))]
    assert cli.main(argv) == 0
    assert out.stat().st_size > 5_000


def test_labels_come_from_the_store_units(store):
    fig = plot_cli.figure(args_for(store, kind="map", x="velocity", y="rules_r2_start"))
    ax = fig.axes[0]
    assert ax.get_xlabel() == "commanded velocity (m/s)"
    assert ax.get_ylabel() == "rules.r2_start (s)"
    assert fig.axes[1].get_ylabel() == "tripod coordination strength (–)"  # colour bar
    # 2 velocities x 2 windows, 2 masks per cell: the cell is the median of its two runs.
    table = dp.run_table(dp.open_store(store))
    cell = table[(table.velocity == 0.5) & (table.rules_r2_start == 0.3)]["tcs"].median()
    image = ax.images[0].get_array()
    assert image.shape == (2, 2) and image[1, 1] == pytest.approx(cell, nan_ok=True)
    # Another unit in the store gives another label: nothing is hard-coded.
    ds = dp.open_store(store)
    ds["velocity"].attrs["units"] = "km/h"
    ds["period_s"].attrs["units"] = "ms"
    assert dp.label(ds, "velocity") == "commanded velocity (km/h)"
    fig = dp.delay31_figure(ds, dp.run_table(ds))
    assert fig.axes[0].get_xlabel() == "step period (ms)"
    assert fig.axes[0].get_ylabel() == "delay 3-1 via the middle leg (s)"
    assert fig.axes[1].get_ylabel() == "commanded velocity (km/h)"


def test_footfall_shows_the_run_record(store):
    ds = dp.open_store(store)
    fig = dp.footfall_figure(ds, 5, t_start=1.0, t_end=5.0)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "time (s)" and ax.get_xlim() == pytest.approx((1.0, 5.0))
    sw = ds["swinging"].sel(run=5).values[100:500]  # samples 1.0 s .. 5.0 s
    onsets = {k: int(np.sum(np.diff(sw[:, k].astype(int)) == 1)) for k in range(6)}
    bars = {c.get_gid(): len(c.get_paths()) for c in ax.collections if c.get_gid()}
    for k, leg in enumerate(("L1", "L2", "L3", "R1", "R2", "R3")):
        assert abs(bars[f"swing_{leg}"] - onsets[k]) <= 1  # a swing cut at the window's start
    assert "velocity = 0.2 m/s" in ax.get_title() or "velocity = 0.5 m/s" in ax.get_title()


def test_amputation_walk_fraction_is_per_cell(store):
    fig = plot_cli.figure(args_for(store, kind="amputation", x="rules_r2_start"))
    ax = fig.axes[0]
    assert ax.get_ylabel() == "amputated legs" and ax.get_xlabel() == "rules.r2_start (s)"
    assert [t.get_text() for t in ax.get_yticklabels()] == ["intact", "L2"]
    table = dp.with_walks(dp.run_table(dp.open_store(store)))
    want = table.groupby(["amputated", "rules_r2_start"])["walks"].mean().unstack().to_numpy()
    np.testing.assert_allclose(ax.images[0].get_array(), want)
    assert fig.axes[1].get_ylabel() == "fraction of runs that walk (–)"


def test_where_selects_runs(store):
    fig = plot_cli.figure(args_for(store, kind="delay31", where='amputated == "L2"'))
    assert "4 runs" in fig.axes[0].get_title()


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"x": "nope"}, r"unknown --x 'nope': axes of this store are amputated, .*velocity; "),
        ({"color": "speed"}, "unknown --color 'speed'"),
        ({"where": 'amputated == "R9"'}, "selects none of the 8 runs"),
        ({"where": "nope > 1"}, "--where 'nope > 1': UndefinedVariableError"),
        ({"color": "gait_class"}, "--color 'gait_class' is not numeric"),
        ({"kind": "footfall", "run": 99}, r"--run 99 is not in this store \(runs 0–7\)"),
        ({"kind": "footfall", "time": "3:1"}, "--time needs 0 ≤ START < END"),
    ],
)
def test_bad_input_gets_one_line_errors(store, kw, message):
    with pytest.raises(dp.PlotError, match=message):
        plot_cli.figure(args_for(store, **kw))


def test_missing_store_and_missing_record(store, tmp_path):
    with pytest.raises(SystemExit, match="no sweep store"):
        cli.main(["plot", str(tmp_path)])
    ds = dp.open_store(store)
    ds["has_record"] = ("run", np.r_[np.ones(4), np.zeros(4)].astype(np.uint8))
    dp.footfall_figure(ds, 3)  # recorded: drawn
    with pytest.raises(dp.PlotError, match="run 6 has no swing record.*--records"):
        dp.footfall_figure(ds, 6)
