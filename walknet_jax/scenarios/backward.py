"""Backward walking (seed Sect. 3.1, 3.3 and 4.2).

Seed: "Both Swing-net 2 and Swing-net 3 can be used for forward and backward walking by simply
using different AEP and PEP memories" (Sect. 3.1); the forward/backward motivation units select
the Target-net memories (Sect. 3.3, Fig. 4); in backward-walking animals rule 1 "shows a
functionally analogous behavior as during forward walking", rule 3 "in principle" too
(Sect. 4.2). Here a negative velocity command switches the backward unit on, which selects the
bw AEP/PEP memories (``target_net.memories``), reverses the PEP sensor and the rule-3 position
(``direction`` = −1), and drives the channels of the backward rules, whose sender→receiver
tables are the forward ones mirrored front↔hind (``rules.backward_rules``).

Claim judged: with Swing-net 2 and 3 at −0.1…−0.3 m/s the hexapod does not fall, its measured
speed is within 15 % of the command, every leg steps with a swing-duration CV ≤ 0.1,
contralateral legs are within 1/6 cycle of anti-phase (the offset of an ideal tetrapod), and the
ipsilateral metachronal wave runs in the walking direction (front → middle → hind leg, each
onset 0.05–0.5 cycle after its anterior neighbour's). A reversal run (forward, then the command
changes sign) shows the switch of the fw/bw units and of the wave.

Negative control (seed Sect. 3.1: "A disadvantage of Swing-net 1 is that it cannot directly be
used for backward walking"): Swing-net 1 lifts the leg by crosstalk from the α joint's
protraction, so in a backward swing (α retracts) the foot is not lifted at all and drags over
the ground (``swing_clearance``), while it clears the ground forward and with nets 2 and 3.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.figure import Figure

from walknet_jax import presets, rollout
from walknet_jax import types as T
from walknet_jax.analysis import gait, plots
from walknet_jax.controller import motivation, rules
from walknet_jax.scenarios import ScenarioResult, scenario
from walknet_jax.types import Config

PRESET = "tuned"
#: Thresholds of the claim (see module docstring).
SPEED_TOLERANCE = 0.15
SWING_CV_MAX = 0.1
CONTRA_MAX_DEVIATION = 1.0 / 6.0
WAVE_PHASE_RANGE = (0.05, 0.5)
MIN_STEPS = 3
#: Ipsilateral (anterior, posterior) leg pairs: L1-L2, L2-L3, R1-R2, R2-R3.
IPSI_PAIRS = ((0, 1), (1, 2), (3, 4), (4, 5))


def _circ_mean(phases) -> float:
    return gait.circular_stats(phases)[0]


def pattern_metrics(swinging, dt: float, body_x, fell, velocity: float, transient: float) -> dict:
    """Gait metrics of one run, JSON-serialisable.

    Args:
        swinging: (T, 6) swing record; dt: sample interval, s; body_x: (T,) world x, m;
        fell: (T,) fall flag; velocity: commanded velocity, m/s; transient: s ignored at start.

    Returns:
        dict with ``fell``, ``speed_m_s``, ``speed_ratio`` (measured / commanded), ``min_steps``,
        ``swing_cv_max``, ``contra_phase`` (3,) R_k relative to L_k in cycles,
        ``contra_deviation_max`` (from 0.5), ``wave_phase`` (4,) onset phase of each posterior
        leg in its anterior neighbour's cycle (L2|L1, L3|L2, R2|R1, R3|R2), cycles.
    """
    sw = np.asarray(swinging)
    cycles = gait.step_cycles(sw, dt, transient=transient)
    durations = gait.swing_durations(sw, dt, transient=transient)
    cv = [float(np.std(d) / np.mean(d)) if len(d) >= 2 else float("nan") for d in durations]
    contra = []
    for k in range(3):
        contra.append(_circ_mean(gait.relative_phases(sw, dt, ref=k, transient=transient)[k + 3]))
    wave = []
    for ant, post in IPSI_PAIRS:
        wave.append(_circ_mean(gait.relative_phases(sw, dt, ref=ant, transient=transient)[post]))
    # Onset phases of every leg in the cycle of the leading front/hind leg of the left side
    # (L1 walking forward, L3 walking backward: the mirror images of each other).
    ref = 0 if velocity >= 0 else 2
    pattern = [_circ_mean(p) for p in gait.relative_phases(sw, dt, ref=ref, transient=transient)]
    speed = gait.body_speed(np.asarray(body_x), dt, transient=transient)
    contra = np.asarray(contra)
    return {
        "velocity_m_s": float(velocity),
        "fell": bool(np.asarray(fell)[-1] > 0.5),
        "speed_m_s": speed,
        "speed_ratio": speed / float(velocity),
        "min_steps": int(min(len(c) for c in cycles)),
        "swing_duration_s": [float(np.mean(d)) if len(d) else float("nan") for d in durations],
        "swing_cv_max": float(np.max(cv)),
        "contra_phase": contra.tolist(),
        "contra_deviation_max": float(np.max(np.abs(contra - 0.5))),
        "wave_phase": wave,
        "pattern_phase": pattern,
    }


def swing_clearance(swinging, foot_z) -> list[float]:
    """Per leg, the highest foot position during swing above the mean stance foot height, m.

    Args:
        swinging: (T, 6) swing record; foot_z: (T, 6) foot z in the body frame, m.

    Returns:
        (6,) list, NaN for a leg that never swings.
    """
    sw, z = np.asarray(swinging) > 0.5, np.asarray(foot_z)
    return [
        float(z[sw[:, j], j].max() - z[~sw[:, j], j].mean()) if sw[:, j].any() else float("nan")
        for j in range(6)
    ]


def mirror_distance(bw: dict, fw: dict) -> float:
    """Largest circular distance (cycles) between the backward pattern and the forward pattern
    with legs mirrored front↔hind (0 = backward walking is forward walking mirrored)."""
    d = gait.circular_distance(np.asarray(bw["pattern_phase"])[rules.MIRROR], fw["pattern_phase"])
    return float(np.nanmax(d))


def meets_claim(m: dict, backward: bool = True) -> bool:
    """Whether one run's metrics meet the claim (module docstring); ``backward`` selects the
    expected wave direction (forward walking: each posterior leg leads, phase 0.5–0.95)."""
    lo, hi = WAVE_PHASE_RANGE if backward else (1 - WAVE_PHASE_RANGE[1], 1 - WAVE_PHASE_RANGE[0])
    wave_ok = all(lo <= p <= hi for p in m["wave_phase"])
    return bool(
        not m["fell"]
        and abs(m["speed_ratio"] - 1.0) <= SPEED_TOLERANCE
        and m["min_steps"] >= MIN_STEPS
        and m["swing_cv_max"] <= SWING_CV_MAX
        and m["contra_deviation_max"] <= CONTRA_MAX_DEVIATION
        and wave_ok
    )


@functools.partial(jax.jit, static_argnames=("cfg",))
def _segment(params, cfg, carry):
    return rollout.simulate(params, cfg, jax.random.key(0), carry=carry)


def chain(velocities, swing_net: int, segment: float):
    """Segments of ``segment`` s at the given velocities (m/s), chained through their carry.

    One compile per ``swing_net`` (same Config for every segment); the first segment starts
    from the preset's start posture with the first velocity's direction.

    Returns:
        (Record of the whole run as numpy arrays, (N_UNITS,) final motivation-unit outputs).
    """
    params = presets.get_preset(PRESET, velocity=velocities[0])
    cfg = Config(duration=segment, swing_net=swing_net)
    carry = rollout.initial_state(params, cfg, jax.random.key(0))
    records = []
    for v in velocities:
        carry, rec = _segment(params.replace(velocity=jnp.float32(v)), cfg, carry)
        records.append(jax.device_get(rec))
    rec = jax.tree_util.tree_map(lambda *x: np.concatenate(x), *records)
    return rec, np.asarray(motivation.outputs(carry[0].activation))


def _footfalls(runs: dict, dt: float, t_window: tuple, path: Path) -> Path:
    nets = sorted({net for net, _ in runs})
    vels = sorted({v for _, v in runs}, reverse=True)
    fig = Figure(figsize=(7.0 * len(nets), 2.6 * len(vels)), layout="constrained")
    axes = fig.subplots(len(vels), len(nets), squeeze=False)
    for (net, v), (sw, m) in runs.items():
        ax = axes[vels.index(v), nets.index(net)]
        title = (
            f"Swing-net {net}, v = {v:+.2f} m/s: speed {m['speed_m_s']:+.3f} m/s, "
            f"wave phases {np.round(m['wave_phase'], 2).tolist()}"
        )
        plots.footfall_diagram(sw, dt, t_start=t_window[0], t_end=t_window[1], ax=ax, title=title)
        ax.title.set_fontsize(8)
    fig.suptitle("Backward walking (tuned preset, kinematic body): black = swing")
    fig.savefig(path, dpi=80)
    return path


def _reversal_figure(rec, dt: float, t_switch: float, path: Path) -> Path:
    fig = Figure(figsize=(9.0, 5.0), layout="constrained")
    ax_x, ax_f = fig.subplots(2, 1, sharex=True, height_ratios=(1, 2))
    t = np.arange(len(rec.x)) * dt
    ax_x.plot(t, rec.x, color="k")
    ax_x.set_ylabel("body x (m)")
    ax_x.set_title("Reversal: +0.2 m/s, then −0.2 m/s (Swing-net 2): body position")
    plots.footfall_diagram(rec.swinging, dt, ax=ax_f, title="Footfall diagram (black = swing)")
    for ax in (ax_x, ax_f):
        ax.axvline(t_switch, color="tab:red", ls="--", label="command −0.2 m/s")
    ax_x.legend(loc="upper right", fontsize=8)
    fig.savefig(path, dpi=80)
    return path


@scenario(
    "backward",
    "backward walking with Swing-net 2/3: bw AEP/PEP memories, mirrored rules, wave reversal",
)
def run(out: Path, quick: bool) -> ScenarioResult:
    """Backward walking at −0.1…−0.3 m/s with Swing-nets 2 and 3, plus a reversal run."""
    dt = Config().ctrl_dt
    if quick:
        velocities, duration, transient = [-0.3], 20.0, 8.0
        t_fw, t_bw, segment = 8.0, 12.0, 4.0
    else:
        velocities, duration, transient = [-0.2, -0.1, -0.3], 40.0, 8.0
        t_fw, t_bw, segment = 10.0, 20.0, 5.0
    n_run, n_fw, n_bw = (round(t / segment) for t in (duration, t_fw, t_bw))
    runs, per_run = {}, []
    for net in (2, 3):
        for v in velocities:
            rec, _ = chain([v] * n_run, net, segment)
            m = pattern_metrics(rec.swinging, dt, rec.x, rec.fell, v, transient)
            m["swing_net"], m["meets_claim"] = net, meets_claim(m)
            m["swing_clearance_m"] = swing_clearance(rec.swinging, rec.foot_z)
            runs[(net, v)] = (rec.swinging, m)
            per_run.append(m)
    # Speed ratio of forward walking at +|v| (same net), for the symmetry check.
    for m in per_run:
        v = m["velocity_m_s"]
        fw, _ = chain([-v] * n_run, m["swing_net"], segment)
        fm = pattern_metrics(fw.swinging, dt, fw.x, fw.fell, -v, transient)
        m["forward_speed_ratio"] = fm["speed_ratio"]
        m["forward_contra_deviation_max"] = fm["contra_deviation_max"]
        m["mirror_distance"] = mirror_distance(m, fm)
    # Negative control: Swing-net 1 backward and forward at the first velocity's |v|.
    net1 = {}
    for name, v in (("backward", velocities[0]), ("forward", -velocities[0])):
        rec, _ = chain([v] * n_run, 1, segment)
        m1 = pattern_metrics(rec.swinging, dt, rec.x, rec.fell, v, transient)
        net1[name] = m1 | {"swing_clearance_m": swing_clearance(rec.swinging, rec.foot_z)}
    rev, units = chain([0.2] * n_fw + [-0.2] * n_bw, 2, segment)
    half = n_fw * round(segment / dt)
    before = pattern_metrics(rev.swinging[:half], dt, rev.x[:half], rev.fell[:half], 0.2, 2.0)
    after = pattern_metrics(
        rev.swinging[half:], dt, rev.x[half:], rev.fell[half:], -0.2, min(4.0, t_bw / 2)
    )
    leg_o = units[T.N_GLOBAL_UNITS :].reshape(-1, 6)  # one row per unit kind
    switched = bool(
        units[T.BACKWARD] > 0.99
        and units[T.FORWARD] < 0.01
        and np.all(leg_o[T.TARGET_BW] > 0.99)
        and np.all(leg_o[T.TARGET_FW] < 0.01)
    )
    reversal_metrics = {
        "forward": before,
        "backward": after,
        "units_switched_to_bw": switched,
        # Forward: each posterior leg leads its anterior neighbour (phase > 0.5); backward: lags.
        "wave_reversed": bool(
            all(p > 0.5 for p in before["wave_phase"]) and all(p < 0.5 for p in after["wave_phase"])
        ),
    }
    figures = [
        _footfalls(runs, dt, (duration - 10.0, duration), out / "footfall_backward.png"),
        _reversal_figure(rev, dt, t_fw, out / "reversal.png"),
    ]
    passed = all(m["meets_claim"] for m in per_run) and switched
    claim = (
        "Seed Sect. 3.1/3.3/4.2: with Swing-net 2 or 3 and the bw AEP/PEP memories selected by "
        "the backward unit, a negative command walks backward: no fall, speed within 15 % of "
        "the command, swing CV <= 0.1, contralateral legs within 1/6 cycle of anti-phase, "
        "metachronal wave front -> hind (in the walking direction)."
    )
    metrics = {"runs": per_run, "reversal": reversal_metrics, "swing_net_1": net1}
    return ScenarioResult("backward", claim, passed, metrics, figures)
