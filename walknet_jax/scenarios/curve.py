"""Curve walking (seed Sect. 3.1, 3.3 and 4; DESIGN §4.4).

Seed: the kinematic body model "allows for easy control of curve walking" (Sect. 3.1, Schilling
et al. 2012); targeting, i.e. rule 4, "seems to be switched off during curve walking" (Dürr
2005), which is why the Target-nets have motivation units and coordination influences "can be
modulated (e.g., during curve walking)" (Sect. 3.3). Here the kinematic Stance-net moves the body
with the commanded velocity v and yaw rate ω (``Params.yaw_rate``), so the stance feet of the
outer side move faster than those of the inner side (different left/right stance velocities);
rule 4 is silenced through its channel units by ``RuleParams.channel_inhibition[3]``.

Claim judged: for ≥ 3 commanded radii R = v/ω (both turning directions) the radius of the body
trajectory (least-squares circle) is within 10 % of R, the hexapod does not fall and every leg
steps; the measured inner/outer stance-velocity ratio matches the body model's (a foot at
lateral offset y moves back at ``u − ω·y``) within 10 %; with rule 4 gated off every
swing target equals the default AEP exactly, while with rule 4 on the targets move (> 1 cm).
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.figure import Figure

from walknet_jax import controller, presets, rollout
from walknet_jax.analysis import gait
from walknet_jax.bodies import get_body
from walknet_jax.scenarios import ScenarioResult, scenario
from walknet_jax.types import RULE_NAMES, Config

PRESET = "tuned"
RULE4 = RULE_NAMES.index("rule4")
RADIUS_TOLERANCE = 0.10
RATIO_TOLERANCE = 0.10
MIN_STEPS = 3
#: Rule 4 on moves the swing targets by more than this, m.
TARGET_MOVES = 0.01


@functools.partial(jax.jit, static_argnames=("cfg",))
def trace(params, cfg: Config):
    """Closed-loop run of a batch of hexapods recording pose, swing state, feet and targets.

    Args:
        params: Params with a leading batch axis on every leaf.
        cfg: kinematic-body Config.

    Returns:
        dict of (B, T, …) arrays: ``x``, ``y``, ``yaw`` (m, rad), ``swinging`` (6),
        ``foot_x`` (6, m, body frame), ``foot_y`` (6, m), ``aep_target`` (6, m), ``fell``.
    """
    body = get_body(cfg.body)

    def one(p):
        def step(carry, _):
            ctrl, state = carry
            sensors = body.sense(p, cfg, state)
            ctrl, commands = controller.walknet_step(p, cfg, ctrl, sensors)
            state = body.advance(p, cfg, state, commands)
            diag = body.diagnostics(p, cfg, state)
            out = {
                "x": diag["x"],
                "y": diag["y"],
                "yaw": diag["yaw"],
                "fell": diag["fell"],
                "swinging": ctrl.swinging,
                "foot_x": sensors.foot_positions[:, 0],
                "foot_y": sensors.foot_positions[:, 1],
                "aep_target": ctrl.aep_target,
            }
            return (ctrl, state), out

        carry = rollout.initial_state(p, cfg, jax.random.key(0))
        return jax.lax.scan(step, carry, None, length=cfg.n_steps)[1]

    return jax.vmap(one)(params)


def fit_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares (Kåsa) circle through the points: centre x, centre y, radius (m)."""
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    c = np.linalg.lstsq(a, x**2 + y**2, rcond=None)[0]
    xc, yc = c[0] / 2, c[1] / 2
    return float(xc), float(yc), float(np.sqrt(c[2] + xc**2 + yc**2))


def stance_speeds(tr: dict, b: int, i0: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Measured and body-model rearward stance speed of each foot along body x, (6,) m/s each.

    Body model (rigid trunk, stance feet fixed in the world): a foot at lateral offset y moves
    back at ``u − ω·y``, with u and ω the trunk's forward speed and yaw rate, taken sample by
    sample from the recorded pose (so the body model's speed factor cancels).
    """
    x, y, yaw = (tr[k][b, i0:] for k in ("x", "y", "yaw"))
    u = np.hypot(np.diff(x), np.diff(y)) / dt
    omega = np.diff(yaw) / dt
    sw, foot_x, foot_y = tr["swinging"][b, i0:], tr["foot_x"][b, i0:], tr["foot_y"][b, i0:]
    measured = -np.diff(foot_x, axis=0) / dt
    model = u[:, None] - omega[:, None] * foot_y[:-1]
    stance = (sw[1:] < 0.5) & (sw[:-1] < 0.5)
    mean = lambda a: np.array([a[stance[:, k], k].mean() for k in range(6)])
    return mean(measured), mean(model)


def curve_metrics(tr: dict, b: int, v: float, radius: float, dt: float, transient: float) -> dict:
    """Numbers of batch item ``b`` (commanded v in m/s, radius in m, signed: > 0 left turn)."""
    i0 = round(transient / dt)
    x, y, yaw = tr["x"][b, i0:], tr["y"][b, i0:], tr["yaw"][b, i0:]
    _, _, r_fit = fit_circle(x, y)
    duration = (len(x) - 1) * dt
    path = np.sum(np.hypot(np.diff(x), np.diff(y)))
    omega = (yaw[-1] - yaw[0]) / duration
    sw = tr["swinging"][b]
    speeds, model = stance_speeds(tr, b, i0, dt)
    inner = slice(0, 3) if radius > 0 else slice(3, 6)  # left legs inside a left turn
    outer = slice(3, 6) if radius > 0 else slice(0, 3)
    ratio = float(speeds[inner].mean() / speeds[outer].mean())
    ratio_model = float(model[inner].mean() / model[outer].mean())
    steps = [len(c) for c in gait.step_cycles(sw, dt, transient=transient)]
    return {
        "velocity_m_s": float(v),
        "radius_commanded_m": float(radius),
        "radius_fit_m": r_fit * float(np.sign(radius)),
        "radius_speed_over_yaw_rate_m": float(path / duration / omega),
        "radius_error": float(abs(r_fit / abs(radius) - 1.0)),
        "stance_speed_m_s": speeds.tolist(),
        "inner_outer_ratio": ratio,
        "inner_outer_ratio_model": ratio_model,
        "min_steps": int(min(steps)),
        "fell": bool(tr["fell"][b, -1] > 0.5),
    }


def meets_claim(m: dict) -> bool:
    """Whether one curve run meets the claim (module docstring)."""
    return bool(
        m["radius_error"] <= RADIUS_TOLERANCE
        and abs(m["inner_outer_ratio"] / m["inner_outer_ratio_model"] - 1.0) <= RATIO_TOLERANCE
        and m["min_steps"] >= MIN_STEPS
        and not m["fell"]
    )


def build_batch(v: float, radii, rule4_off: list[bool]):
    """Batched Params: one item per (radius, rule-4 gate) pair, yaw rate ω = v / R."""
    params = presets.get_preset(PRESET, velocity=v)
    batch = rollout.batch_params(params, len(radii))
    inhibition = np.zeros((len(radii), len(RULE_NAMES)), dtype=np.float32)
    inhibition[:, RULE4] = np.asarray(rule4_off, dtype=np.float32)
    return batch.replace(
        yaw_rate=jnp.asarray([v / r for r in radii], dtype=jnp.float32),
        rules=batch.rules.replace(channel_inhibition=jnp.asarray(inhibition)),
    )


def _figure(tr, metrics, gated, dt, path: Path) -> Path:
    fig = Figure(figsize=(11.0, 5.0), layout="constrained")
    ax, ax_t = fig.subplots(1, 2, width_ratios=(1.3, 1))
    for b, m in enumerate(metrics):
        r, rf = m["radius_commanded_m"], m["radius_fit_m"]
        ax.plot(tr["x"][b], tr["y"][b], color=f"C{b}", label=f"R = {r:+.2f} m: fit {rf:+.3f} m")
        phi = np.linspace(0, 2 * np.pi, 200)
        ax.plot(r * np.sin(phi), r * (1 - np.cos(phi)), color=f"C{b}", ls=":", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("world y (m)")
    ax.set_title("Body trajectories (solid) and commanded circles (dotted), v = 0.3 m/s")
    ax.legend(fontsize=7, loc="lower left")
    t = np.arange(tr["x"].shape[1]) * dt
    g_on, g_off = gated
    sw = presets.get_preset(PRESET).swing
    for k, name in ((1, "L2"), (2, "L3")):
        default = float(sw.aep_x_fw[k])
        ax_t.plot(t, tr["aep_target"][g_on, :, k] - default, label=f"{name}, rule 4 on")
        ax_t.plot(t, tr["aep_target"][g_off, :, k] - default, ls="--", label=f"{name}, gated off")
    ax_t.set_xlabel("time (s)")
    ax_t.set_ylabel("swing target − default AEP (m)")
    ax_t.set_title(
        f"Rule-4 targeting on vs gated off (R = {metrics[g_on]['radius_commanded_m']} m)"
    )
    ax_t.legend(fontsize=7)
    fig.savefig(path, dpi=80)
    return path


@scenario("curve", "curve walking: turning radius follows the command; rule 4 gated off")
def run(out: Path, quick: bool) -> ScenarioResult:
    """Curves at several commanded radii, and one radius with rule 4 gated off."""
    v, dt = 0.3, Config().ctrl_dt
    if quick:
        radii, duration, transient = [1.0, 2.0, -4.0], 12.0, 3.0
    else:
        radii, duration, transient = [0.75, 1.0, 2.0, 4.0, -1.0, -2.0], 40.0, 5.0
    gate_radius = 2.0
    batch = build_batch(v, radii + [gate_radius], [False] * len(radii) + [True])
    tr = jax.device_get(trace(batch, Config(duration=duration)))
    metrics = []
    for b, r in enumerate(radii):
        m = curve_metrics(tr, b, v, r, dt, transient)
        m["meets_claim"] = meets_claim(m)
        metrics.append(m)
    g_on, g_off = radii.index(gate_radius), len(radii)
    default = np.asarray(presets.get_preset(PRESET).swing.aep_x_fw)
    dev_off = float(np.abs(tr["aep_target"][g_off] - default).max())
    dev_on = float(np.abs(tr["aep_target"][g_on] - default).max())
    gated = curve_metrics(tr, g_off, v, gate_radius, dt, transient)
    gate = {
        "radius_m": gate_radius,
        "target_deviation_rule4_off_m": dev_off,
        "target_deviation_rule4_on_m": dev_on,
        "rule4_off_run": gated,
        "passed": bool(dev_off == 0.0 and dev_on > TARGET_MOVES and meets_claim(gated)),
    }
    figures = [_figure(tr, metrics, (g_on, g_off), dt, out / "trajectories.png")]
    passed = all(m["meets_claim"] for m in metrics) and gate["passed"]
    claim = (
        "Seed Sect. 3.1/3.3/4: with a yaw-rate command the kinematic body model walks curves: "
        "trajectory radius within 10 % of v/omega for >= 3 radii, inner/outer stance speeds as "
        "the body model, no falls; rule 4 gated off through its channel units -> swing targets "
        "= default AEPs."
    )
    return ScenarioResult("curve", claim, passed, {"runs": metrics, "rule4_gate": gate}, figures)
