"""Gait figures: labelled axes with units, one bar set per leg, PNG files written."""

import matplotlib

matplotlib.use("Agg")

import re

import numpy as np
import pytest
from matplotlib.figure import Figure

from walknet_jax.analysis import gait, plots

DT = 0.01
UNIT = re.compile(r"\((s|m|m/s|–|count|cycles)\)")


def ideal(phases, period_n, swing_n, t_n=2000):
    i = np.arange(t_n)[:, None]
    off = np.round(np.asarray(phases) * period_n).astype(int)[None, :]
    return (np.mod(i - off, period_n) < swing_n).astype(np.int8)


TRIPOD = ideal(gait.TRIPOD_PATTERN, 100, 50)


def labelled(ax, y=True):
    assert UNIT.search(ax.get_xlabel()), ax.get_xlabel()
    if y:
        assert UNIT.search(ax.get_ylabel()), ax.get_ylabel()


def swing_sets(ax):
    return {c.get_gid(): c for c in ax.collections if (c.get_gid() or "").startswith("swing_")}


def test_footfall_diagram(tmp_path):
    path = tmp_path / "sub" / "footfall.png"
    fig = plots.footfall_diagram(TRIPOD, DT, t_start=2.0, t_end=5.0, title="tripod", path=path)
    assert isinstance(fig, Figure) and path.stat().st_size > 1000
    ax = fig.axes[0]
    assert ax.get_xlabel() == "time (s)" and ax.get_ylabel().startswith("leg")
    sets = swing_sets(ax)
    assert sorted(sets) == sorted(f"swing_{n}" for n in gait.LEG_NAMES)
    # 3 s window of a 1 s period: 3 swings per leg (maybe a 4th clipped at an edge).
    assert all(len(c.get_paths()) in (3, 4) for c in sets.values())
    order = sorted(zip(ax.get_yticks(), (t.get_text() for t in ax.get_yticklabels())))
    assert [name for _, name in order][::-1] == list(gait.LEG_NAMES)  # top to bottom
    assert ax.get_xlim() == pytest.approx((2.0, 5.0))


def test_footfall_row_order_and_absent_leg():
    mask = np.ones(6)
    mask[1] = 0
    fig = plots.footfall_diagram(TRIPOD, DT, leg_mask=mask)
    ax = fig.axes[0]
    ticks = {t.get_text(): y for t, y in zip(ax.get_yticklabels(), ax.get_yticks())}
    assert ticks["L1"] > ticks["L3"] > ticks["R1"] > ticks["R3"]  # L1 on top, R3 at the bottom
    assert "L2 (absent)" in ticks
    sets = swing_sets(ax)
    assert len(sets) == 6 and len(sets["swing_L2"].get_paths()) == 0
    assert len(sets["swing_L1"].get_paths()) == 20  # onsets at 1..19 s plus the initial swing


def test_delay31_vs_period(tmp_path):
    period = np.array([0.6, 0.9, 1.2, 2.0, np.nan])
    delay = np.array([0.6, 0.6, 0.4, 0.6, 0.3])
    path = tmp_path / "d31.png"
    fig = plots.delay31_vs_period(period, delay, delay_sd=0.05 * np.ones(5), path=path)
    assert path.exists()
    ax = fig.axes[0]
    labelled(ax)
    assert ax.get_xlim()[0] == 0.0 and ax.get_ylim()[1] >= ax.get_xlim()[1]
    texts = {t.get_text() for t in ax.texts}
    assert {"wave", "tetrapod", "tripod", "delay = period"} <= texts
    fig = plots.delay31_vs_period(period, delay, labels=list("aabbb"))
    assert len(fig.axes[0].get_legend().get_texts()) == 2
    fig = plots.delay31_vs_period(period, delay, color=[0.1, 0.2, 0.3, 0.4, 0.5])
    assert len(fig.axes) == 2 and fig.axes[1].get_ylabel() == "commanded velocity (m/s)"


def test_continuum_map(tmp_path):
    import pandas as pd

    rng = np.random.default_rng(0)
    v = np.repeat([0.1, 0.2, 0.3], 4)
    df = pd.DataFrame({k: rng.uniform(size=12) for k in plots.CONTINUUM_METRICS})
    df.loc[0, "tcs"] = np.nan
    path = tmp_path / "continuum.png"
    fig = plots.continuum_map(v, df, path=path)
    assert path.exists()
    used = [ax for ax in fig.axes if ax.axison]
    assert len(used) == len(plots.CONTINUUM_METRICS)
    for ax in used:
        labelled(ax)
        assert ax.get_xlabel() == "commanded velocity (m/s)"
    fig = plots.continuum_map(v, {"period_s": v * 0 + 1.0, "my_len_m": v})
    assert [ax.get_ylabel() for ax in fig.axes[:2]] == ["step period (s)", "my len (m)"]
    with pytest.raises(ValueError):
        plots.continuum_map(v, {})
    with pytest.raises(ValueError):
        plots.continuum_map(v, {"duty": np.ones(3)})


@pytest.mark.parametrize("polar", [False, True])
def test_phase_histograms(tmp_path, polar):
    ph = gait.relative_phases(TRIPOD, DT)
    path = tmp_path / f"phase_{polar}.png"
    fig = plots.phase_histograms(ph, path=path, polar=polar)
    assert path.exists() and len(fig.axes) == 6
    for ax in fig.axes:
        labelled(ax)
    assert [ax.get_title() for ax in fig.axes] == list(gait.LEG_NAMES)
    if not polar:
        heights = [p.get_height() for p in fig.axes[1].patches]  # L2: all onsets at phase 0.5
        assert heights[10] == len(ph[1]) and sum(heights) == len(ph[1])
    fig = plots.phase_histograms({"L2": ph[1]})
    assert len(fig.axes) == 6


def test_legs_down_histogram(tmp_path):
    h1 = gait.legs_down_histogram(TRIPOD, DT)
    h2 = np.array([0, 0, 0, 0, 0.2, 0.8, 0])
    path = tmp_path / "legs.png"
    fig = plots.legs_down_histogram(np.stack([h1, h2]), labels=["tripod", "wave"], path=path)
    assert path.exists()
    ax = fig.axes[0]
    labelled(ax)
    assert len(ax.patches) == 14 and len(ax.get_legend().get_texts()) == 2
    with pytest.raises(ValueError):
        plots.legs_down_histogram(np.ones(5))


def test_draw_into_existing_axes():
    fig = Figure()
    axes = fig.subplots(1, 2)
    out = plots.footfall_diagram(TRIPOD, DT, ax=axes[0])
    plots.legs_down_histogram(gait.legs_down_histogram(TRIPOD, DT), ax=axes[1])
    assert out is fig and axes[1].get_xlabel() == "legs in stance (count)"


def test_metric_label_units():
    assert plots.metric_label("duty") == "duty factor (–)"
    assert plots.metric_label("foo_mps") == "foo (m/s)"
    assert plots.metric_label("bar") == "bar (–)"
