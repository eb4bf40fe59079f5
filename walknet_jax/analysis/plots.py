"""Gait figures (DESIGN §6): footfall diagram (seed Fig. 2), delay 3-1 vs period with gait regions
(seed Fig. 6), continuum maps over velocity sweeps, phase and legs-down histograms.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state, so they are
safe under the Agg backend, in threads and in long sweeps); every function returns the Figure and,
with ``path``, saves it as PNG at 150 dpi (parent folders are created). Every axis is labelled with
its unit; dimensionless quantities carry ``(–)``.

Gait regions of :func:`delay31_vs_period` (seed Fig. 6, after Graham 1972 Fig. 7): with a roughly
constant hind→front delay, the gait is set by the ratio r = delay 3-1 / period. Ideal ratios are
1 for the tripod (front leg lifts one period after the hind leg, the diagonal delay = period),
2/3 for the tetrapod and 1/3 for the 6-leg wave; the shaded wedges are bounded midway between
them: wave r < 1/2, tetrapod 1/2 ≤ r < 5/6, tripod 5/6 ≤ r ≤ 1 (``gait.WAVE_MAX_RATIO``,
``gait.TETRAPOD_MAX_RATIO``). Points above the diagonal mean the front leg skipped a step. For
jittered tripods the direct delay 3-1 (``delay31_s``) can flip between ~0 and ~period; the summary
column ``delay31_chain_s`` (hind → middle → front) avoids that and can be plotted instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from walknet_jax.analysis import gait
from walknet_jax.legs import LEG_NAMES, N_LEGS

DPI = 150
#: Axis labels (with units) of the summary metrics; unknown names get a unit from their suffix.
METRIC_LABELS = {
    "period_s": "step period (s)",
    "swing_s": "swing duration (s)",
    "stance_s": "stance duration (s)",
    "duty": "duty factor (–)",
    "tcs": "tripod coordination strength (–)",
    "frac_3down": "time with ≥3 legs down (–)",
    "frac_4down": "time with ≥4 legs down (–)",
    "frac_5down": "time with ≥5 legs down (–)",
    "delay31_s": "delay 3-1 (s)",
    "delay32_s": "delay 3-2 (s)",
    "delay21_s": "delay 2-1 (s)",
    "speed_mps": "body speed (m/s)",
    "stability_min_m": "min. stability margin (m)",
}
#: Default panels of :func:`continuum_map` when given a summary DataFrame.
CONTINUUM_METRICS = tuple(list(METRIC_LABELS)[:8])
REGION_COLORS = {"wave": "#cfe3f5", "tetrapod": "#d5efd0", "tripod": "#fbe0c4"}


def metric_label(name: str) -> str:
    """Axis label with unit for a summary column name (``'period_s'`` → ``'step period (s)'``)."""
    if name in METRIC_LABELS:
        return METRIC_LABELS[name]
    for suffix, unit in (("_mps", "m/s"), ("_s", "s"), ("_m", "m")):
        if name.endswith(suffix):
            return f"{name[: -len(suffix)].replace('_', ' ')} ({unit})"
    return f"{name.replace('_', ' ')} (–)"


def _axes(ax, figsize=(6.4, 4.0)):
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def _save(fig: Figure, path) -> Figure:
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=DPI)
    return fig


def footfall_diagram(
    swinging,
    dt,
    *,
    leg_mask=None,
    t_start=None,
    t_end=None,
    title=None,
    ax=None,
    path=None,
    order=LEG_NAMES,
) -> Figure:
    """Footfall diagram in the style of seed Fig. 2: black bars while a leg swings.

    Args:
        swinging: (T, 6) 0/1 swing record, leg order L1 L2 L3 R1 R2 R3; dt: sample interval (s).
        leg_mask: (6,) presence mask; absent legs get a grey hatched row and an empty bar set.
        t_start: start of the time window (s); default the start of the record.
        t_end: end of the time window (s); default the end of the record.
        title: axes title; ax: existing Axes to draw into; path: PNG file to write.
        order: leg names top to bottom (default L1 L2 L3 R1 R2 R3; pass
            ``('R1', 'R2', 'R3', 'L1', 'L2', 'L3')`` for right legs on top).

    Returns:
        The Figure. Each leg's bars are one ``broken_barh`` collection with ``gid='swing_<leg>'``.
    """
    sw = np.asarray(swinging, float) > 0.5
    mask = np.ones(N_LEGS, bool) if leg_mask is None else np.asarray(leg_mask, float) > 0.5
    t_n = sw.shape[0]
    i0 = 0 if t_start is None else int(np.clip(round(t_start / dt), 0, t_n))
    i1 = t_n if t_end is None else int(np.clip(round(t_end / dt), i0, t_n))
    fig, ax = _axes(ax, (8.0, 0.45 * len(order) + 1.2))
    ticks = []
    for row, name in enumerate(order):
        k, y = LEG_NAMES.index(name), len(order) - 1 - row
        d = np.diff(np.r_[0, (sw[i0:i1, k] & mask[k]).astype(np.int8), 0])
        a, b = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        bars = [((i0 + s) * dt, (e - s) * dt) for s, e in zip(a, b)]
        ax.broken_barh(bars, (y - 0.35, 0.7), facecolors="black", gid=f"swing_{name}")
        if not mask[k]:
            ax.axhspan(y - 0.4, y + 0.4, facecolor="0.92", edgecolor="0.6", hatch="//", zorder=0)
        ticks.append(name if mask[k] else f"{name} (absent)")
    ax.set_yticks(range(len(order))[::-1], ticks)
    ax.set_ylim(-0.6, len(order) - 0.4)
    ax.set_xlim(i0 * dt, max(i1, i0 + 1) * dt)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("leg (black = swing)")
    ax.set_title(title or "Footfall diagram")
    return _save(fig, path)


def _gait_regions(ax, xmax: float) -> None:
    """Wave / tetrapod / tripod wedges of the delay-3-1–period plane (ratio bounds of
    ``gait.py``), their ideal ratios 1/3, 2/3, 1 as lines, and the names (seed Fig. 6)."""
    grid = np.linspace(0.0, xmax, 50)
    bounds = {
        "wave": (0.0, gait.WAVE_MAX_RATIO),
        "tetrapod": (gait.WAVE_MAX_RATIO, gait.TETRAPOD_MAX_RATIO),
        "tripod": (gait.TETRAPOD_MAX_RATIO, 1.0),
    }
    ideal = {"wave": 1 / 3, "tetrapod": 2 / 3, "tripod": 1.0}
    for name, (lo, hi) in bounds.items():
        ax.fill_between(grid, lo * grid, hi * grid, color=REGION_COLORS[name], lw=0, zorder=0)
        ax.plot(grid, ideal[name] * grid, ":" if hi < 1 else "-", color="0.4", lw=1, zorder=1)
        r = 0.5 * (lo + hi)
        ax.text(
            0.93 * xmax,
            r * 0.93 * xmax,
            name,
            ha="right",
            va="center",
            color="0.25",
            rotation_mode="anchor",
            fontsize=9,
        )
    ax.text(
        0.45 * xmax,
        0.45 * xmax,
        "delay = period",
        rotation=45,
        ha="center",
        va="bottom",
        fontsize=8,
        color="0.3",
        rotation_mode="anchor",
        transform_rotates_text=True,
    )


def _points(fig, ax, x, y, labels, color, color_label: str) -> None:
    """Scatter of the (N,) points: one legend entry per label, or coloured by ``color`` with a
    colorbar, or black."""
    if labels is not None:
        labels = np.asarray(labels).ravel()
        for lab in dict.fromkeys(labels.tolist()):
            sel = labels == lab
            ax.scatter(x[sel], y[sel], s=22, label=str(lab), zorder=3)
        ax.legend(fontsize=8, loc="upper left")
    elif color is None:
        ax.scatter(x, y, s=22, c="k", zorder=3)
    else:
        sc = ax.scatter(x, y, s=22, c=color, zorder=3, cmap="viridis")
        fig.colorbar(sc, ax=ax, label=color_label)


def delay31_vs_period(
    period_s,
    delay31_s,
    *,
    period_sd=None,
    delay_sd=None,
    labels=None,
    color=None,
    color_label="commanded velocity (m/s)",
    max_period=None,
    title=None,
    ax=None,
    path=None,
) -> Figure:
    """Delay 3-1 versus step period with tripod / tetrapod / wave regions (seed Fig. 6).

    Args:
        period_s: (N,) step period (s), e.g. per run or per velocity.
        delay31_s: (N,) delay 3-1 (s).
        period_sd: optional (N,) standard deviations of the period (s), drawn as error bars.
        delay_sd: optional (N,) standard deviations of the delay (s).
        labels: optional (N,) group names; one legend entry per group.
        color: optional (N,) numbers (e.g. velocity) mapped to colour with a colorbar
            labelled ``color_label``.
        max_period: right end of the period axis (s); default 1.15 × the largest point.
        title: as in :func:`footfall_diagram` (also ``ax``, ``path``).

    Returns:
        The Figure; regions are drawn as described in the module docstring.
    """
    x, y = np.asarray(period_s, float).ravel(), np.asarray(delay31_s, float).ravel()
    finite = np.isfinite(x) & np.isfinite(y)
    top = max(np.max(np.r_[x[finite], y[finite], 0.0]) * 1.15, 0.5)
    xmax = float(max_period or top)
    fig, ax = _axes(ax, (6.0, 5.0))
    _gait_regions(ax, xmax)
    if period_sd is not None or delay_sd is not None:
        ax.errorbar(x, y, xerr=period_sd, yerr=delay_sd, fmt="none", ecolor="0.5", lw=0.8)
    _points(fig, ax, x, y, labels, color, color_label)
    ax.set_xlim(0.0, xmax)
    ax.set_ylim(0.0, 1.05 * xmax)
    ax.set_xlabel("step period (s)")
    ax.set_ylabel("delay 3-1, hind → front swing onset (s)")
    ax.set_title(title or "Delay 3-1 vs period")
    return _save(fig, path)


def continuum_map(velocity, metrics, path=None, *, ncols=3, title=None) -> Figure:
    """Gait continuum: panels of summary metrics versus commanded velocity.

    Args:
        velocity: (N,) commanded velocity per run (m/s).
        metrics: mapping metric name → (N,) values per run (e.g. ``period_s``, ``duty``,
            ``tcs``, ``frac_4down``); a summary DataFrame selects :data:`CONTINUUM_METRICS`.
        path: PNG file to write; ncols: panels per row; title: figure title.

    Returns:
        The Figure: per-run scatter (all seeds) and the median over runs of each velocity.
    """
    if hasattr(metrics, "columns"):
        metrics = {k: metrics[k] for k in CONTINUUM_METRICS if k in metrics.columns}
    if not metrics:
        raise ValueError("continuum_map needs at least one metric")
    v = np.asarray(velocity, float).ravel()
    n = len(metrics)
    ncols = min(ncols, n)
    nrows = -(-n // ncols)
    fig = Figure(figsize=(3.6 * ncols, 2.8 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    vs = np.unique(v[np.isfinite(v)])
    for ax, (name, vals) in zip(axes, metrics.items()):
        y = np.asarray(vals, float).ravel()
        if y.shape != v.shape:
            raise ValueError(f"metric {name!r} has shape {y.shape}, velocity has {v.shape}")
        ax.scatter(v, y, s=10, alpha=0.45, color="tab:blue", label="runs")
        med = [np.nanmedian(y[v == u]) if np.isfinite(y[v == u]).any() else np.nan for u in vs]
        ax.plot(vs, med, "-o", color="k", ms=3, lw=1.5, label="median")
        ax.set_xlabel("commanded velocity (m/s)")
        ax.set_ylabel(metric_label(name))
    axes[0].legend(fontsize=8)
    for ax in axes[n:]:
        ax.set_axis_off()
    fig.suptitle(title or "Gait continuum over velocity")
    return _save(fig, path)


def phase_histograms(phases, path=None, *, bins=20, polar=False, ref="L1", title=None) -> Figure:
    """Histograms of swing-onset phase relative to the reference leg, one panel per leg.

    Args:
        phases: list of 6 arrays (:func:`gait.relative_phases`) or dict leg name → array of
            phases (cycles, 0..1).
        path: PNG file to write; bins: bins over one cycle; polar: circular (rose) histograms
            instead of linear ones; ref: name of the reference leg (axis labels only).

    Returns:
        The Figure (2 × 3 panels, left legs on top); ideal tripod phases are marked with a dashed
        red line, the two tetrapod patterns with dotted green lines.
    """
    if isinstance(phases, dict):
        phases = [phases.get(name, np.zeros(0)) for name in LEG_NAMES]
    fig = Figure(figsize=(10.0, 6.0 if polar else 5.0), layout="constrained")
    axes = fig.subplots(2, 3, subplot_kw={"projection": "polar"} if polar else None).ravel()
    edges = np.linspace(0.0, 1.0, bins + 1)
    for k, ax in enumerate(axes):
        p = np.mod(np.asarray(phases[k], float).ravel(), 1.0)
        counts, _ = np.histogram(p[np.isfinite(p)], edges)
        marks = [(gait.TRIPOD_PATTERN[k], "--", "tab:red")]
        marks += [(pat[k], ":", "tab:green") for pat in gait.TETRAPOD_PATTERNS]
        if polar:
            ax.bar(2 * np.pi * edges[:-1], counts, width=2 * np.pi / bins, align="edge")
            for m, ls, c in marks:
                ax.plot([2 * np.pi * m] * 2, [0, max(counts.max(), 1)], ls, color=c)
            ax.set_xticks(2 * np.pi * np.arange(0, 1, 0.25), ["0", "0.25", "0.5", "0.75"])
            ax.set_xlabel(f"phase rel. {ref} (cycles)")
        else:
            ax.bar(edges[:-1], counts, width=1.0 / bins, align="edge", color="tab:blue")
            for m, ls, c in marks:
                ax.axvline(m, ls=ls, color=c, lw=1.2)
            ax.set_xlim(0.0, 1.0)
            ax.set_xlabel(f"phase rel. {ref} (cycles)")
        ax.set_ylabel("swing onsets (count)", labelpad=22 if polar else 4)
        ax.set_title(LEG_NAMES[k])
    fig.suptitle(title or f"Swing-onset phase relative to {ref}")
    return _save(fig, path)


def legs_down_histogram(hist, *, labels=None, title=None, ax=None, path=None) -> Figure:
    """Bar chart of the fraction of time with 0..6 legs in stance.

    Args:
        hist: (7,) or (N, 7) fractions (:func:`gait.legs_down_histogram`), one row per run or
            condition, drawn as grouped bars.
        labels: optional (N,) legend names; title, ax, path: as in :func:`footfall_diagram`.

    Returns:
        The Figure; dotted lines separate the tripod (≥3), tetrapod (≥4) and wave (≥5) ranges.
    """
    h = np.atleast_2d(np.asarray(hist, float))
    if h.shape[1] != N_LEGS + 1:
        raise ValueError(f"hist must have 7 columns (0..6 legs down), got {h.shape}")
    fig, ax = _axes(ax, (6.0, 3.8))
    width = 0.8 / h.shape[0]
    for i, row in enumerate(h):
        lab = None if labels is None else str(labels[i])
        ax.bar(np.arange(N_LEGS + 1) - 0.4 + (i + 0.5) * width, row, width, label=lab)
    for x, name in ((2.5, "tripod"), (3.5, "tetrapod"), (4.5, "wave")):
        ax.axvline(x, ls=":", color="0.4", lw=1)
        ax.text(
            x,
            1.1,
            f"{name} ≥{int(x + 0.5)}",
            fontsize=7,
            ha="center",
            color="0.3",
            bbox={"fc": "white", "ec": "none", "pad": 1},
        )
    ax.set_xticks(range(N_LEGS + 1))
    ax.set_xlabel("legs in stance (count)")
    ax.set_ylabel("fraction of time (–)")
    ax.set_ylim(0.0, 1.2)
    if labels is not None:
        ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title or "Legs on the ground")
    return _save(fig, path)


def amputation_matrix(walk_fraction, *, title=None, ax=None, path=None) -> Figure:
    """Heat map of the fraction of runs that walk, amputation mask × commanded velocity.

    Args:
        walk_fraction: pandas DataFrame indexed by mask name (``''`` = intact, ``'L2+R3'``) with
            one column per velocity (m/s), values 0..1.
        title: as in :func:`footfall_diagram` (also ``ax``, ``path``).

    Returns:
        The Figure.
    """
    values = np.asarray(walk_fraction.to_numpy(), float)
    rows = [name if name else "intact" for name in walk_fraction.index.astype(str)]
    cols = [f"{float(c):.2f}" for c in walk_fraction.columns]
    fig, ax = _axes(ax, (1.6 + 0.45 * len(cols), 1.2 + 0.25 * len(rows)))
    image = ax.imshow(values, vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(cols)), cols, rotation=90, fontsize=7)
    ax.set_yticks(range(len(rows)), rows, fontsize=7)
    ax.set_xlabel("commanded velocity (m/s)")
    ax.set_ylabel("amputated legs")
    fig.colorbar(image, ax=ax, label="fraction of runs that walk (–)")
    ax.set_title(title or "Walking after amputation")
    return _save(fig, path)
