"""Amputation of up to two legs and the middle-leg influence (seed Sect. 4.2).

Seed Sect. 4.2: "Walknet is able to overcome the loss of up to two legs … Only in the case of the
loss of a middle leg, the introduction of a new coordinating influence connecting hind and front
leg becomes necessary", after which front and hind legs of that side alternate (Wendler 1964,
Graham 1977). Claims judged here (kinematic body, preset ``tuned``, random start postures):

1. the loss of up to two legs is overcome "for most configurations" (the seed's words: it
   claims no more): over every mask with ≤ 2 legs removed (``legs.all_masks(2)``, 22 masks) a
   run *walks* with no fall, no divergence and a body speed above ``WALK_SPEED_RATIO`` × the
   command after the transient (the fall judged after the transient: ``fell_after``); a mask
   is *overcome* when at least ``OVERCOME_FRACTION`` of its runs walk; judged: the intact
   animal and every one-leg loss are overcome, and more than half of the two-leg losses are.
   A loss that leaves one side with a single leg (L2+L3, R2+R3) cannot be overcome by a
   statically stable walker at all: whenever that leg swings, the support is the other side's
   line of feet and the centre of mass lies outside it (``single_leg_side_margin_m``: the
   largest stability margin while that leg is off the ground, < 0 in every run);
2. after the loss of a middle leg (L2 or R2), *with* the middle-leg influence
   (``rules.middle_leg_activity``, ``params.rules.gain[5] = 1``), the ipsilateral front leg
   lifts off at phase 0.5 ± 0.1 of the hind leg's step cycle (circular mean over the steps after
   the transient), and the animal walks;
3. *without* it (gain 0) the front–hind phase is not held at 0.5: the front leg follows its
   contralateral partner instead, and at the faster velocities front and hind legs of the
   amputated side swing at the same time, leaving that side without support
   (``frac_side_unsupported``: fraction of the time both remaining legs of the side swing;
   ``frac_unstable``: fraction of the time the centre of mass lies outside the support polygon).

Measured (full version, 22 masks × 7 velocities 0.1–0.75 m/s × 4 start postures, 30 s): 74.2 %
of the runs walk (intact 100 %, one leg lost 98.2 %, two legs 62.9 %; every miss is a fall);
12 of the 15 two-leg losses are overcome (L2+L3 and R2+R3 never walk, L3+R3 in 18 % of the
runs; the others in 50–100 %). Middle-leg loss with the influence:
front–hind phase 0.47–0.56 in all 56 runs (largest error 0.055 cycles), all walk; without it 9 of
56 runs within 0.5 ± 0.1, and front and hind swing together 9.5 % of the time (27 % at 0.75 m/s)
against 0 % with it. But the alternation leaves one foot on that side at any time, and the
body is statically unstable for more of the time with the influence at ≥ 0.5 m/s (41–64 % vs
25–34 % without; ``frac_unstable``), though short enough not to count as a fall.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from walknet_jax import legs, presets, rollout, sweep
from walknet_jax.analysis import gait, plots
from walknet_jax.bodies import kinematic
from walknet_jax.scenarios import ScenarioResult, scenario
from walknet_jax.types import Config

WALK_SPEED_RATIO = 0.5
OVERCOME_FRACTION = 0.5  # a mask is overcome when at least this fraction of its runs walk
SINGLE_LEG_SIDES = {"L2+L3": 0, "R2+R3": 3}  # mask → index of the lone leg of that side
TRANSIENT = 10.0  # s
PHASE_TARGET, PHASE_TOL = 0.5, 0.1  # cycles: front lift-off in the hind leg's cycle
MIDDLE_GAIN = 5  # index of the middle-leg influence in params.rules.gain (types.RULE_NAMES)
FULL = {"velocities": (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.75), "seeds": 4, "duration": 30.0}
QUICK = {"velocities": (0.3, 0.6), "seeds": 1, "duration": 20.0}
#: m/s: footfall diagrams of the L2 amputee with vs without the influence (quick: its fastest).
FIGURE_VELOCITY = 0.75


def _runs(velocities, n_seeds):
    """Run table: (kind, mask name, middle-leg gain, velocity, start-posture index)."""
    rows = [
        ("matrix", legs.mask_name(m), 1.0, v, s)
        for m in legs.all_masks(2)
        for v in velocities
        for s in range(n_seeds)
    ]
    rows += [
        ("middle", m, g, v, s)
        for m in ("L2", "R2")
        for g in (1.0, 0.0)
        for v in velocities
        for s in range(n_seeds)
    ]
    return pd.DataFrame(rows, columns=["kind", "amputated", "middle_gain", "velocity", "seed"])


def _batched(table: pd.DataFrame):
    base = presets.get_preset("tuned")
    n = len(table)
    masks = np.stack([legs.parse_mask(m) for m in table["amputated"]])
    gain = np.broadcast_to(np.asarray(base.rules.gain), (n, base.rules.gain.shape[0])).copy()
    gain[:, MIDDLE_GAIN] = table["middle_gain"].to_numpy()
    p = rollout.batch_params(base, n)
    return p.replace(
        velocity=jnp.asarray(table["velocity"].to_numpy(), jnp.float32),
        leg_mask=jnp.asarray(masks, jnp.float32),
        start_phase=sweep.start_phases(0, table["seed"].to_numpy()),
        rules=p.rules.replace(gain=jnp.asarray(gain, jnp.float32)),
    )


def front_hind_phase(swinging, dt, side: int) -> tuple[float, float]:
    """Circular mean phase (cycles) and resultant length of the front leg's swing onsets in the
    ipsilateral hind leg's step cycle (``side`` 0 left, 1 right), after the transient."""
    front, hind = 3 * side, 3 * side + 2
    ph = gait.relative_phases(swinging, dt, ref=hind, transient=TRANSIENT)[front]
    return gait.circular_stats(ph)


def fell_after(margin, dt: float, i0: int) -> bool:
    """Whether the kinematic body's fall criterion (static stability margin < 0 for longer than
    ``kinematic.FALL_TIME``) is met after sample ``i0``, (T,) margin in m. The body's own
    ``fell`` flag is sticky from t = 0, so a random start posture that is briefly unstable would
    mark the whole run; the walk is judged after the transient, like every gait statistic."""
    bad = np.asarray(margin)[i0:] < 0
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return bool(np.any((ends - starts) * dt > kinematic.FALL_TIME))


def analyse(rec, table: pd.DataFrame, dt: float) -> pd.DataFrame:
    """One row per run: walks, speed, fall, stability and (middle-leg runs) front–hind phase."""
    i0 = round(TRANSIENT / dt)
    rows = []
    for i, r in enumerate(table.itertuples()):
        mask = legs.parse_mask(r.amputated)
        sw = np.asarray(rec.swinging[i]) > 0.5
        speed = gait.body_speed(rec.x[i], dt, transient=TRANSIENT)
        fell = fell_after(rec.stability_margin[i], dt, i0)
        diverged = bool(np.asarray(rec.diverged[i]).any())
        row = {
            "speed_mps": speed,
            "fell": fell,
            "fell_in_transient": bool(np.asarray(rec.fell[i])[i0]),
            "walks": (not fell) and (not diverged) and speed > WALK_SPEED_RATIO * r.velocity,
            "frac_unstable": float(np.mean(np.asarray(rec.stability_margin[i])[i0:] < 0)),
        }
        lone_margin = np.nan
        if r.amputated in SINGLE_LEG_SIDES:  # margin while the side's only leg is off the ground
            off = np.asarray(rec.contact[i])[i0:, SINGLE_LEG_SIDES[r.amputated]] < 0.5
            margin = np.asarray(rec.stability_margin[i])[i0:]
            lone_margin = float(margin[off].max()) if off.any() else np.nan
        row["lone_leg_off_max_margin_m"] = lone_margin
        phase, length, unsupported = np.nan, np.nan, np.nan
        if r.kind == "middle":
            side = 0 if r.amputated.startswith("L") else 1
            phase, length = front_hind_phase(sw * mask, dt, side)
            both = sw[i0:, 3 * side] & sw[i0:, 3 * side + 2]
            unsupported = float(both.mean())
        row |= {"phase_front_hind": phase, "phase_R": length, "frac_side_unsupported": unsupported}
        rows.append(row)
    return pd.concat([table.reset_index(drop=True), pd.DataFrame(rows)], axis=1)


def middle_figure(rec, table, dt, velocity, path) -> Figure:
    """Footfall diagrams of the L2 amputee at ``velocity`` (m/s, start posture 0), with vs
    without the influence, and the front–hind phase over velocity for both (all runs)."""
    fig = Figure(figsize=(8.5, 9.0), layout="constrained")
    axes = fig.subplots(3, 1, height_ratios=[1, 1, 1.2])
    for ax, gain in zip(axes[:2], (1.0, 0.0)):
        sel = (
            (table["kind"] == "middle")
            & (table["amputated"] == "L2")
            & (table["middle_gain"] == gain)
            & np.isclose(table["velocity"], velocity)
            & (table["seed"] == 0)
        )
        i = int(np.flatnonzero(sel)[0])
        row = table.iloc[i]
        plots.footfall_diagram(
            rec.swinging[i],
            dt,
            leg_mask=legs.parse_mask("L2"),
            t_start=TRANSIENT,
            t_end=TRANSIENT + 6.0,
            ax=ax,
        )
        state = "with" if gain else "without"
        ax.set_title(
            f"L2 amputee at {velocity} m/s, {state} the middle-leg influence: L1 lifts at "
            f"phase {row['phase_front_hind']:.2f} of L3's cycle; L1+L3 both swinging "
            f"{100 * row['frac_side_unsupported']:.0f} % of the time",
            fontsize=8,
        )
    ax = axes[2]
    mid = table[table["kind"] == "middle"]
    for (m, gain), grp in mid.groupby(["amputated", "middle_gain"]):
        label = f"{m} removed, {'with' if gain else 'without'} influence"
        ax.plot(grp["velocity"], grp["phase_front_hind"], "o" if gain else "x", label=label)
    ax.axhspan(PHASE_TARGET - PHASE_TOL, PHASE_TARGET + PHASE_TOL, color="tab:green", alpha=0.15)
    ax.set_ylim(0.0, 1.0)
    ax.set_xlabel("commanded velocity (m/s)")
    ax.set_ylabel("front lift-off phase in hind cycle (cycles)")
    ax.set_title("Front–hind phase after middle-leg loss (green: claim 0.5 ± 0.1)", fontsize=9)
    ax.legend(fontsize=7, ncols=2)
    fig.savefig(path, dpi=100)
    return fig


def _legs_lost(masks) -> np.ndarray:
    """(N,) number of legs amputated in each mask string."""
    return np.array([int(6 - legs.parse_mask(m).sum()) for m in masks])


def matrix_metrics(matrix: pd.DataFrame) -> tuple[dict, bool]:
    """Metrics of the mask × velocity × posture runs, and whether the seed's claim holds for
    them (every one-leg loss and most two-leg losses overcome, one leg alone on a side
    statically unstable)."""
    n_lost = _legs_lost(matrix["amputated"])
    per_mask = matrix.groupby("amputated", sort=False)["walks"].mean()
    lost = _legs_lost(per_mask.index)
    overcome = per_mask >= OVERCOME_FRACTION
    lone = matrix.loc[matrix["amputated"].isin(list(SINGLE_LEG_SIDES)), "lone_leg_off_max_margin_m"]
    metrics = {
        "fraction_runs_walk": float(matrix["walks"].mean()),
        "fraction_intact_walk": float(matrix.loc[n_lost == 0, "walks"].mean()),
        "fraction_one_leg_walk": float(matrix.loc[n_lost == 1, "walks"].mean()),
        "fraction_two_legs_walk": float(matrix.loc[n_lost == 2, "walks"].mean()),
        "runs_fell": int(matrix["fell"].sum()),
        "runs_too_slow": int((~matrix["fell"] & ~matrix["walks"]).sum()),
        "fraction_walking_by_mask": {m or "intact": float(f) for m, f in per_mask.items()},
        "one_leg_masks_overcome": int(overcome[lost == 1].sum()),
        "two_leg_masks_overcome": int(overcome[lost == 2].sum()),
        "two_leg_masks": int((lost == 2).sum()),
        "masks_not_overcome": sorted(m or "intact" for m in per_mask.index[~overcome]),
        "single_leg_side_margin_m": float(lone.max()),
        "masks_not_always_walking": sorted(
            {m or "intact" for m in matrix.loc[~matrix["walks"], "amputated"]}
        ),
    }
    passed = (
        bool(overcome[lost <= 1].all())
        and metrics["two_leg_masks_overcome"] > metrics["two_leg_masks"] / 2
        and metrics["single_leg_side_margin_m"] < 0.0
    )
    return metrics, passed


def middle_metrics(mid: pd.DataFrame) -> tuple[dict, bool]:
    """Metrics of the L2 / R2 amputees with and without the middle-leg influence, and whether
    the seed's claim holds (front and hind legs alternate with it, not without it)."""
    with_ = mid[mid["middle_gain"] == 1.0]
    without = mid[mid["middle_gain"] == 0.0]
    err = lambda d: gait.circular_distance(d["phase_front_hind"], PHASE_TARGET)
    per_v = {}
    for v, grp in mid.groupby("velocity"):
        w, wo = grp[grp["middle_gain"] == 1.0], grp[grp["middle_gain"] == 0.0]
        per_v[f"{v}"] = {
            "phase_with": [round(float(x), 3) for x in w["phase_front_hind"]],
            "phase_without": [round(float(x), 3) for x in wo["phase_front_hind"]],
            "side_unsupported_with": float(w["frac_side_unsupported"].mean()),
            "side_unsupported_without": float(wo["frac_side_unsupported"].mean()),
            "frac_unstable_with": float(w["frac_unstable"].mean()),
            "frac_unstable_without": float(wo["frac_unstable"].mean()),
        }
    metrics = {
        "with_influence_max_phase_error_cycles": float(err(with_).max()),
        "with_influence_fraction_in_tolerance": float(np.mean(err(with_) <= PHASE_TOL)),
        "with_influence_all_walk": bool(with_["walks"].all()),
        "without_influence_max_phase_error_cycles": float(err(without).max()),
        "without_influence_fraction_in_tolerance": float(np.mean(err(without) <= PHASE_TOL)),
        "without_influence_all_walk": bool(without["walks"].all()),
        "side_unsupported_with": float(with_["frac_side_unsupported"].mean()),
        "side_unsupported_without": float(without["frac_side_unsupported"].mean()),
        "per_velocity": per_v,
    }
    passed = (
        metrics["with_influence_fraction_in_tolerance"] == 1.0
        and metrics["with_influence_all_walk"]
        and metrics["without_influence_fraction_in_tolerance"] < 1.0
    )
    return metrics, passed


@scenario(
    "amputation",
    "≤ 2 legs removed (22 masks): most configurations walk; middle-leg loss: front–hind phase 0.5 ± 0.1 with the "
    "middle-leg influence, not without",
)
def run(out: Path, quick: bool) -> ScenarioResult:
    """All ≤ 2-leg masks × velocities × start postures, plus L2 / R2 amputees with and without
    the middle-leg influence (``QUICK`` or ``FULL`` sizes)."""
    size = QUICK if quick else FULL
    cfg = Config(duration=size["duration"])
    dt = cfg.ctrl_dt
    table = _runs(size["velocities"], size["seeds"])
    keys = jax.random.split(jax.random.key(0), len(table))
    rec = jax.device_get(rollout.rollout_batch(_batched(table), cfg, keys))
    res = analyse(rec, table, dt)
    out = Path(out)
    matrix = res[res["kind"] == "matrix"]
    walk = matrix.groupby(["amputated", "velocity"], sort=False)["walks"].mean().unstack()
    walk.to_csv(out / "walk_matrix.csv")
    res.to_csv(out / "runs.csv", index=False)
    mpath = out / "amputation_matrix.png"
    plots.amputation_matrix(
        walk, path=mpath, title="Walking after amputation (tuned, kinematic body)"
    )
    fpath = out / "middle_leg.png"
    fig_v = FIGURE_VELOCITY if FIGURE_VELOCITY in size["velocities"] else size["velocities"][-1]
    middle_figure(rec, res, dt, fig_v, fpath)
    masks, masks_pass = matrix_metrics(matrix)
    middle, middle_pass = middle_metrics(res[res["kind"] == "middle"])
    metrics = {
        "velocities_mps": list(size["velocities"]),
        "start_postures": size["seeds"],
        "duration_s": size["duration"],
        "masks": len(legs.all_masks(2)),
        **masks,
        **middle,
        "figure_velocity_mps": fig_v,
    }
    claim = (
        "The loss of up to two legs is overcome for most configurations (every one-leg loss and "
        "most two-leg losses; one leg alone on a side cannot support the body statically); after "
        f"losing a middle leg the ipsilateral front and hind legs alternate (phase {PHASE_TARGET} ± {PHASE_TOL}) with the middle-leg influence and "
        "not without it (seed Sect. 4.2)."
    )
    return ScenarioResult("amputation", claim, masks_pass and middle_pass, metrics, [mpath, fpath])
