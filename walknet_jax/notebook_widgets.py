"""Callbacks of the notebooks in ``notebooks/`` (issue 6): plain functions that build figures.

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
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from walknet_jax import controller, gait, kinematics, legs, plots, presets, sweep
from walknet_jax.bodies import get_body
from walknet_jax.rollout import Record, initial_state, rollout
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
        fit_window: relaxed window the fitting loss sees, s (``fit_targets.Window.window``).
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
        enabled, scale: see :func:`rule_gains` (relative to the preset's gains).
        amputated: amputation spec (``''``, ``'L2'``, ``'L2+R3'``).
        velocity, preset, cfg, transient: as in :func:`gait_view`.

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
        preset, cfg, transient: as in :func:`rules_view`.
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


# ------------------------------------------------------------- notebook 04: walking hexapod


def trajectory(params: Params, cfg: Config, seed: int = 0) -> dict[str, np.ndarray]:
    """Closed-loop run that also records the posture, one sample per control step from t = 0.

    Returns:
        dict of numpy arrays: ``qpos`` (T, 25) = world position (3), orientation quaternion
        w, x, y, z (4) and the 18 joint angles (α, β, γ per leg); ``time`` (T,) s; ``swinging``
        (T, 6); ``fell``, ``diverged`` (T,). Works for both bodies (the kinematic body's pose is
        planar: height = ``body_height``, yaw only).
    """
    return jax.tree_util.tree_map(np.asarray, _trajectory(params, cfg, jax.random.key(seed)))


def _quat_yaw(yaw):
    return jnp.stack([jnp.cos(yaw / 2), 0.0 * yaw, 0.0 * yaw, jnp.sin(yaw / 2)])


def _trajectory_impl(params: Params, cfg: Config, key):
    body = get_body(cfg.body)

    def step(carry, _):
        ctrl, state = carry
        sensors = body.sense(params, cfg, state)
        diag = body.diagnostics(params, cfg, state)
        if cfg.body == "mjx":
            root = state.data.qpos[:7]
        else:
            pos = jnp.stack([diag["x"], diag["y"], params.stance.body_height])
            root = jnp.concatenate([pos, _quat_yaw(diag["yaw"])])
        out = {
            "time": sensors.time,
            "qpos": jnp.concatenate([root, sensors.joint_angles.reshape(-1)]),
            "swinging": ctrl.swinging,
            "fell": diag["fell"],
            "diverged": diag["diverged"],
        }
        ctrl, commands = controller.walknet_step(params, cfg, ctrl, sensors)
        return (ctrl, body.advance(params, cfg, state, commands)), out

    return jax.lax.scan(step, initial_state(params, cfg, key), None, length=cfg.n_steps)[1]


_trajectory = jax.jit(_trajectory_impl, static_argnames=("cfg",))


def _rotation(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def stick_points(qpos: np.ndarray) -> np.ndarray:
    """(6, 3, 3) world positions of coxa, femur–tibia joint and foot of every leg, m."""
    q = np.asarray(qpos[7:], float).reshape(6, 3)
    chain = np.stack(
        [legs.COXA_POSITIONS, kinematics.knee_positions(q), kinematics.forward_kinematics(q)],
        axis=1,
    )
    return qpos[:3] + chain @ _rotation(qpos[3:7]).T


def draw_hexapod(ax, qpos: np.ndarray, swinging=None, leg_mask=None, title=None) -> None:
    """Draw one stick-figure hexapod on a 3-D axes (swinging legs red, stance legs black)."""
    pts = stick_points(qpos)
    mask = np.ones(6) if leg_mask is None else np.asarray(leg_mask)
    sw = np.zeros(6) if swinging is None else np.asarray(swinging)
    ax.cla()
    outline = pts[[0, 1, 2, 5, 4, 3, 0], 0]  # coxae around the body
    ax.plot(outline[:, 0], outline[:, 1], outline[:, 2], color="tab:blue", lw=3)
    for k in range(6):
        p = pts[k] if mask[k] > 0.5 else pts[k, :2]  # an amputated leg: grey stump
        color = "0.7" if mask[k] < 0.5 else "tab:red" if sw[k] > 0.5 else "k"
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "-o", ms=2, color=color)
    cx, cy = qpos[0], qpos[1]
    ax.set(xlim=(cx - 0.6, cx + 0.6), ylim=(cy - 0.6, cy + 0.6), zlim=(0.0, 0.5))
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.set_box_aspect((1.2, 1.2, 0.5))
    if title:
        ax.set_title(title, fontsize=9)


def walk_check(traj: dict, velocity: float, min_fraction: float = 0.3) -> tuple[bool, str]:
    """Did the hexapod of a :func:`trajectory` walk? (No fall, no divergence, forward progress
    of at least ``min_fraction`` of the commanded distance.) Returns (ok, one-line reason)."""
    t = float(traj["time"][-1])
    dist = float(traj["qpos"][-1, 0] - traj["qpos"][0, 0])
    if np.any(traj["diverged"]):
        return False, "the physics diverged"
    if np.any(traj["fell"]):
        return False, f"it fell (t = {traj['time'][np.argmax(traj['fell'])]:.2f} s)"
    if dist < min_fraction * velocity * t:
        return False, f"it moved {dist:.2f} m of the commanded {velocity * t:.2f} m"
    return True, f"it walked {dist:.2f} m in {t:.1f} s (commanded {velocity * t:.2f} m)"


def frame_view(traj: dict, time_s: float, leg_mask=None) -> Figure:
    """Time-slider callback of notebook 04: the stick-figure hexapod at ``time_s``."""
    fig = Figure(figsize=(5.0, 4.2), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    i = int(np.clip(np.searchsorted(traj["time"], time_s), 0, len(traj["time"]) - 1))
    title = f"t = {traj['time'][i]:.2f} s (red: swing)"
    draw_hexapod(ax, traj["qpos"][i], traj["swinging"][i], leg_mask, title)
    ax.view_init(elev=25, azim=-60)
    return fig


def filmstrip(traj: dict, n: int = 4, leg_mask=None, title: str | None = None) -> Figure:
    """Figure of ``n`` equally spaced stick-figure snapshots of a :func:`trajectory`."""
    fig = Figure(figsize=(3.2 * n, 3.4), layout="constrained")
    idx = np.linspace(0, len(traj["time"]) - 1, n).astype(int)
    for j, i in enumerate(idx):
        ax = fig.add_subplot(1, n, j + 1, projection="3d")
        draw_hexapod(
            ax, traj["qpos"][i], traj["swinging"][i], leg_mask, f"t = {traj['time'][i]:.2f} s"
        )
        ax.view_init(elev=25, azim=-60)
    if title:
        fig.suptitle(title)
    return fig


def animation(traj: dict, n_frames: int, leg_mask=None, title: str = ""):
    """``matplotlib.animation.FuncAnimation`` of a :func:`trajectory` (``.to_jshtml()``,
    ``.save('x.gif', writer='pillow')``)."""
    from matplotlib.animation import FuncAnimation

    fig = Figure(figsize=(5.0, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    idx = np.linspace(0, len(traj["time"]) - 1, n_frames).astype(int)

    def frame(i):
        k = idx[i]
        draw_hexapod(
            ax,
            traj["qpos"][k],
            traj["swinging"][k],
            leg_mask,
            f"{title} t = {traj['time'][k]:.2f} s",
        )
        ax.view_init(elev=25, azim=-60)

    step = float(traj["time"][idx[1]] - traj["time"][idx[0]]) if n_frames > 1 else 0.1
    return FuncAnimation(fig, frame, frames=n_frames, interval=1000 * step)


def mujoco_frames(qpos: np.ndarray, width: int = 320, height: int = 240) -> list | None:
    """Offscreen MuJoCo renders of the MJX hexapod at the given ``qpos`` (N, 25), or None
    when no OpenGL backend is available (``MUJOCO_GL=egl`` or ``osmesa`` enables one)."""
    import mujoco

    from walknet_jax.bodies import mjx_body

    try:
        model = mujoco.MjModel.from_xml_path(str(mjx_body.MODEL_PATH))
        data = mujoco.MjData(model)
        with warnings.catch_warnings():  # GLFW warns before it fails without a display
            warnings.simplefilter("ignore")
            renderer = mujoco.Renderer(model, height, width)
    except Exception:  # noqa: BLE001 - any GL failure means: fall back to stick figures
        return None
    frames = []
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        renderer.update_scene(data)
        frames.append(renderer.render().copy())
    renderer.close()
    return frames
