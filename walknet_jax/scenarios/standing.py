"""Standing ↔ walking (seed Sect. 3.3, Fig. 4 and DESIGN §4.4).

Seed: the walk and stand motivation units form a winner-take-all pair that selects "the overall
behavior like walking or standing still" (Sect. 3.3); while standing, "legs support the body
weight" and keep their positions (Sect. 4, "Standing still and walking"; DESIGN §4.4: "Standing
(walk unit off, stand on): legs hold position"). Here a velocity command |v| ≤ 5 mm/s drives the
stand unit (``motivation.command_inputs``): it excites every stance unit and inhibits every
swing unit, so a leg caught in mid-swing is put into stance and height control lowers it to the
ground where it is; the walk unit's output gates the body velocity to zero. When the command
returns, walk wins again and the legs start stepping from wherever they stopped.

Claim judged: from stops commanded at several times (so at different postures, some with legs
in the air), from ``STANCE_WITHIN`` s after the stop on every leg is in stance until the restart,
every foot stays fixed in the world (drift < 1 mm after ``SETTLE`` s), and after the restart
every leg steps again (≥ 3 steps), the hexapod does not fall, and it walks at the speed it had
before the stop (within 15 %). ``tests/controller/test_standing.py`` covers standing from the start
posture (v = 0); this scenario covers the transitions.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.figure import Figure

from walknet_jax import kinematics, presets, rollout
from walknet_jax.analysis import gait
from walknet_jax.scenarios import ScenarioResult, scenario
from walknet_jax.types import Config

PRESET = "tuned"
VELOCITY = 0.3
#: Claim thresholds (module docstring).
STANCE_WITHIN = 0.3  # s, all legs in stance after the stop command (≈ one swing duration)
SETTLE = 1.0  # s after the stop: the lowered feet have reached the ground (height gain 10 /s)
DRIFT_MAX = 1e-3  # m
SPEED_TOLERANCE = 0.15
MIN_STEPS = 3


@functools.lru_cache(maxsize=4)
def _segment_fn(cfg: Config):
    def one(params, carry):
        return rollout.simulate(params, cfg, jax.random.key(0), carry=carry)

    return jax.jit(jax.vmap(one))


def _world_feet(params, body_state) -> np.ndarray:
    """(B, 6, 3) feet in the world frame, m (kinematic body state with batch axis)."""
    feet = jax.vmap(kinematics.forward_kinematics)(body_state.joint_angles)
    x, y, yaw = (body_state.pose[:, i, None] for i in range(3))
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    wx = x + c * feet[..., 0] - s * feet[..., 1]
    wy = y + s * feet[..., 0] + c * feet[..., 1]
    wz = params.stance.body_height[:, None] + feet[..., 2]
    return np.asarray(jnp.stack([wx, wy, wz], axis=-1))


def simulate_schedule(stop_times, t_stand: float, t_walk_after: float, segment: float):
    """A batch of hexapods that walk, stop at ``stop_times`` (s), stand, and walk again.

    Every hexapod stands for ``t_stand`` s; the run lasts ``max(stop_times) + t_stand +
    t_walk_after`` s, in segments of ``segment`` s (one compile, the velocity command changes
    between segments). Returns (Record numpy (B, T, …), world feet at each segment end
    (B, n_segments, 6, 3), velocity command per segment (B, n_segments)).
    """
    n_b = len(stop_times)
    cfg = Config(duration=segment)
    params = rollout.batch_params(presets.get_preset(PRESET, velocity=VELOCITY), n_b)
    carry = jax.vmap(lambda p: rollout.initial_state(p, cfg, jax.random.key(0)))(params)
    stops = np.round(np.asarray(stop_times) / segment).astype(int)
    n_seg = int(stops.max() + round((t_stand + t_walk_after) / segment))
    command = np.full((n_b, n_seg), VELOCITY, dtype=np.float32)
    for b, s in enumerate(stops):
        command[b, s : s + round(t_stand / segment)] = 0.0
    step = _segment_fn(cfg)
    records, feet = [], []
    for k in range(n_seg):
        carry, rec = step(params.replace(velocity=jnp.asarray(command[:, k])), carry)
        records.append(jax.device_get(rec))
        feet.append(_world_feet(params, carry[1]))
    rec = jax.tree_util.tree_map(lambda *x: np.concatenate(x, axis=1), *records)
    return rec, np.stack(feet, axis=1), command


def transition_metrics(sw, x, fell, feet_seg, t_stop, t_restart, segment, dt) -> dict:
    """Numbers of one hexapod's stop and restart (module docstring), JSON-serialisable.

    Args:
        sw: (T, 6) swing record; x: (T,) body x, m; fell: (T,) fall flag.
        feet_seg: (n_seg, 6, 3) world feet at segment ends, m.
        t_stop: command time of the stop, s; t_restart: of the restart, s.
    """
    i_stop, i_restart = round(t_stop / dt), round(t_restart / dt)
    i_settle = round((t_stop + SETTLE) / dt)
    # From when on every leg stays in stance until the restart (a swing may still start while
    # the walk unit decays, τ = 0.05 s; it is then cut short by the stand unit).
    swinging = np.flatnonzero(sw[i_stop:i_restart].max(axis=1) > 0.5)
    t_all_stance = float((swinging[-1] + 1) * dt) if swinging.size else 0.0
    started = int(np.sum(np.diff(sw[i_stop:i_restart], axis=0) > 0.5))
    k0, k1 = round((t_stop + SETTLE) / segment) - 1, round(t_restart / segment) - 1
    drift = np.linalg.norm(feet_seg[k0 : k1 + 1] - feet_seg[k0], axis=-1).max()
    body_drift = float(np.ptp(x[i_settle:i_restart]))
    after = sw[i_restart:]
    onsets = gait.swing_onsets(after, dt)
    steps = [len(o) for o in onsets]
    first = min((o[0] for o in onsets if len(o)), default=float("nan"))
    swings = gait.swing_durations(after, dt, transient=0.0)
    longest = max((float(d.max()) for d in swings if len(d)), default=float("nan"))
    window = min(i_stop, len(x) - i_restart) // 2  # equal windows before stop and at the end
    v_before = (x[i_stop] - x[i_stop - window]) / (window * dt)
    v_after = (x[-1] - x[-1 - window]) / (window * dt)
    return {
        "t_stop_s": float(t_stop),
        "legs_swinging_at_stop": int(sw[i_stop].sum()),
        "time_to_all_stance_s": t_all_stance,
        "swings_started_after_stop": started,
        "foot_drift_mm": float(drift * 1e3),
        "body_drift_mm": body_drift * 1e3,
        "first_step_after_restart_s": float(first),
        "steps_after_restart": steps,
        "longest_swing_after_restart_s": longest,
        "speed_before_stop_m_s": float(v_before),
        "speed_after_restart_m_s": float(v_after),
        "fell": bool(fell[-1] > 0.5),
    }


def meets_claim(m: dict) -> bool:
    """Whether one stop/restart meets the claim (module docstring)."""
    return bool(
        m["time_to_all_stance_s"] <= STANCE_WITHIN
        and m["foot_drift_mm"] < DRIFT_MAX * 1e3
        and min(m["steps_after_restart"]) >= MIN_STEPS
        and not m["fell"]
        and abs(m["speed_after_restart_m_s"] / m["speed_before_stop_m_s"] - 1) <= SPEED_TOLERANCE
    )


def _figure(rec, command, segment, dt, metrics, t_stand, path: Path) -> Path:
    n_b, n_t = rec.x.shape
    t = np.arange(n_t) * dt
    fig = Figure(figsize=(9.0, 2.2 + 1.6 * n_b), layout="constrained")
    axes = fig.subplots(n_b + 1, 1, sharex=True, height_ratios=[2.0] + [1.0] * n_b)
    cmd_t = np.arange(command.shape[1] + 1) * segment
    colors = [f"C{b}" for b in range(n_b)]
    for b in range(n_b):
        speed = np.gradient(rec.x[b], dt)
        smooth = np.convolve(speed, np.ones(10) / 10, mode="same")
        axes[0].plot(t, smooth, color=colors[b], lw=1.0)
        axes[0].step(
            cmd_t, np.r_[command[b], command[b, -1]], where="post", color=colors[b], ls=":", lw=1.0
        )
    axes[0].set_ylabel("speed (m/s)")
    axes[0].set_title("Body speed (solid, 0.1 s mean) and velocity command (dotted) per run")
    for b, m in enumerate(metrics):
        ax = axes[b + 1]
        sw = rec.swinging[b] > 0.5
        for k in range(6):
            d = np.diff(np.r_[0, sw[:, k].astype(int), 0])
            a, e = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
            ax.broken_barh(
                [(s * dt, (f - s) * dt) for s, f in zip(a, e)],
                (5 - k - 0.4, 0.8),
                facecolors="black",
            )
        t0, t1 = m["t_stop_s"], m["t_stop_s"] + t_stand
        ax.axvspan(t0, t1, color=colors[b], alpha=0.15)
        for tt, lab in ((t0, "stop"), (t1, "restart")):
            ax.axvline(tt, color=colors[b], ls="--")
            ax.text(tt, 5.6, lab, fontsize=7, color=colors[b])
        ax.set_yticks(range(6)[::-1], ["L1", "L2", "L3", "R1", "R2", "R3"], fontsize=7)
        ax.set_ylabel("leg")
        ax.set_title(
            f"Run {b}: stop at {t0:.2f} s with {m['legs_swinging_at_stop']} leg(s) in swing; "
            f"foot drift while standing {m['foot_drift_mm']:.4f} mm (black = swing)",
            fontsize=8,
        )
    axes[-1].set_xlabel("time (s)")
    fig.savefig(path, dpi=80)
    return path


@scenario("standing", "stop and restart: legs hold their footholds, walking resumes anywhere")
def run(out: Path, quick: bool) -> ScenarioResult:
    """Stops at several times (postures), standing, and restarts from each stopped posture."""
    dt, segment = Config().ctrl_dt, 0.25
    if quick:
        stop_times, t_stand, t_after = [4.0, 4.5, 5.0], 2.0, 5.0
    else:
        stop_times, t_stand, t_after = [6.0, 6.25, 6.5, 6.75, 7.0, 7.25], 4.0, 12.0
    rec, feet, command = simulate_schedule(stop_times, t_stand, t_after, segment)
    metrics = []
    for b, t_stop in enumerate(stop_times):
        m = transition_metrics(
            rec.swinging[b], rec.x[b], rec.fell[b], feet[b], t_stop, t_stop + t_stand, segment, dt
        )
        m["meets_claim"] = meets_claim(m)
        metrics.append(m)
    # Postures differ: spread of the stopped footholds across runs (body frame x), m.
    i_stand = [round((t + SETTLE) / dt) for t in stop_times]
    stopped_x = np.stack([rec.foot_x[b, i] for b, i in enumerate(i_stand)])
    figures = [_figure(rec, command, segment, dt, metrics, t_stand, out / "stop_restart.png")]
    passed = all(m["meets_claim"] for m in metrics)
    claim = (
        "Seed Sect. 3.3/4 (DESIGN 4.4): the stand unit stops walking with every leg in stance "
        f"within {STANCE_WITHIN} s and the feet fixed (drift < 1 mm); walking restarts from "
        "any stopped posture (>= 3 steps per leg, no fall, speed within 15 % of before)."
    )
    summary = {
        "runs": metrics,
        "stopped_foot_x_spread_m": float(np.ptp(stopped_x, axis=0).max()),
        "max_foot_drift_mm": float(max(m["foot_drift_mm"] for m in metrics)),
    }
    return ScenarioResult("standing", claim, passed, summary, figures)
