"""Figures from a stored sweep (xarray / zarr): any swept axis, any summary metric.

A sweep store (``DIR/dataset.zarr`` of ``walknet sweep …``, ``DIR/run.zarr`` of ``walknet run``)
holds one row per run: the swept axes (``velocity``, ``amputated``, ``seed``, one column per
``SweepSpec`` axis) and the summary metrics (docs/design.md §6.1), each with its ``units``
attribute, plus the runs' swing records. These functions turn such a store into the figures of
:mod:`walknet_jax.analysis.plots` for any choice of axes, labelling every axis from the store's own
units (``'1'`` is drawn as ``(–)``). ``walknet plot`` (:mod:`walknet_jax.cli.plot`) is their command
line.

Kinds: ``map`` (a metric against one axis, or a heat map over two axes), ``footfall`` (one run's
swing record, seed Fig. 2), ``delay31`` (delay 3-1 against period, seed Fig. 6) and
``amputation`` (amputation mask × an axis). Runs of an unfinished engine store (``done`` = 0)
are left out.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr
from matplotlib.figure import Figure

from walknet_jax import legs
from walknet_jax.analysis import plots
from walknet_jax.sweep.spec import Axis

#: Most distinct values per axis drawn as heat-map cells; more (random sampling) → a scatter.
MAX_CELLS = 40
#: Descriptions of the run-table columns that are not summary metrics.
NAMES = {
    "velocity": "commanded velocity",
    "amputated": "amputated legs",
    "seed": "start-posture seed",
    "replicate": "start-posture replicate",
    "config": "configuration",
    "walks": "fraction of runs that walk",
    "delay31_chain_s": "delay 3-1 via the middle leg",
    "n_steps": "complete step cycles",
}
#: Run-table columns that describe a run's place in a store without summary long names.
KNOWN_AXES = ("velocity", "amputated", "seed")


class PlotError(ValueError):
    """The store cannot give the figure asked for; the message says why in one line."""


def open_store(path: str | Path) -> xr.Dataset:
    """The Dataset of a sweep directory (``dataset.zarr`` or ``run.zarr`` in it) or store path."""
    path = Path(path)
    candidates = [path] if path.suffix == ".zarr" else [path / "dataset.zarr", path / "run.zarr"]
    for store in candidates:
        if store.is_dir():
            return xr.open_zarr(store, consolidated=None)
    raise PlotError(f"{path}: no sweep store (looked for {', '.join(map(str, candidates))})")


def run_table(ds: xr.Dataset) -> pd.DataFrame:
    """One row per finished run (index ``run``): every variable of dims ``(run,)``."""
    names = [k for k, v in ds.data_vars.items() if v.dims == ("run",)]
    table = ds[names].to_dataframe()
    for col in table.columns:
        if table[col].dtype.kind in "SU" or table[col].dtype == object:
            table[col] = table[col].astype(str)
    return table[table["done"] > 0] if "done" in table else table


def unit(ds: xr.Dataset, name: str) -> str:
    """The store's unit of ``name`` (``'–'`` for dimensionless ``'1'``; ``''`` if none)."""
    if name == "walks":
        return "–"
    units = str(ds[name].attrs.get("units", "")) if name in ds.variables else ""
    return "–" if units == "1" else units


def axis_names(ds: xr.Dataset) -> list[str]:
    """The swept axes of a store: its ``(run,)`` variables that are not summary metrics."""
    per_run = [k for k, v in ds.data_vars.items() if v.dims == ("run",)]
    summary = [k for k in per_run if str(ds[k].attrs.get("long_name", "")).startswith("summary")]
    if not summary:  # a store of records_to_dataset: no long names on the summary
        return [k for k in KNOWN_AXES if k in per_run]
    return [k for k in per_run if k not in summary and k not in ("done", "has_record")]


def _spec_paths(ds: xr.Dataset) -> dict:
    """Column → Params path (``'rules.gain[2]'``) of the axes of an engine store's spec."""
    try:
        axes = json.loads(ds.attrs.get("spec", "{}")).get("axes", [])
    except (TypeError, ValueError):
        return {}
    return {Axis(a["path"], name=a.get("name")).column: a["path"] for a in axes if "path" in a}


def label(ds: xr.Dataset, name: str) -> str:
    """Axis label: a description of ``name`` and, for numbers, the store's unit in brackets."""
    text = plots.METRIC_LABELS.get(name, "").rsplit(" (", 1)[0] or NAMES.get(name)
    if name.startswith("phase_") and name[6:] in legs.LEG_NAMES:
        text = f"swing-onset phase of {name[6:]} rel. L1"
    long_name = str(ds[name].attrs.get("long_name", "")) if name in ds.variables else ""
    text = text or _spec_paths(ds).get(name)
    text = text or (long_name if long_name and ":" not in long_name else name.replace("_", " "))
    numeric = name == "walks" or (name in ds.variables and ds[name].dtype.kind in "fiub")
    units = unit(ds, name)
    return f"{text} ({units})" if numeric and units else text


def check_columns(ds: xr.Dataset, table: pd.DataFrame, **columns: str | None) -> None:
    """Raise :class:`PlotError` for a ``--flag`` naming a column the store does not have."""
    axes = axis_names(ds)
    metrics = [c for c in table.columns if c not in axes and c not in ("done", "has_record")]
    for flag, name in columns.items():
        if name is not None and name not in table.columns and name != "walks":
            raise PlotError(
                f"unknown --{flag} {name!r}: axes of this store are {', '.join(axes)}; "
                f"metrics are {', '.join(metrics)}"
            )


def check_numeric(table: pd.DataFrame, flag: str, name: str) -> None:
    """Raise :class:`PlotError` unless column ``name`` holds numbers."""
    if name != "walks" and table[name].dtype.kind not in "fiub":
        raise PlotError(f"--{flag} {name!r} is not numeric (values like {table[name].iloc[0]!r})")


def select(table: pd.DataFrame, where: str | None) -> pd.DataFrame:
    """Runs that satisfy the pandas query ``where`` (e.g. ``'amputated == "L2"'``)."""
    if not where:
        return table
    try:
        chosen = table.query(where, engine="python")
    except (NameError, SyntaxError, TypeError, ValueError, KeyError, AttributeError) as err:
        raise PlotError(f"--where {where!r}: {type(err).__name__}: {err}") from None
    if chosen.empty:
        raise PlotError(f"--where {where!r} selects none of the {len(table)} runs")
    return chosen


def with_walks(table: pd.DataFrame) -> pd.DataFrame:
    """``table`` plus ``walks``: no fall and a body speed above half the commanded velocity."""
    walks = (table["fell"] == 0) & (table["speed_mps"] > 0.5 * table["velocity"].abs())
    return table.assign(walks=walks.astype(float))


def _values(table: pd.DataFrame, name: str) -> tuple[np.ndarray, list | None]:
    """Plot positions of a column and its category names (None for a numeric column)."""
    col = table[name]
    if col.dtype.kind in "fiub":
        return col.to_numpy(float), None
    cats = sorted(col.unique(), key=lambda c: (len(c), c))
    return col.map({c: i for i, c in enumerate(cats)}).to_numpy(float), cats


def _ticks(ax, which: str, cats) -> None:
    if cats is not None:
        names = [c if c else "intact" for c in cats]
        (ax.set_xticks if which == "x" else ax.set_yticks)(range(len(cats)), names)


def _cells(values: pd.Series) -> list:
    return sorted(values.unique(), key=lambda c: (isinstance(c, str) and len(c), c))


def heat_map(table, x, y, color, labels: dict, *, title=None) -> Figure:
    """Median of ``color`` (for 0/1 metrics: the mean, a fraction in [0, 1]) over the runs of
    each ``(x, y)`` cell, with the value written in each cell of small grids."""
    fraction = table[color].dtype.kind in "bu" or color in ("walks", "fell", "diverged")
    agg = "mean" if fraction else "median"
    grid = table.pivot_table(index=y, columns=x, values=color, aggfunc=agg, dropna=False)
    grid = grid.reindex(index=_cells(table[y]), columns=_cells(table[x]))
    ny, nx = grid.shape
    fig = Figure(figsize=(max(5.0, 2.6 + 0.5 * nx), max(3.4, 1.8 + 0.32 * ny)))
    fig.set_layout_engine("constrained")
    ax = fig.add_subplot()
    values = np.ma.masked_invalid(grid.to_numpy(float))
    limits = {"vmin": 0.0, "vmax": 1.0} if fraction else {}
    image = ax.imshow(values, aspect="auto", origin="lower", cmap="viridis", **limits)
    if nx * ny <= 150:
        for (i, j), v in np.ndenumerate(values.filled(np.nan)):
            if np.isfinite(v):
                shade = "k" if image.norm(v) > 0.6 else "w"
                ax.text(j, i, f"{v:.2g}", ha="center", va="center", fontsize=6, color=shade)
    fmt = lambda v: (v or "intact") if isinstance(v, str) else f"{v:.3g}"
    ax.set_xticks(range(nx), [fmt(v) for v in grid.columns], rotation=90, fontsize=7)
    ax.set_yticks(range(ny), [fmt(v) for v in grid.index], fontsize=7)
    ax.set_xlabel(labels[x])
    ax.set_ylabel(labels[y])
    fig.colorbar(image, ax=ax, label=labels[color])
    per_cell = "fraction" if fraction else "median"
    ax.set_title(title or f"{per_cell} per cell, {len(table)} runs", fontsize=9)
    return fig


def scatter_map(table, x, color, labels: dict, *, y=None, title=None) -> Figure:
    """``color`` against ``x`` (runs and the median per ``x``), or ``y`` against ``x``
    coloured by ``color`` when ``y`` is given."""
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    xs, x_cats = _values(table, x)
    if y is None:
        vals = table[color].to_numpy(float)
        ax.scatter(xs, vals, s=12, alpha=0.5, color="tab:blue", label="runs")
        grid = np.unique(xs[np.isfinite(xs)])
        med = [np.nanmedian(vals[xs == u]) if np.isfinite(vals[xs == u]).any() else np.nan
               for u in grid]  # fmt: skip
        ax.plot(grid, med, "-o", color="k", ms=3, lw=1.5, label="median")
        ax.legend(fontsize=8)
        ax.set_ylabel(labels[color])
    else:
        ys, y_cats = _values(table, y)
        points = ax.scatter(xs, ys, s=14, c=table[color].to_numpy(float), cmap="viridis")
        fig.colorbar(points, ax=ax, label=labels[color])
        ax.set_ylabel(labels[y])
        _ticks(ax, "y", y_cats)
    _ticks(ax, "x", x_cats)
    ax.set_xlabel(labels[x])
    ax.set_title(title or f"{len(table)} runs", fontsize=9)
    return fig


def map_figure(ds, table, x, color, *, y=None, title=None) -> Figure:
    """A metric over one axis, or over two (heat map; a coloured scatter for > ``MAX_CELLS``
    distinct values per axis, e.g. random sampling)."""
    check_numeric(table, "color", color)
    labels = {name: label(ds, name) for name in (x, y, color) if name}
    small = y is not None and max(table[x].nunique(), table[y].nunique()) <= MAX_CELLS
    if small:
        return heat_map(table, x, y, color, labels, title=title)
    return scatter_map(table, x, color, labels, y=y, title=title)


def amputation_figure(ds, table, x="velocity", color="walks", *, title=None) -> Figure:
    """Heat map amputation mask × ``x`` of ``color`` (default: the fraction of runs that walk)."""
    if "amputated" not in table:
        raise PlotError("this store has no 'amputated' column: it is not an amputation sweep")
    check_numeric(table, "color", color)
    labels = {name: label(ds, name) for name in (x, "amputated", color)}
    return heat_map(table, x, "amputated", color, labels, title=title or "Walking after amputation")


def delay31_figure(ds, table, color="velocity", *, delay=None, title=None) -> Figure:
    """Delay 3-1 against step period with the seed-Fig. 6 gait regions, coloured by ``color``
    (a numeric column: colour bar; a category such as ``amputated``: one legend entry each)."""
    delay = delay or ("delay31_chain_s" if "delay31_chain_s" in table else "delay31_s")
    kw = {"title": title or f"Delay 3-1 vs period, {len(table)} runs"}
    if table[color].dtype.kind in "fiub":
        kw |= {"color": table[color].to_numpy(float), "color_label": label(ds, color)}
    else:
        kw["labels"] = [c or "intact" for c in table[color]]
    fig = plots.delay31_vs_period(table["period_s"], table[delay], **kw)
    fig.axes[0].set_xlabel(label(ds, "period_s"))
    fig.axes[0].set_ylabel(label(ds, delay))
    return fig


def footfall_figure(ds, run: int, *, t_start=None, t_end=None, title=None) -> Figure:
    """Footfall diagram of run ``run`` from the store's swing record (``has_record``, where the
    store has it, must be set for that run); default window: 10 s after the transient."""
    if run not in ds["run"].values:
        runs = ds["run"].values
        raise PlotError(f"--run {run} is not in this store (runs {runs.min()}–{runs.max()})")
    recorded = "swinging" in ds and ("has_record" not in ds or bool(ds["has_record"].sel(run=run)))
    if not recorded:
        raise PlotError(
            f"run {run} has no swing record in this store (a summaries-only sweep): re-run the "
            "sweep with --records to draw its footfall"
        )
    if "done" in ds and not bool(ds["done"].sel(run=run)):
        raise PlotError(f"run {run} is not finished in this store (resume the sweep first)")
    time = ds["time"].values
    dt = float(time[1] - time[0]) if time.size > 1 else float(time[0])
    if "leg_mask" in ds:
        mask = ds["leg_mask"].sel(run=run).values
    else:
        mask = legs.parse_mask(str(ds["amputated"].sel(run=run).values))
    t0 = float(ds.attrs.get("transient_s", 0.0)) if t_start is None else t_start
    t1 = min(t0 + 10.0, float(time[-1])) if t_end is None else t_end
    fig = plots.footfall_diagram(
        ds["swinging"].sel(run=run).values, dt, leg_mask=mask, t_start=t0, t_end=t1,
        title=title or f"run {run}: " + describe_run(ds, run),
    )  # fmt: skip
    fig.axes[0].set_xlabel(f"time ({ds['time'].attrs.get('units', 's')})")
    return fig


def describe_run(ds: xr.Dataset, run: int) -> str:
    """``velocity = 0.3 m/s, amputated = L2, …``: the swept values of one run."""
    parts = []
    for name in axis_names(ds):
        if name in ("config", "replicate"):
            continue
        value = ds[name].sel(run=run).values.item()
        text = f"{value:.4g}" if isinstance(value, float) else (str(value) or "intact")
        parts.append(f"{name} = {text}" + (f" {unit(ds, name)}" if unit(ds, name) != "–" else ""))
    return ", ".join(parts[:5])
