"""Searching in a hole, the levator reflex at a bar, obstacle crossing (seed Sect. 3.1, 4.2).

MJX body, preset ``tuned_mjx`` at 0.2 m/s (wave gait), reflexes of ``swing_reflexes.py`` on
terrain variants of the same model (``terrain.py``):

* ``searching`` — a pit 8 cm deep (0.4 body heights) under the right front leg's first footfall.
  Without searching the leg hangs at its swing target, 3 cm below the floor, until the walking
  body drags its foot against the pit's front wall (that contact ends the swing; in stance the
  foot then slides down the wall); with searching it extends down and touches down on the pit's
  bottom; the animal walks on either way.
* ``levator-reflex`` — a bar 8 cm high (0.4 body heights, 0.14 leg lengths) across the path.
  A normal swing (apex 6–7 cm) hits it; with the reflex each leg retracts, lifts and steps over;
  without it the legs step against the bar and the animal gets stuck.
* ``obstacle`` — the same for bars of several heights, with and without the reflex.

Measured (full runs, ``results/scenarios/<name>/``): the searching leg touches down 8.1 cm below
the floor after a 0.57 s swing (normal 0.24 s; without searching a 0.78 s swing ends on the pit
wall 3.3 cm down), speed 0.202 → 0.197 m/s; the 8 cm bar is crossed by 6/6 legs with the reflex
(each reflex swing 8.6–15.1 cm above the normal 5.4 cm apex, 0.157 m/s, no fall) and by 0/6
without (0.034 m/s); bars up to 12 cm (0.6 body heights, 0.21 leg lengths) are crossed by all
legs without a fall (14 cm: crossed, but the body fell; 16 cm: 5/6), without the reflex none of
4–16 cm by all legs within 10 s. The trunk does not collide with bars (heights < 0.21 m).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from walknet_jax import legs, presets, rollout
from walknet_jax.bodies import get_body, mjx_body, terrain
from walknet_jax.scenarios import ScenarioResult, scenario
from walknet_jax.types import Config

PRESET, VELOCITY = "tuned_mjx", 0.2
R1 = legs.LEG_NAMES.index("R1")
#: Pit: depth (m) and extent relative to R1's AEP x (m) and foot y (m) at the start.
HOLE_DEPTH, HOLE_X, HOLE_HALF_Y = 0.08, (0.10, 0.34), 0.10
#: Bar: height (m), near face relative to R1's AEP x (m), thickness (m).
BAR_HEIGHT, BAR_X, BAR_THICKNESS = 0.08, 0.32, 0.03
#: The reflex must lift the foot at least this much above a normal swing's apex, m.
MIN_EXTRA_LIFT = 0.05
#: Bar heights of the obstacle sweep, m: below the trunk's underside (0.21 m above the floor at
#: the desired body height), since only feet and shanks collide with a bar.
OBSTACLE_HEIGHTS = (0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16)
LEG_LENGTH = float(legs.FEMUR_LENGTH + legs.TIBIA_LENGTH)
#: Desired body height of the preset, m.
BODY_HEIGHT = float(presets.get_preset(PRESET).stance.body_height)


def _params(search: float, levator: float):
    p = presets.get_preset(PRESET).replace(velocity=jnp.asarray(VELOCITY, jnp.float32))
    rx = p.swing_reflex.replace(search_gain=jnp.float32(search), levator_gain=jnp.float32(levator))
    return p.replace(swing_reflex=rx)


def _rollout_feet(params, cfg: Config):
    """``rollout.simulate`` for one hexapod, also recording the world foot positions.

    Returns (Record, (T, 6, 3) world position of each foot sphere's centre, m, (T, 6) levator
    reflex active 0/1).
    """
    body = get_body("mjx")
    feet = jnp.asarray(mjx_body.model_info(cfg).foot_geoms)
    carry = rollout.initial_state(params, cfg, jax.random.PRNGKey(0))

    def step(c, _):
        c = rollout.closed_loop_step(params, cfg, body, c)
        centres = c[1].data.geom_xpos[feet]
        return c, (rollout.sample(params, cfg, body, c), centres, c[0].swing_reflex.active)

    return jax.lax.scan(step, carry, None, length=cfg.n_steps)[1]


def _simulate(spec: tuple, switches: list[tuple[float, float]], duration: float) -> dict:
    """Batch of (search, levator) gains on one terrain → numpy Record fields (B, T, …) plus
    ``world_x``, ``height`` (B, T, 6): world x of each foot sphere's centre and height of its
    lowest point above z = 0, m; ``centre_z`` (B, T, 6), m; ``reflex`` (B, T, 6): levator reflex
    active."""
    cfg = Config(body="mjx", duration=duration, terrain=spec)
    batch = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *[_params(*s) for s in switches])
    rec, feet, reflex = jax.jit(jax.vmap(lambda p: _rollout_feet(p, cfg)))(batch)
    out = {k: np.asarray(getattr(rec, k)) for k in rec.__dataclass_fields__}
    feet, out["reflex"] = np.asarray(feet), np.asarray(reflex)
    out["world_x"], out["centre_z"] = feet[..., 0], feet[..., 2]
    out["height"] = feet[..., 2] - mjx_body.FOOT_RADIUS
    return out


def _swings(rec: dict, b: int, leg: int) -> list[dict]:
    """Swings of one leg: onset/end time (s), world x at both ends, apex and end height (m)."""
    t, sw = rec["time"][b], rec["swinging"][b, :, leg]
    starts = np.flatnonzero(np.diff(sw) > 0.5) + 1
    ends = np.flatnonzero(np.diff(sw) < -0.5) + 1
    out = []
    for s in starts:
        after = ends[ends > s]
        e = int(after[0]) if after.size else len(t) - 1
        out.append(
            {
                "t0": float(t[s]),
                "t1": float(t[e]),
                "duration": float(t[e] - t[s]),
                "x0": float(rec["world_x"][b, s, leg]),
                "x1": float(rec["world_x"][b, e, leg]),
                "apex": float(rec["height"][b, s : e + 1, leg].max()),
                "end_height": float(rec["height"][b, e, leg]),
                "done": bool(after.size),
                "reflex": bool(rec["reflex"][b, s : e + 1, leg].max() > 0.5),
            }
        )
    return out


def _speed(rec: dict, b: int, t0: float, t1: float) -> float:
    t = rec["time"][b]
    i, j = np.searchsorted(t, t0), min(np.searchsorted(t, t1), len(t) - 1)
    return float((rec["x"][b, j] - rec["x"][b, i]) / max(t[j] - t[i], 1e-9))


def _hole_spec() -> tuple:
    p = _params(0, 0)
    x, y = float(p.swing.aep_x_fw[R1]), float(p.swing.foot_y[R1])
    return terrain.hole(x + HOLE_X[0], x + HOLE_X[1], y - HOLE_HALF_Y, y + HOLE_HALF_Y, HOLE_DEPTH)


@scenario(
    "searching",
    "a leg stepping into a pit searches downward, finds the pit's bottom, and walking goes on",
    body="mjx",
)
def run_searching(out: Path, quick: bool) -> ScenarioResult:
    spec = _hole_spec()
    _, x0, x1, y0, y1, depth = spec
    duration = 6.0 if quick else 10.0
    rec = _simulate(spec, [(0.0, 0.0), (1.0, 0.0)], duration)

    def into_hole(b):
        found = []
        for leg in range(6):
            for s in _swings(rec, b, leg):
                y = float(_params(0, 0).swing.foot_y[leg])
                if s["done"] and x0 < s["x1"] < x1 and y0 < y < y1:
                    found.append(dict(leg=legs.LEG_NAMES[leg], **s))
        return found

    hole_on = into_hole(1)
    normal = [
        s["duration"]
        for leg in range(6)
        for s in _swings(rec, 1, leg)
        if s["done"] and not (x0 < s["x1"] < x1)
    ]
    first = _swings(rec, 1, R1)[0]
    t_out = max((s["t1"] for s in hole_on), default=first["t1"]) + 1.0
    v_before = _speed(rec, 1, 0.5, first["t0"])
    v_after = _speed(rec, 1, min(t_out, duration - 2.0), duration)
    off_first = _swings(rec, 0, R1)[0]
    metrics = {
        "hole_depth_m": depth,
        "hole_depth_per_body_height": depth / BODY_HEIGHT,
        "search_hole_steps": len(hole_on),
        "search_touchdown_height_m": [round(s["end_height"], 4) for s in hole_on],
        "search_hole_swing_s": [round(s["duration"], 3) for s in hole_on],
        "normal_swing_s_median": float(np.median(normal)),
        "no_search_R1_swing_s": round(off_first["duration"], 3),
        "no_search_R1_touchdown_height_m": round(off_first["end_height"], 4),
        "speed_before_mps": round(v_before, 4),
        "speed_after_mps": round(v_after, 4),
        "speed_change": round(v_after / v_before - 1.0, 4),
        "fell": bool(rec["fell"][1].any()),
        "fell_without_search": bool(rec["fell"][0].any()),
    }
    found_bottom = bool(hole_on) and all(s["end_height"] < -(depth - 0.015) for s in hole_on)
    passed = (
        found_bottom
        and not metrics["fell"]
        and abs(metrics["speed_change"]) <= 0.15
        and off_first["end_height"] > -(depth - 0.03)
    )
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    t = rec["time"][0]
    for b, label, style in ((0, "searching off", "--"), (1, "searching on", "-")):
        axes[0].plot(t, rec["height"][b, :, R1], style, label=f"R1 foot, {label}")
        axes[1].plot(t, rec["x"][b], style, label=label)
    axes[0].axhline(0.0, color="0.5", lw=0.8, label="floor")
    axes[0].axhline(-depth, color="brown", lw=0.8, label="pit bottom")
    axes[0].set_ylabel("foot height above floor (m)")
    axes[0].set_title(f"Searching: R1 steps into a {depth * 100:.0f} cm pit (MJX, {VELOCITY} m/s)")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[1].set_ylabel("body x (m)")
    axes[1].set_xlabel("time (s)")
    axes[1].set_title("Body position: walking goes on after the pit")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    path = out / "searching.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    claim = (
        "Seed Sect. 4.2: a leg stepping into a hole searches until it finds ground; measured: "
        "touchdown on the pit bottom (within 1.5 cm of its depth), no fall, speed after the pit "
        "within 15 % of before; without searching the swing hangs at its target (3 cm below the "
        "floor) until the walking body drags the foot against the pit's front wall."
    )
    return ScenarioResult("searching", claim, passed, metrics, [path])


def _bar_spec(height: float) -> tuple:
    x = float(_params(0, 0).swing.aep_x_fw[R1]) + BAR_X + BAR_THICKNESS / 2
    return terrain.bar(x, height, BAR_THICKNESS)


def _crossing(rec: dict, b: int, spec: tuple, duration: float) -> dict:
    """Which legs got past the bar, their crossing swings, the speed and falls of run ``b``."""
    _, xc, height, thick = spec
    near, far = xc - thick / 2, xc + thick / 2
    crossed, lifts, stuck, reflex = [], [], [], []
    for leg in range(6):
        sw = [s for s in _swings(rec, b, leg) if s["done"]]
        over = [s for s in sw if s["x0"] < near and s["x1"] > far]
        if over:
            crossed.append(legs.LEG_NAMES[leg])
            lifts.append(over[0]["apex"])
        stuck += [s["duration"] for s in sw if s["x0"] < near and s["x1"] <= far + 0.02]
        reflex += [s["apex"] for s in sw if s["reflex"]]
    final = rec["world_x"][b, -1]
    # Depth of the foot spheres in the bar (soft contact; > 1 cm would be an artefact).
    cx, cz = rec["world_x"][b], rec["centre_z"][b]
    inside = (cx > near) & (cx < far) & (cz < height)
    gap = np.hypot(np.maximum(np.maximum(near - cx, cx - far), 0.0), np.maximum(cz - height, 0.0))
    depth = np.minimum(np.minimum(cx - near, far - cx), height - cz)
    penetration = mjx_body.FOOT_RADIUS - np.where(inside, -depth, gap)
    return {
        "legs_crossed": crossed,
        "all_crossed": len(crossed) == 6 and bool(np.all(final > far)),
        "crossing_apex_m": [round(a, 3) for a in lifts],
        "short_steps_at_bar": len(stuck),
        "reflex_swings": len(reflex),
        "reflex_swing_apex_m": [round(a, 3) for a in reflex],
        "speed_mps": round(_speed(rec, b, 1.0, duration), 4),
        "fell": bool(rec["fell"][b].any()),
        "max_bar_penetration_m": round(float(penetration.max()), 4),
    }


@scenario(
    "levator-reflex",
    "a swinging leg that hits a bar retracts, lifts and steps over; without the reflex it sticks",
    body="mjx",
)
def run_levator(out: Path, quick: bool) -> ScenarioResult:
    spec = _bar_spec(BAR_HEIGHT)
    duration = 10.0
    rec = _simulate(spec, [(0.0, 0.0), (0.0, 1.0)], duration)
    off, on = _crossing(rec, 0, spec, duration), _crossing(rec, 1, spec, duration)
    normal_apex = float(
        np.median(
            [s["apex"] for leg in range(6) for s in _swings(rec, 1, leg) if s["x1"] < spec[1] - 0.2]
        )
    )
    lift = [round(a - normal_apex, 3) for a in on["reflex_swing_apex_m"]]
    metrics = {
        "bar_height_m": BAR_HEIGHT,
        "bar_height_per_body_height": BAR_HEIGHT / BODY_HEIGHT,
        "bar_height_per_leg_length": round(BAR_HEIGHT / LEG_LENGTH, 3),
        "normal_swing_apex_m": round(normal_apex, 3),
        "reflex_extra_lift_m": lift,
        "reflex_extra_lift_min_m": min(lift, default=0.0),
        "with_reflex": on,
        "without_reflex": off,
    }
    passed = (
        on["all_crossed"]
        and not on["fell"]
        and bool(lift)
        and min(lift) >= MIN_EXTRA_LIFT
        and not off["all_crossed"]
        and off["speed_mps"] < 0.5 * on["speed_mps"]
    )
    _, xc, h, thick = spec
    fig, axes = plt.subplots(2, 1, figsize=(8, 6))
    for leg in range(6):
        for s in _swings(rec, 1, leg):
            if s["x0"] < xc and s["x1"] > xc:
                m = (rec["time"][1] >= s["t0"]) & (rec["time"][1] <= s["t1"])
                axes[0].plot(
                    rec["world_x"][1, m, leg], rec["height"][1, m, leg], label=legs.LEG_NAMES[leg]
                )
    axes[0].add_patch(plt.Rectangle((xc - thick / 2, 0), thick, h, color="brown", alpha=0.6))
    axes[0].set_xlabel("foot x, world (m)")
    axes[0].set_ylabel("foot height (m)")
    axes[0].set_title(f"Levator reflex: swings over a {h * 100:.0f} cm bar (MJX, {VELOCITY} m/s)")
    axes[0].legend(fontsize=7, ncol=6)
    t = rec["time"][0]
    axes[1].plot(t, rec["x"][0], "--", label="reflex off")
    axes[1].plot(t, rec["x"][1], label="reflex on")
    axes[1].axhline(xc - 0.58, color="brown", lw=0.8, label="front feet reach the bar")
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylabel("body x (m)")
    axes[1].set_title("Body position with and without the levator reflex")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    path = out / "levator_reflex.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    claim = (
        "Seed Sect. 4.2: a leg touching an obstacle during swing is retracted and lifted, then "
        "resumes; measured: with the reflex all 6 legs cross a bar of 0.4 body heights, each "
        "reflex swing lifting the foot ≥ 5 cm above a normal swing's apex, no fall; without it "
        "the animal gets stuck "
        "(not all legs across, < 50 % of the speed)."
    )
    return ScenarioResult("levator-reflex", claim, passed, metrics, [path])


@scenario(
    "obstacle",
    "bars of increasing height: which are crossed by all legs with and without the levator reflex",
    body="mjx",
)
def run_obstacle(out: Path, quick: bool) -> ScenarioResult:
    heights = (BAR_HEIGHT,) if quick else OBSTACLE_HEIGHTS
    duration = 10.0
    rows = []
    for h in heights:
        spec = _bar_spec(h)
        rec = _simulate(spec, [(0.0, 0.0), (0.0, 1.0)], duration)
        off, on = _crossing(rec, 0, spec, duration), _crossing(rec, 1, spec, duration)
        rows.append({"height_m": h, "with_reflex": on, "without_reflex": off})
    ok = [
        r["height_m"]
        for r in rows
        if r["with_reflex"]["all_crossed"] and not r["with_reflex"]["fell"]
    ]
    ok_off = [
        r["height_m"]
        for r in rows
        if r["without_reflex"]["all_crossed"] and not r["without_reflex"]["fell"]
    ]
    metrics = {
        "heights_m": list(heights),
        "body_height_m": BODY_HEIGHT,
        "leg_length_m": LEG_LENGTH,
        "max_height_crossed_with_reflex_m": max(ok, default=0.0),
        "max_height_crossed_without_reflex_m": max(ok_off, default=0.0),
        "runs": rows,
    }
    passed = max(ok, default=0.0) >= BAR_HEIGHT and max(ok, default=0.0) > max(ok_off, default=0.0)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    hs = np.array(heights) * 100
    for key, style in (("without_reflex", "o--"), ("with_reflex", "s-")):
        axes[0].plot(
            hs, [len(r[key]["legs_crossed"]) for r in rows], style, label=key.replace("_", " ")
        )
        axes[1].plot(hs, [r[key]["speed_mps"] for r in rows], style, label=key.replace("_", " "))
    axes[0].set_xlabel("bar height (cm)")
    axes[0].set_ylabel("legs across the bar (of 6)")
    axes[0].set_title("Legs that crossed the bar in 10 s")
    axes[1].set_xlabel("bar height (cm)")
    axes[1].set_ylabel("mean speed, 1–10 s (m/s)")
    axes[1].set_title(f"Walking speed (command {VELOCITY} m/s)")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "obstacle.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    claim = (
        "Seed Sect. 4: Walknet crosses obstacles of limited height; measured: the highest bar "
        "crossed by all legs without a fall, with and without the levator reflex (body height "
        "0.2 m, leg length 0.56 m)."
    )
    return ScenarioResult("obstacle", claim, passed, metrics, [path])
