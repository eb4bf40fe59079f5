"""Callbacks of the notebooks in ``notebooks/``: plain functions that build figures.

Each notebook wires these functions to ipywidgets (sliders, check boxes); tests call them
directly. Nothing here imports ipywidgets, so the module works in scripts and under pytest.

Sizes follow the smoke switch: with ``WALKNET_SMOKE=1`` every notebook runs tiny rollouts (a few
seconds of simulated time, a handful of configurations) so that CI can execute all of them;
without it they run the sizes the prose talks about (e.g. 512 velocities). Figures are saved to
``$WALKNET_NOTEBOOK_OUT`` (default ``results/_scratch/notebooks/`` of the repository, which git
ignores; the README's pictures are copies in ``results/notebooks/``).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from walknet_jax import legs, presets, sweep
from walknet_jax.analysis import gait, plots
from walknet_jax.rollout import Record, rollout
from walknet_jax.types import RULE_NAMES, Config, Params

SMOKE_ENV = "WALKNET_SMOKE"
OUT_ENV = "WALKNET_NOTEBOOK_OUT"
#: Delay 3-1 plotted by the notebooks: the hind → middle → front chain (``gait.delays``), which
#: does not flip between ~0 and ~one period in a jittered tripod as the direct delay can.
DELAY = "delay31_chain_s"
#: Human-readable names of the entries of ``Params.rules.gain`` (same order as ``RULE_NAMES``).
RULE_LABELS = (
    "rule 1: swinging sender delays receiver",
    "rule 2: sender's stance onset triggers receiver",
    "rule 3: sender's position triggers receiver",
    "rule 4: targeting (AEP = anterior foot)",
    "rule 5: load prolongs stance",
    "middle-leg influence (hind → front)",
)


def smoke_mode() -> bool:
    """True when ``WALKNET_SMOKE=1`` (tiny sizes for CI)."""
    return os.environ.get(SMOKE_ENV, "") not in ("", "0", "false", "False")


@dataclasses.dataclass(frozen=True)
class Sizes:
    """Problem sizes of the notebooks.

    Attributes:
        duration: simulated time of one interactive run, s.
        transient: time discarded before gait statistics, s.
        n_velocities: velocities of the one-call continuum sweep (notebook 01).
        fit_steps: optimiser steps of each fit (notebook 03).
        fit_window: relaxed window the fitting loss sees, s (``fit.targets.Window.window``).
        fit_warmup: warm-up before that window, s (no gradient through it).
        fit_starts: random starts optimised together (vmapped).
        mjx_duration: simulated time of the MJX walk (notebook 04), s.
        n_frames: frames of the stick-figure animation.
    """

    duration: float
    transient: float
    n_velocities: int
    fit_steps: int
    fit_window: float
    fit_warmup: float
    fit_starts: int
    mjx_duration: float
    n_frames: int


FULL = Sizes(30.0, 10.0, 512, 60, 8.0, 3.0, 4, 8.0, 80)
SMOKE = Sizes(4.0, 1.0, 8, 2, 1.5, 0.5, 2, 1.5, 4)


def sizes(smoke: bool | None = None) -> Sizes:
    """The sizes for smoke mode (``WALKNET_SMOKE=1``) or the full notebook run."""
    return SMOKE if (smoke_mode() if smoke is None else smoke) else FULL


def run_config(size: Sizes | None = None, body: str = "kinematic") -> Config:
    """The Config of the interactive runs (one compiled program per body for all callbacks)."""
    size = size or sizes()
    return Config(body=body, duration=size.mjx_duration if body == "mjx" else size.duration)


def output_dir() -> Path:
    """Where the notebooks save figures: ``$WALKNET_NOTEBOOK_OUT`` or ``results/_scratch/notebooks``."""
    if os.environ.get(OUT_ENV):
        out = Path(os.environ[OUT_ENV])
    else:
        root = Path(__file__).resolve().parents[1]
        root = root if (root / "pyproject.toml").exists() else Path.cwd()
        out = root / "results" / "_scratch" / "notebooks"
    out.mkdir(parents=True, exist_ok=True)
    return out


def save(fig: Figure, name: str, dpi: int = 100) -> Path:
    """Save ``fig`` as ``<output_dir>/<name>.png`` and return the path."""
    path = output_dir() / f"{name}.png"
    fig.savefig(path, dpi=dpi)
    return path


# --------------------------------------------------------------------------------- one run


def rule_gains(enabled=(True,) * 6, scale=(1.0,) * 6, base=None) -> np.ndarray:
    """(6,) rule gains passed to ``Params.rules.gain``: ``base × scale × enabled``.

    Args:
        enabled: 6 booleans (rule 1, 2, 3, 4, 5, middle-leg influence); False silences a rule.
        scale: 6 multipliers (0 = off, 1 = the preset, 2 = twice as strong).
        base: the preset's gains (default ones).
    """
    base = np.ones(6) if base is None else np.asarray(base, float)
    on = np.asarray(enabled, bool).astype(float)
    scale = np.asarray(scale, float)
    if on.shape != (6,) or scale.shape != (6,):
        raise ValueError(f"enabled and scale need one entry per rule {RULE_NAMES}")
    return base * scale * on


def amputation_spec(selected) -> str:
    """Legs chosen in a multi-select (e.g. ``('L2', 'R3')``) → spec ``'L2+R3'`` ('' = intact)."""
    names = [legs.LEG_NAMES[legs.leg_index(n)] for n in selected]
    return "+".join(n for n in legs.LEG_NAMES if n in names)


def make_params(
    preset: str = presets.DEFAULT_PRESET,
    velocity: float = 0.3,
    gains=None,
    amputated: str = "",
    start_phase=None,
) -> Params:
    """Preset Params with velocity, rule gains (absolute, (6,)), amputation and start posture."""
    params = presets.get_preset(preset, velocity)
    mask = legs.parse_mask(amputated)
    params = params.replace(leg_mask=jnp.asarray(mask, jnp.float32))
    if gains is not None:
        rules = params.rules.replace(gain=jnp.asarray(gains, jnp.float32))
        params = params.replace(rules=rules)
    if start_phase is not None:
        params = params.replace(start_phase=jnp.asarray(start_phase, jnp.float32))
    return params


def run(params: Params, cfg: Config, seed: int = 0) -> Record:
    """One jitted rollout, returned as numpy arrays."""
    return jax.tree_util.tree_map(np.asarray, rollout(params, cfg, jax.random.key(seed)))


def summarize(record: Record, cfg: Config, params: Params, transient: float) -> dict:
    """``gait.summarize`` of one Record (DESIGN §6.1 columns)."""
    return gait.summarize(
        record.swinging,
        cfg.ctrl_dt * cfg.record_stride,
        leg_mask=np.asarray(params.leg_mask),
        body_x=record.x,
        stability_margin=record.stability_margin,
        fell=record.fell,
        diverged=bool(np.any(record.diverged)),
        transient=transient,
    )


def _window(cfg: Config, span: float = 8.0) -> tuple[float, float]:
    return max(0.0, cfg.duration - span), cfg.duration


# ------------------------------------------------------------------- notebook 01: continuum


def velocity_sweep(
    preset: str, velocities, cfg: Config, transient: float, seed: int = 0
) -> pd.DataFrame:
    """All velocities in one vmapped call (one compiled program, one chunk); summary table."""
    params = presets.get_preset(preset)
    batched, table = sweep.grid(params, velocities, n_seeds=1, seed=seed)
    record = sweep.run_batched(batched, cfg, chunk_size=len(table), progress=False, seed=seed)
    return sweep.summarize_record(record, cfg, table, preset, transient)


def gait_view(
    velocity: float,
    preset: str = presets.DEFAULT_PRESET,
    cfg: Config | None = None,
    transient: float | None = None,
    continuum: pd.DataFrame | None = None,
) -> Figure:
    """Velocity-slider callback: footfall diagram and delay 3-1 (:data:`DELAY`) vs period.

    Args:
        velocity: commanded velocity, m/s.
        preset: preset name; cfg: run Config (default :func:`run_config`);
        transient: s discarded before statistics (default from :func:`sizes`).
        continuum: optional summary of :func:`velocity_sweep`, drawn as the background.

    Returns:
        Figure with axes ``[footfall, delay 3-1 vs period, (colorbar)]``; the current run is the
        red star (``gid='current'``) on the second axes.
    """
    cfg = cfg or run_config()
    transient = sizes().transient if transient is None else transient
    params = make_params(preset, velocity)
    record = run(params, cfg)
    s = summarize(record, cfg, params, transient)
    fig = Figure(figsize=(13.0, 4.6), layout="constrained")
    ax_ff, ax_d = fig.subplots(1, 2, width_ratios=(1.6, 1.0))
    t0, t1 = _window(cfg)
    plots.footfall_diagram(
        record.swinging, cfg.ctrl_dt, t_start=t0, t_end=t1, ax=ax_ff, title=_title(velocity, s)
    )
    bg = continuum if continuum is not None else pd.DataFrame(columns=["period_s", DELAY])
    periods = np.r_[bg["period_s"].to_numpy(float), s["period_s"]]
    top = np.nanmax(np.r_[periods, 0.5]) * 1.15
    plots.delay31_vs_period(
        bg["period_s"],
        bg[DELAY],
        color=bg["velocity"] if "velocity" in bg and len(bg) else None,
        max_period=float(top) if np.isfinite(top) else None,
        ax=ax_d,
        title="delay 3-1 vs period (star: this run)",
    )
    ax_d.scatter(
        [s["period_s"]],
        [s[DELAY]],
        s=220,
        marker="*",
        c="red",
        ec="k",
        zorder=5,
        gid="current",
    )
    return fig


def _title(velocity: float, s: dict) -> str:
    return (
        f"v = {velocity:.2f} m/s: period {s['period_s']:.2f} s, duty {s['duty']:.2f}, "
        f"{s['gait_class']}, TCS {s['tcs']:.2f}"
    )


# ------------------------------------------------------- notebook 02: rules and amputation


@dataclasses.dataclass
class RulesView:
    """Result of :func:`rules_view`: the run's Params, its summary and its figures.

    In a notebook it displays as its figures (so ipywidgets ``interact`` can show it).
    """

    params: Params
    summary: dict
    figures: dict[str, Figure]

    def _ipython_display_(self) -> None:  # pragma: no cover - notebook only
        from IPython.display import display

        s = self.summary
        print(
            f"gains {np.round(np.asarray(self.params.rules.gain), 2).tolist()}  "
            f"period {s['period_s']:.2f} s  duty {s['duty']:.2f}  TCS {s['tcs']:.2f}  "
            f"gait {s['gait_class']}  fell {s['fell']}"
        )
        for fig in self.figures.values():
            display(fig)


def rules_view(
    enabled=(True,) * 6,
    scale=(1.0,) * 6,
    amputated: str = "",
    velocity: float = 0.3,
    preset: str = presets.DEFAULT_PRESET,
    cfg: Config | None = None,
    transient: float | None = None,
) -> RulesView:
    """Rule check boxes / sliders + amputation callback.

    Args:
        enabled: see :func:`rule_gains`.
        scale: see :func:`rule_gains` (relative to the preset's gains).
        amputated: amputation spec (``''``, ``'L2'``, ``'L2+R3'``).
        velocity: as in :func:`gait_view` (also ``preset``, ``cfg``, ``transient``).

    Returns:
        RulesView with figures ``footfall``, ``phases`` (swing-onset phase vs L1, per leg) and
        ``legs_down`` (fraction of time with 0..6 legs in stance).
    """
    cfg = cfg or run_config()
    transient = sizes().transient if transient is None else transient
    base = np.asarray(presets.get_preset(preset).rules.gain)
    params = make_params(preset, velocity, rule_gains(enabled, scale, base), amputated)
    record = run(params, cfg)
    s = summarize(record, cfg, params, transient)
    mask = np.asarray(params.leg_mask)
    dt = cfg.ctrl_dt
    t0, t1 = _window(cfg)
    label = f"amputated {amputated}" if amputated else "intact"
    figures = {
        "footfall": plots.footfall_diagram(
            record.swinging,
            dt,
            leg_mask=mask,
            t_start=t0,
            t_end=t1,
            title=f"{label}, v = {velocity:.2f} m/s, gait {s['gait_class']}",
        ),
        "phases": plots.phase_histograms(
            gait.relative_phases(record.swinging, dt, leg_mask=mask, transient=transient),
            title=f"swing-onset phase relative to L1 ({label})",
        ),
        "legs_down": plots.legs_down_histogram(
            gait.legs_down_histogram(record.swinging, dt, leg_mask=mask, transient=transient),
            labels=[label],
        ),
    }
    return RulesView(params, s, figures)


def rules_callback(
    velocity: float = 0.3,
    amputated=(),
    preset: str = presets.DEFAULT_PRESET,
    cfg: Config | None = None,
    transient: float | None = None,
    **rule_controls,
) -> RulesView:
    """Flat widget callback of notebook 02 (one keyword per widget).

    Args:
        velocity: commanded velocity, m/s; amputated: legs chosen for removal, e.g. ``('L2',)``.
        preset: as in :func:`rules_view` (also ``cfg``, ``transient``).
        **rule_controls: per entry ``r`` of ``RULE_NAMES``: ``r`` (check box, default True) and
            ``r_scale`` (slider, default 1.0).

    Raises:
        TypeError: for a keyword that names no rule control.
    """
    known = {n for r in RULE_NAMES for n in (r, f"{r}_scale")}
    if unknown := set(rule_controls) - known:
        raise TypeError(f"unknown rule controls {sorted(unknown)}; known: {sorted(known)}")
    enabled = [bool(rule_controls.get(r, True)) for r in RULE_NAMES]
    scale = [float(rule_controls.get(f"{r}_scale", 1.0)) for r in RULE_NAMES]
    spec = amputation_spec(amputated)
    return rules_view(enabled, scale, spec, velocity, preset, cfg, transient)


def knockout_table(
    velocity: float, preset: str, cfg: Config, transient: float, amputated: str = ""
) -> tuple[pd.DataFrame, np.ndarray]:
    """All rules on, then each rule off in turn: 7 runs in one vmapped call.

    Returns:
        (summary table with a ``condition`` column, (7, 7) legs-down histograms).
    """
    base = presets.get_preset(preset)
    gains = np.tile(np.asarray(base.rules.gain), (7, 1))
    gains[np.arange(1, 7), np.arange(6)] = 0.0
    batched, table = sweep.grid(base, [velocity], n_seeds=1, masks=[legs.parse_mask(amputated)])
    batched = jax.tree_util.tree_map(lambda x: jnp.repeat(x, 7, axis=0), batched)
    batched = batched.replace(rules=batched.rules.replace(gain=jnp.asarray(gains, jnp.float32)))
    table = pd.concat([table] * 7, ignore_index=True).assign(run=np.arange(7))
    record = sweep.run_batched(batched, cfg, chunk_size=7, progress=False)
    summary = sweep.summarize_record(record, cfg, table, preset, transient)
    summary.insert(1, "condition", ["all rules"] + [f"{n} off" for n in RULE_NAMES])
    mask = legs.parse_mask(amputated)
    hists = np.stack(
        [
            gait.legs_down_histogram(sw, cfg.ctrl_dt, leg_mask=mask, transient=transient)
            for sw in record.swinging
        ]
    )
    return summary, hists


# ----------------------------------------------------------------- notebook 03: fitting


def footfall_stack(runs, t_span: float | None = None) -> Figure:
    """Footfall diagrams stacked, one panel per run (before / after a fit, model vs data).

    Args:
        runs: list of ``(swinging (T, 6), dt s, title)``.
        t_span: show only the last ``t_span`` s of each record (default: all).

    Returns:
        Figure with one footfall axes (6 leg rows) per run.
    """
    fig = Figure(figsize=(9.0, 2.6 * len(runs)), layout="constrained")
    for ax, (sw, dt, title) in zip(fig.subplots(len(runs), 1, squeeze=False)[:, 0], runs):
        end = len(sw) * dt
        start = None if t_span is None else max(0.0, end - t_span)
        plots.footfall_diagram(sw, dt, t_start=start, ax=ax, title=title)
    return fig
