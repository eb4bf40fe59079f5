"""Why MJX hind-leg amputees fall, and what the posture adaptation changes (figures + numbers).

Runs ``mjx_diagnostics.probe`` for the intact hexapod and the L3 / R3 amputees at 0.1, 0.25 and
0.4 m/s × start postures (``sweep.start_phases``, seed 0), once with ``tuned_mjx`` and once with
its posture adaptation switched off (``swing.amputation_shift_x/_y`` = 0, i.e. ``tuned_mjx`` as
it was before the adaptation), and writes to ``--out`` (default ``results/mjx_amputation``):

* ``analysis.csv``: one row per run (``mjx_diagnostics.analyse``);
* ``analysis.json``: the numbers per mask and condition (falls, CoM outside the support polygon
  while each leg swings, servo torques, height error and tilt, speed), with provenance;
* ``fall_anatomy.png``: a typical R3 amputee without the adaptation (the ipsilateral middle leg
  swings at the fall's onset; the median fall time of those), from 2.5 s before the onset to the
  fall (footfalls, stability margin, roll and pitch, height, loads), and the same start with it;
* ``support_polygon.png``: top view of feet, support polygon and CoM just after the onset of
  that fall, and at the same moment with the adaptation;
* ``margin_by_swing.png``: the stability margin while each leg swings, per mask and condition.

CPU (2 cores, shared), default sizes: about 10 min::

    nice -n 10 python sweeps/research/mjx_amputation_analysis.py
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from walknet_jax import legs, presets, rollout, sweep
from walknet_jax.analysis import plots
from walknet_jax.bodies import mjx_body, mjx_diagnostics
from walknet_jax.types import Config

PRESET = "tuned_mjx"
MASKS = ("", "L3", "R3")
CONDITIONS = ("unadapted", "adapted")
MARGIN_CLIP = 40.0  # cm, margin plot range


def _table(velocities, n_postures: int) -> pd.DataFrame:
    rows = [
        (c, m, v, s)
        for c in CONDITIONS
        for m in MASKS
        for v in velocities
        for s in range(n_postures)
    ]
    return pd.DataFrame(rows, columns=["condition", "amputated", "velocity", "posture"])


def _params(table: pd.DataFrame):
    base = presets.get_preset(PRESET)
    p = rollout.batch_params(base, len(table))
    off = jnp.asarray((table["condition"] == "adapted").to_numpy(), jnp.float32)[:, None, None]
    sw = p.swing.replace(
        amputation_shift_x=p.swing.amputation_shift_x * off,
        amputation_shift_y=p.swing.amputation_shift_y * off,
    )
    masks = np.stack([legs.parse_mask(m) for m in table["amputated"]])
    return p.replace(
        swing=sw,
        velocity=jnp.asarray(table["velocity"].to_numpy(), jnp.float32),
        leg_mask=jnp.asarray(masks, jnp.float32),
        start_phase=sweep.start_phases(0, table["posture"].to_numpy()),
    )


def _summary(res: pd.DataFrame, out: dict, transient_steps: int) -> dict:
    """Numbers per (condition, mask): falls, margins while each leg swings, torques, tilt."""
    until = np.where(res["fell"], (res["onset_s"] / 0.01).fillna(0).astype(int), -1)
    until = np.where(until < 0, out["margin"].shape[1], until)
    doc = {}
    for (cond, mask), grp in res.groupby(["condition", "amputated"], sort=False):
        idx = grp.index.to_numpy()
        sub = {k: v[idx] for k, v in out.items()}
        margins = {}
        for k, name in enumerate(legs.LEG_NAMES):
            m = mjx_diagnostics.margin_while_swinging(sub, k, until[idx], transient_steps)
            if m.size:
                margins[name] = {
                    "median_m": round(float(np.median(m)), 4),
                    "frac_negative": round(float(np.mean(m < 0)), 3),
                }
        fell = grp[grp["fell"]]
        doc[f"{cond}/{mask or 'intact'}"] = {
            "runs": len(grp),
            "fell": int(grp["fell"].sum()),
            "walks": int((~grp["fell"] & (grp["speed_ratio"] > 0.5)).sum()),
            "median_fall_s": float(fell["t_fall_s"].median()) if len(fell) else None,
            "swinging_at_fall_onset": fell["swinging_at_onset"].value_counts().to_dict(),
            "median_onset_margin_m": float(fell["onset_margin_m"].median()) if len(fell) else None,
            "frac_unstable_median": round(float(grp["frac_unstable"].median()), 3),
            "margin_while_swinging": margins,
            "max_torque_ratio": round(float(grp["max_torque_ratio"].max()), 3),
            "frac_saturated_max": round(float(grp["frac_saturated"].max()), 4),
            "height_error_at_onset_m": [
                round(float(x), 4) for x in fell["height_error_at_onset_m"]
            ],
            "max_roll_deg_median": round(float(grp["max_roll_deg"].median()), 1),
            "max_pitch_deg_median": round(float(grp["max_pitch_deg"].median()), 1),
            "speed_ratio_median": round(float(grp["speed_ratio"].median()), 3),
        }
    return doc


def _pick(res: pd.DataFrame) -> tuple[int, int]:
    """A typical unadapted R3 fall (R2, the ipsilateral middle leg, swinging at its onset; the
    median fall time among those) and the adapted run from the same start."""
    cand = res[(res["condition"] == "unadapted") & (res["amputated"] == "R3") & res["fell"]]
    typical = cand[cand["swinging_at_onset"].str.contains("R2")]
    cand = typical if len(typical) else cand
    order = cand.sort_values("t_fall_s")
    i = int(order.index[len(order) // 2])
    r = res.loc[i]
    same = res[
        (res["condition"] == "adapted")
        & (res["amputated"] == "R3")
        & np.isclose(res["velocity"], r["velocity"])
        & (res["posture"] == r["posture"])
    ]
    return i, int(same.index[0])


def fall_anatomy(res, out, i, j, dt, path) -> None:
    """Footfalls, margin, roll/pitch, height and loads of run i (falls) and run j (adapted)."""
    r = res.loc[i]
    t1 = round(r["t_fall_s"] / dt) + 30
    t0 = max(round(r["onset_s"] / dt) - 250, 0)
    fig = Figure(figsize=(11, 9), layout="constrained")
    axes = fig.subplots(5, 2, sharex="col", height_ratios=[1.2, 1, 1, 1, 1.2])
    for col, (k, label) in enumerate(((i, "without posture adaptation"), (j, "with it"))):
        t = np.arange(t0, min(t1, out["margin"].shape[1])) * dt
        sl = slice(t0, t0 + len(t))
        mask = legs.parse_mask(res.loc[k, "amputated"])
        plots.footfall_diagram(
            out["swinging"][k], dt, leg_mask=mask, t_start=t[0], t_end=t[-1], ax=axes[0, col]
        )
        axes[0, col].set_title(
            f"R3 amputee, {r['velocity']:g} m/s, start posture {int(r['posture'])}: {label}",
            fontsize=9,
        )
        # Fewer than two loaded feet give the distance to the nearest one (large, negative).
        axes[1, col].plot(t, np.clip(out["margin"][k][sl] * 100, -MARGIN_CLIP, MARGIN_CLIP), "k")
        axes[1, col].axhline(0, color="tab:red", lw=0.8)
        axes[1, col].set_ylabel(f"CoM margin (cm,\nclipped ±{MARGIN_CLIP:g})")
        roll, pitch = mjx_diagnostics.roll_pitch(out["qpos"][k][sl])
        axes[2, col].plot(t, roll, label="roll (> 0 left up)")
        axes[2, col].plot(t, pitch, label="pitch (> 0 nose down)")
        axes[2, col].set_ylabel("tilt (deg)")
        axes[2, col].legend(fontsize=7)
        axes[3, col].plot(t, out["qpos"][k][sl, 2] * 100, "k")
        axes[3, col].set_ylabel("height (cm)")
        for leg in np.flatnonzero(mask):
            axes[4, col].plot(t, out["load"][k][sl, leg], label=legs.LEG_NAMES[leg], lw=0.8)
        axes[4, col].set_ylabel("foot load (N)")
        axes[4, col].set_xlabel("time (s)")
        axes[4, col].legend(fontsize=7, ncols=5)
        if res.loc[k, "fell"]:
            for ax in axes[1:, col]:
                ax.axvline(res.loc[k, "onset_s"], color="tab:orange", ls="--", lw=1)
    fig.savefig(path, dpi=90)


def _polygon_panel(ax, feet, loaded, present, com, title) -> None:
    pts = feet[loaded, :2]
    if len(pts) >= 3:
        from scipy.spatial import ConvexHull

        hull = pts[ConvexHull(pts).vertices]
        ax.fill(hull[:, 0], hull[:, 1], color="tab:green", alpha=0.2, label="support polygon")
    elif len(pts) == 2:
        ax.plot(pts[:, 0], pts[:, 1], color="tab:green", alpha=0.5, lw=3, label="support line")
    ax.plot(feet[loaded, 0], feet[loaded, 1], "o", color="tab:green", label="loaded foot")
    idle = present & ~loaded
    ax.plot(feet[idle, 0], feet[idle, 1], "o", mfc="none", color="0.5", label="no load")
    for k in np.flatnonzero(present):
        ax.annotate(legs.LEG_NAMES[k], feet[k, :2], fontsize=7, xytext=(3, 3),
                    textcoords="offset points")  # fmt: skip
    ax.plot(*com[:2], "*", color="tab:red", ms=12, label="centre of mass")
    ax.set_aspect("equal")
    ax.set(xlabel="x (m, world)", ylabel="y (m, world)")
    ax.set_title(title, fontsize=9)


def _polygon_times(res, out, i, j, dt) -> tuple[int, int]:
    """The step of run i's most negative margin (with ≥ 2 loaded feet) within 0.3 s after its
    fall onset, and the middle of run j's R2 swing nearest to it."""
    s0 = round(res.loc[i, "onset_s"] / dt)
    window = np.arange(s0, min(s0 + round(0.3 / dt), out["margin"].shape[1]))
    feet_on = (out["load"][i][window] > mjx_body.CONTACT_THRESHOLD).sum(axis=1) >= 2
    si = int(window[feet_on][np.argmin(out["margin"][i][window][feet_on])]) if feet_on.any() else s0
    sw = out["swinging"][j][:, legs.leg_index("R2")] > 0.5
    edges = np.flatnonzero(np.diff(sw.astype(int)))
    starts, ends = edges[::2] + 1, edges[1::2] + 1
    mids = (starts[: len(ends)] + ends) // 2 if len(ends) else np.array([si])
    return si, int(mids[np.argmin(np.abs(mids - si))])


def support_polygon(res, out, i, j, path, dt=0.01) -> None:
    """Feet, support polygon and CoM of run i as it tips (most negative margin just after the
    fall onset) and of run j in the middle of its nearest R2 swing (the ipsilateral middle leg
    of the R3 amputee)."""
    si, sj = _polygon_times(res, out, i, j, dt)
    fig = Figure(figsize=(10, 4.4), layout="constrained")
    axes = fig.subplots(1, 2)
    panels = ((axes[0], i, si, "without posture adaptation"), (axes[1], j, sj, "with it"))
    for ax, k, s, label in panels:
        present = legs.parse_mask(res.loc[k, "amputated"]) > 0.5
        loaded = (out["load"][k][s] > mjx_body.CONTACT_THRESHOLD) & present
        m = out["margin"][k][s]
        swinging = "+".join(n for n, w in zip(legs.LEG_NAMES, out["swinging"][k][s] > 0.5) if w)
        _polygon_panel(
            ax, out["feet"][k][s], loaded, present, out["com"][k][s],
            f"R3 amputee, {res.loc[k, 'velocity']:g} m/s, t = {s * dt:.2f} s, {label}\n"
            f"swinging: {swinging or 'none'}; CoM margin {100 * m:+.1f} cm",
        )  # fmt: skip
    axes[0].legend(fontsize=7, loc="lower left")
    fig.savefig(path, dpi=100)


def margin_by_swing(doc: dict, path) -> None:
    """Median stability margin while each leg swings, per mask and condition (bars)."""
    keys = [k for k in doc if not k.endswith("intact")] + ["unadapted/intact"]
    fig = Figure(figsize=(9, 3.8), layout="constrained")
    ax = fig.add_subplot()
    width = 0.8 / len(keys)
    for j, key in enumerate(keys):
        m = doc[key]["margin_while_swinging"]
        y = [100 * m[n]["median_m"] if n in m else np.nan for n in legs.LEG_NAMES]
        ax.bar(np.arange(6) + (j - len(keys) / 2 + 0.5) * width, y, width, label=key)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(range(6), legs.LEG_NAMES)
    ax.set(xlabel="swinging leg", ylabel="median CoM margin while it swings (cm)")
    ax.set_title("Static stability while each leg swings (after the transient, before a fall)")
    ax.legend(fontsize=7, ncols=3)
    fig.savefig(path, dpi=100)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--velocities", default="0.1,0.25,0.4", help="a,b,c or start:stop:count, m/s")
    p.add_argument("--postures", type=int, default=4, help="start postures per configuration")
    p.add_argument("--duration", type=float, default=12.0, help="s per run")
    p.add_argument("--transient", type=float, default=3.0, help="s before speed and margins count")
    p.add_argument("--out", default="results/mjx_amputation")
    p.add_argument("--save-probe", default=None, help="also save the raw probe arrays (.npz)")
    p.add_argument("--load-probe", default=None, help="redo the analysis from a saved .npz")
    args = p.parse_args(argv)
    table = _table(sweep.parse_values(args.velocities), args.postures)
    base = presets.get_preset(PRESET)
    table["body_height"] = float(base.stance.body_height)
    cfg = Config(body="mjx", duration=args.duration)
    keys = jax.random.split(jax.random.key(0), len(table))
    if args.load_probe:
        out = dict(np.load(args.load_probe))
    else:
        print(f"{len(table)} MJX runs × {args.duration:g} s …", flush=True)
        out = jax.device_get(mjx_diagnostics.probe_batch(_params(table), cfg, keys))
        out = {k: np.asarray(v) for k, v in out.items()}
    if args.save_probe:
        np.savez_compressed(args.save_probe, **out)
    res = mjx_diagnostics.analyse(table, out, cfg.ctrl_dt, args.transient)
    dest = Path(args.out)
    dest.mkdir(parents=True, exist_ok=True)
    res.to_csv(dest / "analysis.csv", index=False, float_format="%.4g")
    doc = _summary(res, out, round(args.transient / cfg.ctrl_dt))
    sha = subprocess.run(
        ["git", "rev-parse", "HEAD"], check=False, capture_output=True, text=True
    ).stdout
    doc["provenance"] = {
        "script": "sweeps/research/mjx_amputation_analysis.py",
        "args": vars(args),
        "preset": PRESET,
        "date": datetime.date.today().isoformat(),
        "git": sha.strip(),
        "device": str(jax.devices()[0]),
    }
    (dest / "analysis.json").write_text(json.dumps(doc, indent=1, default=str))
    i, j = _pick(res)
    fall_anatomy(res, out, i, j, cfg.ctrl_dt, dest / "fall_anatomy.png")
    support_polygon(res, out, i, j, dest / "support_polygon.png")
    margin_by_swing(
        {k: v for k, v in doc.items() if k != "provenance"}, dest / "margin_by_swing.png"
    )
    print(json.dumps({k: {x: v[x] for x in ("runs", "fell", "walks")} for k, v in doc.items()
                      if k != "provenance"}))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
