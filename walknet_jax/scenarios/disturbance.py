"""Disturbances during stance and swing obstruction (seed Sect. 4.3).

Seed Sect. 4: Walknet shows "stable reactions to various disturbances during stance or swing";
the disturbances are those of the insect experiments it cites: a stance foot pushed forward,
backward, inward or outward (Bartling and Schmitz 2000, Cruse 1985b) and a swing prolonged "up
to … more than the duration of a stance movement" (Dean and Wendler 1982, Schumm and Cruse 2006).
Claim judged here, as the seed states it: after at least 95 % of the disturbances
(``MIN_FRACTION``) the walk is back in *a* stable pattern within 3 steps of the disturbed leg —
``pattern.LOCAL_STEPS`` (5) consecutive steps of that leg that match their own mean pattern,
starting at step 3 or earlier (``pattern.steps_to_convergence(…, local=True)``), no fall. Beside
it, and not judged, the two stricter readings: back in the *same* pattern as the undisturbed run
within 3 steps (``fraction_recovered_within_3_steps``, ``pattern.steps_to_recovery``), and
converged to the walk's own final pattern within 3 steps (``fraction_final_within_3_steps``).

Setup (kinematic body, preset ``tuned``): the undisturbed run settles into a periodic
coordination pattern (checked: ``ref_stable``); the same run is repeated with one disturbance of
one leg, starting at a time taken from the undisturbed record:

* push: 0.2 s into a stance of the leg (after ``T_DISTURB``), the foot is moved ``PUSH_M`` in
  the body frame (+x forward, −x backward, towards or away from the body midline) over
  ``PUSH_S``; the Stance-net then carries it on from the displaced position (the kinematic body
  has no spring pulling it back, like the insect that "does not appear to return to the
  reference value", seed Sect. 4.3);
* hold: ``HOLD_AFTER_S`` into a swing, the leg's joint velocities are held at zero for
  ``HOLD_FACTOR`` × the reference stance duration; its swing state stays on.

Steps are counted from the disturbed leg's first lift-off after the disturbance ends (step 1);
the definitions of matching patterns are in ``pattern``'s module doc (every leg's swing-onset
phase within 0.1 cycles, the period within 15 %).

Measured (full version, 81 disturbances of L1, L2, L3 at 0.4, 0.5, 0.75 m/s, 4 and 8 cm pushes,
2026-12-20, integer step clock; ``results/scenarios/disturbance``): 79 (97.5 %) in a stable
pattern within 3 steps (the judged reading), 73 back in the same pattern, 78 converged to their
final pattern within 3 steps (on the float clock of 2026-12-14: 72 and 77); sideways pushes
always within 1 step. Misses of the same-pattern reading: at 0.4 m/s (tetrapod) the held swings
of every leg and the forward pushes of L1 end, within 1–2 steps, in a stable pattern other than
the undisturbed one; at 0.5 m/s the held swings of L1 and L3 need 4 and 8 steps; at 0.75 m/s two
backward pushes need 4 steps.

The 0.4 m/s misses are not slow recoveries: at 0.4 m/s ``tuned`` has several stable patterns.
From 128 of the random-start scenario's starts at 0.4 m/s (``random_start.run_batch``, 30 s,
2026-12-14) every run ends in a stable pattern, with R1's swing onset at phase ≈ 0.32 (43 runs),
≈ 0.5 (50) or ≈ 0.67 (35) of L1's cycle: a disturbance can move the walk from one to another.

With ``tuned_coupled`` (the preset that converges from random starts; full version with
``tuned`` mapped to it, 2026-12-14, CPU): 75 of 81 within 3 steps, 80 of 81 in *a* stable
pattern within 3 steps; the misses are again at 0.4 m/s (held swings of L1, L2, L3 and the
forward pushes of L1 settle in 1-2 steps into another stable pattern), plus L2's held swing at
0.75 m/s (7 steps).
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.figure import Figure

from walknet_jax import kinematics, legs, presets, rollout
from walknet_jax.analysis import gait, plots
from walknet_jax.scenarios import ScenarioResult, pattern, scenario
from walknet_jax.types import Config

QUICK_VELOCITIES = (0.4, 0.5)  # m/s: quick version
FULL_VELOCITIES = (0.4, 0.5, 0.75)  # m/s: all periodic for `tuned` (0.2-0.3 m/s are not)
T_DISTURB = 12.0  # s: the disturbance starts at the first suitable moment after this
PUSH_M = (0.04, 0.08)  # m: foot displacements of a push ("a few cm"; the largest in quick)
PUSH_S = 0.1  # s: duration of a push
PUSH_AFTER_S = 0.2  # s after stance onset
HOLD_AFTER_S = 0.08  # s after swing onset (the foot is off the ground)
HOLD_FACTOR = 1.5  # × reference stance duration
MAX_STEPS = 3  # the claim: in a stable pattern from this step of the disturbed leg or earlier
MIN_FRACTION = 0.95  # the claim: after this fraction of the disturbances
KINDS = ("forward", "backward", "inward", "outward", "swing hold")


def push_vector(kind: str, leg: int, size: float) -> np.ndarray:
    """(3,) body-frame displacement (m) of a push of ``kind`` and ``size`` (m) on ``leg``."""
    side = legs.SIDE[leg]  # +1 left: inward is −y on the left, +y on the right
    return {
        "forward": np.array([size, 0.0, 0.0]),
        "backward": np.array([-size, 0.0, 0.0]),
        "inward": np.array([0.0, -side * size, 0.0]),
        "outward": np.array([0.0, side * size, 0.0]),
        "swing hold": np.zeros(3),
    }[kind]


def make_perturbation(leg_onehot, t_on, t_off, push, hold):
    """A ``rollout.Perturbation`` from (traced) arrays, so one program serves a batch of them.

    Args:
        leg_onehot: (6,) 1 for the disturbed leg.
        t_on: () start of the disturbance window, s.
        t_off: () end of the disturbance window, s.
        push: (3,) total body-frame foot displacement of a push over the window, m.
        hold: () 1 = hold the swinging leg's joint velocities at zero during the window.
    """

    def perturb(params, cfg, sensors, ctrl_state, body_state, commands):
        del params
        on = ((sensors.time >= t_on) & (sensors.time < t_off)).astype(jnp.float32)
        rate = push * cfg.ctrl_dt / jnp.maximum(t_off - t_on, cfg.ctrl_dt)
        stance_leg = leg_onehot * (1.0 - ctrl_state.swinging) * on * (1.0 - hold)
        feet = kinematics.forward_kinematics(body_state.joint_angles)
        moved = kinematics.inverse_kinematics(feet + stance_leg[:, None] * rate[None, :])[0]
        q = jnp.where(stance_leg[:, None] > 0.5, moved, body_state.joint_angles)
        held = leg_onehot * ctrl_state.swinging * on * hold
        qdot = commands.joint_velocities * (1.0 - held[:, None])
        return body_state.replace(joint_angles=q), commands.replace(joint_velocities=qdot)

    return perturb


@functools.partial(jax.jit, static_argnames=("cfg",))
def run_batch(params, cfg: Config, leg_onehot, t_on, t_off, push, hold):
    """Rollouts of one hexapod under a batch of disturbances (leading axis of the arrays)."""

    def one(o, a, b, p, h):
        perturb = make_perturbation(o, a, b, p, h)
        return rollout.simulate(params, cfg, jax.random.key(0), perturb=perturb)[1]

    return jax.vmap(one)(leg_onehot, t_on, t_off, push, hold)


def disturbance_times(reference, dt, leg: int):
    """Start (s) of the push (stance) and of the hold (swing) of ``leg`` after ``T_DISTURB``,
    and the reference stance duration (s), from the undisturbed swing record."""
    on = gait.swing_onsets(reference, dt)[leg]
    down = gait.stance_onsets(reference, dt)[leg]
    t_push = down[down >= T_DISTURB][0] + PUSH_AFTER_S
    t_hold = on[on >= T_DISTURB][0] + HOLD_AFTER_S
    stance = float(np.median(gait.stance_durations(reference, dt, transient=T_DISTURB)[leg]))
    return float(t_push), float(t_hold), stance


def _footfall(ax, sw, dt, spec, res):
    kind, leg, size, t_on, t_off = spec
    plots.footfall_diagram(sw, dt, t_start=t_on - 3.0, t_end=t_off + 8.0, ax=ax)
    ax.axvspan(t_on, t_off, color="tab:red", alpha=0.3, lw=0)
    steps = res["steps"]
    if steps is not None:  # mark the lift-off that starts the first recovered step
        y = len(legs.LEG_NAMES) - 1 - leg
        ax.plot(res["starts_s"][steps - 1], y + 0.55, "v", color="tab:blue", ms=7)
    what = kind if kind == "swing hold" else f"push {kind} {100 * size:.0f} cm"
    label = f"recovered at step {steps} (blue mark)" if steps else "not recovered"
    ax.set_title(f"{legs.LEG_NAMES[leg]} {what} (red span): {label}", fontsize=9)


def figure(records, dt, specs, results, velocity, path) -> Figure:
    """Footfall diagrams of disturbed runs, the disturbance shaded, one panel each."""
    fig = Figure(figsize=(8.0, 1.9 * len(specs) + 0.6), layout="constrained")
    axes = fig.subplots(len(specs), 1, squeeze=False)[:, 0]
    for ax, sw, spec, res in zip(axes, records, specs, results):
        _footfall(ax, sw, dt, spec, res)
    fig.suptitle(f"Disturbances at {velocity} m/s (tuned, kinematic body); black = swing")
    fig.savefig(path, dpi=90)
    return fig


#: Per-disturbance step counts (row key) → the metric of the fraction within ``MAX_STEPS``: the
#: judged reading first, then the two stricter ones (module doc).
_READINGS = {
    "steps_to_stable_pattern": "fraction_stable_pattern_within_3_steps",
    "steps_to_recovery": "fraction_recovered_within_3_steps",
    "steps_to_final": "fraction_final_within_3_steps",
}


def _fraction_within(rows, key: str) -> float:
    """Fraction of ``rows`` whose ``key`` step count is at most ``MAX_STEPS`` (None: never)."""
    return float(np.mean([r[key] is not None and r[key] <= MAX_STEPS for r in rows]))


def _specs(reference, dt, disturbed, sizes):
    specs, arrays = [], []
    for leg in disturbed:
        t_push, t_hold, stance = disturbance_times(reference, dt, leg)
        for kind in KINDS:
            hold = kind == "swing hold"
            for size in (0.0,) if hold else sizes:
                t_on = t_hold if hold else t_push
                t_off = t_on + (HOLD_FACTOR * stance if hold else PUSH_S)
                specs.append((kind, leg, size, t_on, t_off))
                arrays.append(
                    (np.eye(6)[leg], t_on, t_off, push_vector(kind, leg, size), float(hold))
                )
    return specs, [jnp.asarray(np.stack(a), jnp.float32) for a in zip(*arrays)]


def effect(rec, ref, i: int, spec) -> dict:
    """What disturbance ``i`` did: the foot-x offset from the reference at its end (m; pushes
    along x) and the duration of the disturbed leg's swing that contains its start (s)."""
    _, leg, _, t_on, t_off = spec
    k = int(np.searchsorted(np.asarray(ref.time), t_off - 1e-6))
    sw = np.asarray(rec.swinging[i, :, leg]) > 0.5
    j = int(np.searchsorted(np.asarray(ref.time), t_on - 1e-6))
    a, b = j, j
    while a > 0 and sw[a - 1]:
        a -= 1
    while b < sw.size and sw[b]:
        b += 1
    return {
        "foot_x_offset_m": float(rec.foot_x[i, k, leg] - ref.foot_x[k, leg]),
        "swing_at_start_s": float((b - a) * (ref.time[1] - ref.time[0])) if sw[j] else 0.0,
    }


def run_velocity(velocity: float, disturbed, sizes, cfg: Config):
    """Every disturbance of ``disturbed`` legs at one velocity.

    Returns:
        (specs, (B, T, 6) swing records, recovery results, effects (:func:`effect`), (B,) fell
        flags, reference stance duration of each disturbed leg (s)).
    """
    dt = cfg.ctrl_dt
    params = presets.get_preset("tuned", velocity=velocity)
    ref = jax.device_get(rollout.rollout(params, cfg, jax.random.key(0)))
    reference = np.asarray(ref.swinging)
    specs, batch = _specs(reference, dt, disturbed, sizes)
    rec = jax.device_get(run_batch(params, cfg, *batch))
    results, effects = [], []
    for i, spec in enumerate(specs):
        leg, t_off = spec[1], spec[4]
        results.append(pattern.steps_to_recovery(rec.swinging[i], reference, dt, leg, t_off))
        # Judged: steps until *a* stable pattern (perhaps another than the reference's); and
        # the walk's own final pattern (stricter).
        conv = pattern.steps_to_convergence(rec.swinging[i], dt, leg, t_min=t_off, local=True)
        found = {"steps_to_stable_pattern": conv["local_steps"], "steps_to_final": conv["steps"]}
        effects.append(effect(rec, ref, i, spec) | found)
    fell = np.asarray(rec.fell).any(axis=1)
    stance = {leg: disturbance_times(reference, dt, leg)[2] for leg in disturbed}
    return specs, np.asarray(rec.swinging), results, effects, fell, stance


@scenario(
    "disturbance",
    "stance pushes (fw/bw/in/out), a swing held > one stance: stable pattern within 3 steps",
)
def run(out: Path, quick: bool) -> ScenarioResult:
    """Disturb L2 at 0.4 and 0.5 m/s with 8 cm pushes (quick), or L1, L2, L3 at 0.4, 0.5 and
    0.75 m/s with 4 and 8 cm pushes (full); count the steps to recovery of each."""
    cfg = Config(duration=25.0)
    dt = cfg.ctrl_dt
    velocities = QUICK_VELOCITIES if quick else FULL_VELOCITIES
    disturbed = (1,) if quick else (0, 1, 2)
    sizes = PUSH_M[-1:] if quick else PUSH_M
    out = Path(out)
    rows, figures = [], []
    for v in velocities:
        specs, sw, results, effects, fell, stance = run_velocity(v, disturbed, sizes, cfg)
        for spec, r, e, f in zip(specs, results, effects, fell):
            kind, leg, size, t_on, t_off = spec
            rows.append(
                e
                | {
                    "velocity_mps": v,
                    "leg": legs.LEG_NAMES[leg],
                    "kind": kind,
                    "push_m": size,
                    "t_on_s": t_on,
                    "duration_s": t_off - t_on,
                    "steps_to_recovery": r["steps"],
                    "steps_checked": r["n_steps"],
                    "deviation_step1_cycles": float(r["deviation"][0]),
                    "reference_period_s": r["ref_period_s"],
                    "reference_stable": r["ref_stable"],
                    "reference_stance_s": stance[leg],
                    "fell": bool(f),
                }
            )
        # Figure per velocity: leg L2, the largest push of each kind, and the hold.
        pick = [i for i, s in enumerate(specs) if s[1] == 1 and s[2] in (0.0, sizes[-1])]
        if pick:
            path = out / f"disturbance_footfall_{v}mps.png"
            figure(sw[pick], dt, [specs[i] for i in pick], [results[i] for i in pick], v, path)
            figures.append(path)
    within = {key: _fraction_within(rows, key) for key in _READINGS}
    steps = [r["steps_to_recovery"] for r in rows]
    ok = all(r["reference_stable"] and not r["fell"] for r in rows)
    passed = ok and within["steps_to_stable_pattern"] >= MIN_FRACTION
    metrics = {
        "velocities_mps": list(velocities),
        "push_sizes_m": list(sizes),
        "push_s": PUSH_S,
        "hold_factor_of_stance": HOLD_FACTOR,
        **{name: within[key] for key, name in _READINGS.items()},
        "worst_steps_to_recovery": max(s if s is not None else 99 for s in steps),
        "mean_steps_to_recovery": float(np.mean([s if s is not None else 99 for s in steps])),
        "n_disturbances": len(rows),
        "runs": rows,
    }
    claim = (
        f"After ≥ {100 * MIN_FRACTION:.0f} % of stance pushes (4 directions) and swings held "
        f"longer than one stance, the walk is in a stable pattern within {MAX_STEPS} steps of "
        "the disturbed leg, no fall (seed Sect. 4: 'stable reactions to various disturbances')."
    )
    return ScenarioResult("disturbance", claim, passed, metrics, figures)
