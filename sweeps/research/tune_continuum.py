"""Random search over tuning knobs of a preset, scored on the gait-continuum targets.

Each candidate is the base preset with a few rule / geometry constants scaled or replaced; it is
evaluated exactly as ``tests/test_continuum.py`` evaluates a preset (16 velocities over the
preset's range × 4 start postures of ``sweep.grid(seed=0)`` × 60 s, first 10 s discarded, gait
statistics by ``gait.summarize``), so a candidate that scores well here passes those tests. All
candidates × runs go through one vmapped program per chunk; only the swing states are kept
(uint8), so 1,000 candidates (64,000 runs × 6,000 steps) should fit on one GPU.

Written for a GPU (not run on one yet)::

    python sweeps/research/tune_continuum.py --candidates 1024 --out results/tune
    python sweeps/research/tune_continuum.py --fix r2_ipsi_scale=1.75 --p-knob 0.25 --candidates 512

On the 2-core CPU a chunk of 4–6 candidates at full size takes about 3 minutes; the current
``tuned`` rule-2 setting was found that way (``r2_ipsi_scale`` 1.75, ``r2_start`` 0.25,
``r1_stance_ratio`` 0). Writes ``candidates.jsonl`` (knobs and scores of every candidate, best
first) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import legs, presets, rollout, sweep
from walknet_jax.analysis import gait
from walknet_jax.bodies import get_body
from walknet_jax.struct import get_path, set_path
from walknet_jax.types import Config

N_VELOCITIES, N_SEEDS, TRANSIENT = 16, 4, 10.0

#: knob → (Params path, how the sampled value is applied, low, high).
KNOBS = {
    "r2_start": ("rules.r2_start", "set", 0.15, 0.45),
    "r2_duration": ("rules.r2_duration", "set", 0.03, 0.3),
    "r2_scale": ("rules.r2_shift", "scale", 0.5, 2.5),
    "r2_ipsi_scale": ("rules.r2_shift", "scale_ipsi2", 0.5, 2.5),
    "r3_ipsi_scale": ("rules.r3_shift", "scale_ipsi3", 0.5, 1.8),
    "r3_contra_scale": ("rules.r3_shift", "scale_contra3", 0.0, 4.0),
    "r3_v0": ("rules.r3_ipsi_sigmoid", "index2", 0.2, 0.55),
    "r3_k": ("rules.r3_ipsi_sigmoid", "index1", 6.0, 30.0),
    "r3_window": ("rules.r3_window", "scale", 0.5, 2.5),
    "r3_contra_c0": ("rules.r3_contra_linear", "index0", 0.2, 0.8),
    "r1_contra": ("rules.r1_swing_shift", "contra1", 0.05, 0.2),
    "r1_stance_ratio": ("rules.r1_stance_ratio", "scale", 0.0, 2.0),
    "speed_coupling": ("stance.leg_speed_coupling", "set", 0.3, 1.0),
    "swing_gain": ("swing.gain", "set", 14.0, 26.0),
    "swing_max_speed": ("swing.max_speed", "set", 5.0, 9.0),
    "mid_half_stance": ("swing", "mid_half", 0.14, 0.18),
    "front_centre": ("swing", "front_centre", 0.03, 0.09),
}


def sample(
    rng: np.random.Generator, n: int, spread: float, fixed: dict | None = None, p_knob=0.5
) -> list[dict]:
    """``n`` knob dicts: ``fixed`` plus each other knob, with probability ``p_knob``, drawn
    uniformly from a window of relative width ``spread`` inside its range (first: ``fixed``)."""
    fixed = dict(fixed or {})
    out = [dict(fixed)]
    for _ in range(n - 1):
        knobs = dict(fixed)
        for name, (_, _, lo, hi) in KNOBS.items():
            if name not in fixed and rng.random() < p_knob:
                u = rng.uniform(-0.5, 0.5) * spread + rng.uniform(0, 1) * (1 - spread)
                knobs[name] = float(lo + np.clip(u, 0, 1) * (hi - lo))
        out.append(knobs)
    return out


def apply(params, knobs: dict):
    """The base ``params`` with ``knobs`` applied (see ``KNOBS``)."""
    for name, value in knobs.items():
        path, how, _, _ = KNOBS[name]
        if path == "swing":  # stance placement of one segment (AEP/PEP fw and bw memories)
            params = params.replace(swing=_place(params.swing, how, value))
            continue
        x = np.asarray(get_path(params, path), float).copy()
        if how == "set":
            x = np.full_like(x, value)
        elif how == "scale":
            x = x * value
        elif how.startswith("index"):
            x[int(how[-1])] = value
        elif how == "scale_ipsi3":
            x = np.where(legs.IPSI_ANT_TO_POST > 0, x * value, x)
        elif how == "scale_ipsi2":
            x = np.where(legs.IPSI_POST_TO_ANT > 0, x * value, x)
        elif how == "scale_contra3":
            x = np.where(legs.CONTRA > 0, x * value, x)
        elif how == "contra1":
            x = np.where((legs.CONTRA > 0) & (legs.SEGMENT != 1)[:, None], -value, x)
        params = set_path(params, path, jnp.asarray(x, jnp.float32))
    return params


def _place(sw, how: str, value: float):
    """Swing params with the middle legs' half stance (``mid_half``) or the front legs' stance
    centre ahead of the coxa (``front_centre``) set to ``value`` (m)."""
    aep, pep = np.asarray(sw.aep_x_fw, float), np.asarray(sw.pep_x_fw, float)
    centre, half = (aep + pep) / 2, (aep - pep) / 2
    segment = 1 if how == "mid_half" else 0
    sel = legs.SEGMENT == segment
    if how == "mid_half":
        half = np.where(sel, value, half)
    else:
        centre = np.where(sel, legs.COXA_POSITIONS[:, 0] + value, centre)
    a, b = (jnp.asarray(x, jnp.float32) for x in (centre + half, centre - half))
    return sw.replace(aep_x_fw=a, pep_x_fw=b, aep_x_bw=b, pep_x_bw=a)


def swing_records(params, cfg: Config, keys):
    """(B, T, 6) uint8 swing states and (B,) fell flags of a vmapped batch (only those kept)."""
    body = get_body(cfg.body)

    def one(p, key):
        carry = rollout.initial_state(p, cfg, key)

        def step(c, _):
            c = rollout.closed_loop_step(p, cfg, body, c)
            return c, (c[0].swinging > 0.5).astype(jnp.uint8)

        (_, bs), sw = jax.lax.scan(step, carry, None, length=cfg.n_steps)
        return sw, body.diagnostics(p, cfg, bs)["fell"]

    return jax.jit(jax.vmap(one))(params, keys)


def score(args) -> dict:
    """Test-continuum metrics of one candidate from its (64, T, 6) swing records."""
    sw, fell, velocities, dt = args
    rows = [gait.summarize(sw[i].astype(float), dt, transient=TRANSIENT) for i in range(len(sw))]
    v = np.repeat(velocities, N_SEEDS)

    def col(key):
        return np.array([r[key] for r in rows], float)

    def at(i, key):
        return col(key)[v == velocities[i]]

    per = np.array([np.nanmedian(at(i, "period_s")) for i in range(N_VELOCITIES)])
    swing = np.array([np.nanmedian(at(i, "swing_s")) for i in range(N_VELOCITIES)])
    delay = np.array([np.nanmedian(at(i, "delay31_chain_s")) for i in range(N_VELOCITIES)])
    fast = N_VELOCITIES - 1
    contra = np.concatenate(
        [
            at(fast, "phase_R1"),
            (at(fast, "phase_R2") - at(fast, "phase_L2")) % 1,
            (at(fast, "phase_R3") - at(fast, "phase_L3")) % 1,
        ]
    )
    slow = slice(0, N_VELOCITIES // 3)
    m = {
        "f5slow": float(np.min(at(0, "frac_5down"))),
        "f4mid": float(min(np.min(at(7, "frac_4down")), np.min(at(8, "frac_4down")))),
        "tcs": float(np.min(at(fast, "tcs"))),
        "f3": float(np.min(at(fast, "frac_3down"))),
        "contra": float(np.max(np.abs(contra - 0.5))),
        "mono": bool(np.all(np.diff(per) < 0)),
        "swing_cv": float(np.std(swing) / np.mean(swing)),
        "falls": int(np.sum(fell)),
        "d_flat": float(np.ptp(delay[slow]) / np.ptp(per[slow])),
        "d_ratio_slow": float(np.max(delay[slow] / per[slow])),
        "d_fast": float(delay[-1] / per[-1]),
    }
    # Margins of the test thresholds (tests/test_continuum.py); min > 0 means every test passes.
    margins = {
        "f5slow": m["f5slow"] - 0.8,
        "f4mid": m["f4mid"] - 0.9,
        "tcs": m["tcs"] - 0.7,
        "f3": m["f3"] - 0.95,
        "contra": 0.1 - m["contra"],
        "mono": 0.05 if m["mono"] else -0.05,
        "d_flat": 0.25 - m["d_flat"],
        "d_ratio": 0.6 - m["d_ratio_slow"],
        "falls": -float(m["falls"]),
    }
    m["worst"] = min(margins, key=margins.get)
    m["score"] = float(min(margins.values()))
    return m


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="tuned", choices=presets.PRESETS)
    p.add_argument("--candidates", type=int, default=1024)
    p.add_argument("--chunk", type=int, default=256, help="candidates per compiled batch")
    p.add_argument("--spread", type=float, default=0.6, help="relative width of each draw")
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fix", default="", help="knobs applied to every candidate: a=1.5,b=0.2")
    p.add_argument("--p-knob", type=float, default=0.5, help="probability of drawing a knob")
    p.add_argument("--out", default="results/tune")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = presets.get_preset(args.preset)
    lo, hi = presets.VELOCITY_RANGE[args.preset]
    velocities = np.linspace(lo, hi, N_VELOCITIES)
    cfg = Config(duration=args.duration)
    fixed = {k: float(v) for k, v in (kv.split("=") for kv in args.fix.split(",") if kv)}
    unknown = set(fixed) - set(KNOBS)
    if unknown:
        raise SystemExit(f"error: unknown knobs {sorted(unknown)}; known: {sorted(KNOBS)}")
    rng = np.random.default_rng(args.seed)
    cands = sample(rng, args.candidates, args.spread, fixed, args.p_knob)
    print(
        f"{len(cands)} candidates × {N_VELOCITIES * N_SEEDS} runs × {cfg.n_steps} steps on "
        f"{jax.devices()[0].device_kind}",
        flush=True,
    )
    results = []
    pool = mp.get_context("spawn").Pool(min(16, mp.cpu_count()))
    for start in range(0, len(cands), args.chunk):
        t0 = time.perf_counter()
        chunk = cands[start : start + args.chunk]
        batches = [sweep.grid(apply(base, k), velocities, N_SEEDS, seed=0)[0] for k in chunk]
        params = jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs), *batches)
        n = N_VELOCITIES * N_SEEDS
        keys = jax.random.split(jax.random.key(0), n * len(chunk))
        sw, fell = jax.device_get(swing_records(params, cfg, keys))
        t1 = time.perf_counter()
        jobs = [
            (sw[i * n : (i + 1) * n], fell[i * n : (i + 1) * n], velocities, cfg.ctrl_dt)
            for i in range(len(chunk))
        ]
        for knobs, m in zip(chunk, pool.map(score, jobs)):
            results.append({"knobs": knobs, **m})
        best = max(results, key=lambda r: r["score"])
        print(
            f"chunk {start // args.chunk + 1}: simulate {t1 - t0:.1f} s, score "
            f"{time.perf_counter() - t1:.1f} s; best so far {best['score']:.3f} "
            f"({best['worst']}) {best['knobs']}",
            flush=True,
        )
    results.sort(key=lambda r: r["score"], reverse=True)
    with (out / "candidates.jsonl").open("w") as f:
        for r in results:
            f.write(json.dumps(r) + "\n")
    for r in results[:10]:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
