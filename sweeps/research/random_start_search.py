"""Random-start convergence: a quasi-random search around ``tuned_coupled`` (random-start scenario).

``tuned_coupled`` reaches its stable pattern within 5 L1 steps from 98.75 % of the scenario's
random starts (claim: ≥ 99 %). The failing 1.25 % nearly all converge at step 6 or 7: one leg
group is still 0.1-0.16 cycles off its final phase at step 5. The one-lever-at-a-time scans
(``random_start_levers.py``) found no single change that speeds this up without breaking a
continuum check, so this script moves every coordination constant that those scans found to
matter at once: a scrambled Sobol sample of ``SPACE`` (ranges of ±20-100 % around
``tuned_coupled``'s values; ``--spread`` shrinks them, e.g. 0.35: ±7-35 %).

Every variant is one hexapod's Params (``variant_params``: ``tuned_coupled`` with the sampled
constants); variants are batched together (runs × variants in one vmapped rollout) and scored
by the random-start scenario's own draws and criterion (``random_start.random_start``,
``pattern.steps_to_convergence`` on L1, 0.4-0.75 m/s, 30 s, kinematic body) on ``--seed``
draws. The ``--top`` best, and ``tuned_coupled`` itself, are then validated in the same process:

* on the scenario's own 4,000 draws (seed 5) and on 4,000 independent ones (``--check-seed``);
* by every check of ``tests/test_continuum.py`` (``random_start_levers.continuum_eval``);
* by the full disturbance scenario (``random_start_levers.disturbance_eval``).

``--contra-r2 "a,b,d;…"`` instead probes one mechanism on ``tuned_coupled``: the contralateral
rule-2 edges get their own window, from ``a − b·v`` to ``a − b·v + d`` s after the sender's
stance onset (v: rule velocity, m/s), so that it can fall on the anti-phase lift-off time
(≈ T/2 − swing: 0.15 s at 0.75 m/s, 0.33 s at 0.4 m/s) instead of the ipsilateral 0.25 s. It
patches ``coordination.rule_shifts`` in this process only (the controller has no such parameter).

Search scores carry a selection bias (the best of N noisy 2,000-run scores), so only the
validation numbers mean anything. Output: one JSON (``--out``) with every variant's constants
and scores. Times run on the integer step clock (``clock.py``); the committed ``search.json``
was made on the float32 clock, on which ``tuned_coupled``'s 0.05 s window and 0.2 s minimum
swing held one step more (here ``BASE``: 0.06 s and 0.21 s, the same steps).

Usage (H100, 2026-12-14: 513 variants × 2,000 runs in 171 s, 10 validated in 56 s more; on this
project's 2-core CPU 65 × 1,000 take about 9 min):
    python sweeps/research/random_start_search.py --variants 512 --runs 2000 --spread 0.35 --top 10 \
        --out search.json
    python sweeps/research/random_start_search.py --contra-r2 "0.46,0.46,0.05;0.3,0.2,0.1" --out p.json
    python sweeps/research/random_start_search.py --rescore search.json:0,321 --seeds 13,14 --out r.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.stats import qmc

from walknet_jax import legs, presets, rollout
from walknet_jax import types as T
from walknet_jax.controller import channels, clock, coordination, motivation
from walknet_jax.scenarios import random_start as rs
from walknet_jax.types import Config, Params

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import random_start_levers as levers  # a sibling script, not a package

CONTRA = np.asarray(legs.CONTRA, np.float32)
IPSI_POST_TO_ANT = np.asarray(legs.IPSI_POST_TO_ANT, np.float32)
IPSI_ANT_TO_POST = np.asarray(legs.IPSI_ANT_TO_POST, np.float32)
SEG = np.asarray(legs.SEGMENT)

#: name: (low, high, tuned_coupled's value); shifts in m (rule 1 < 0 delays lift-off), times in s.
SPACE = {
    "r1_ipsi": (-0.26, -0.15, -0.20),  # rule 1 posterior → anterior (seed −0.20)
    "r1_contra_front": (-0.20, -0.07, -0.13),  # rule 1 between the front legs
    "r1_contra_middle": (-0.20, -0.07, -0.13),
    "r1_contra_hind": (-0.20, -0.07, -0.13),
    "r1_front_to_middle": (-0.13, 0.0, -0.065),  # Hector's anterior → posterior edges
    "r1_middle_to_hind": (-0.20, -0.06, -0.13),
    "r2_ipsi": (0.10, 0.18, 0.14),  # rule 2 posterior → anterior (tuned)
    "r2_contra": (0.03, 0.08, 0.05),
    "r2_start": (0.20, 0.30, 0.25),
    "r2_duration": (0.04, 0.10, 0.06),  # 0.06: steps 25 … 30 (presets.tuned_coupled)
    "r3_window_ipsi": (0.05, 0.09, 0.07),
    "r3_shift_ipsi": (0.10, 0.16, 0.125),
    "min_swing_time": (0.15, 0.25, 0.21),
    "tau_leg": (0.016, 0.024, 0.02),  # motivation units of the legs
}
BASE = {k: v[2] for k, v in SPACE.items()}


def variant_params(theta: dict, velocity: float = 0.3) -> Params:
    """``tuned_coupled`` with the constants of ``theta`` (``SPACE`` names; missing: unchanged)."""
    t = BASE | theta
    p = presets.tuned_coupled(velocity)
    contra = np.array([t["r1_contra_front"], t["r1_contra_middle"], t["r1_contra_hind"]])
    ant_post = np.array([t["r1_front_to_middle"], t["r1_middle_to_hind"], 0.0])
    r1 = t["r1_ipsi"] * IPSI_POST_TO_ANT + CONTRA * contra[SEG][:, None]
    r1 = r1 + IPSI_ANT_TO_POST * ant_post[SEG][:, None]
    r2 = t["r2_ipsi"] * IPSI_POST_TO_ANT + t["r2_contra"] * CONTRA
    is_ipsi = np.asarray(p.rules.r3_is_ipsi)
    r3 = np.where(is_ipsi > 0, t["r3_shift_ipsi"], np.asarray(p.rules.r3_shift))
    rules = p.rules.replace(
        r1_swing_shift=r1, r2_shift=r2, r2_start=np.array(t["r2_start"]),
        r2_duration=np.array(t["r2_duration"]), r3_shift=r3,
        r3_window=np.array([t["r3_window_ipsi"], np.asarray(p.rules.r3_window)[1]]),
    )  # fmt: skip
    tau = motivation.default_network(tau_leg=t["tau_leg"])[2]
    mot = p.motivation.replace(min_swing_time=np.array(t["min_swing_time"]), tau=tau)
    return T.as_array_tree(p.replace(rules=rules, motivation=mot))


def as_fn(theta: dict):
    """The variant as a Params → Params map on any batched ``tuned``-shaped Params (for the
    ``random_start_levers`` evaluators): its rules and motivation replace the given ones."""
    v = variant_params(theta)

    def fn(b):
        def put(src, dst):
            return jax.tree_util.tree_map(lambda s, d: jnp.broadcast_to(s, jnp.shape(d)), src, dst)

        return b.replace(rules=put(v.rules, b.rules), motivation=put(v.motivation, b.motivation))

    return fn


@jax.jit
def _swing_records(params: Params, keys: jax.Array):
    rec = rs.run_batch(params, Config(duration=rs.DURATION), keys)[0]
    return (rec.swinging > 0.5).astype(jnp.int8), rec.fell.any(axis=-1)


def score(thetas: list[dict], runs: int, seed: int, pool, chunk: int = 16384) -> list[dict]:
    """Random-start scores of every variant on ``runs`` draws of ``seed`` (scenario layout)."""
    velocity, keys = rs.draws(runs, seed)
    per_chunk = max(chunk // runs, 1)
    out = []
    for c in range(0, len(thetas), per_chunk):
        group = thetas[c : c + per_chunk]
        batched = [
            rollout.batch_params(variant_params(t), runs).replace(velocity=jnp.asarray(velocity))
            for t in group
        ]
        params = jax.tree_util.tree_map(lambda *x: jnp.concatenate(x), *batched)
        sw, fell = jax.device_get(_swing_records(params, jnp.concatenate([keys] * len(group))))
        steps = np.array(pool.map(levers.steps_of, list(sw), chunksize=64))
        for g in range(len(group)):
            s, f = steps[g * runs : (g + 1) * runs], fell[g * runs : (g + 1) * runs]
            within = rs.within_steps(s)
            out.append({
                "within_5_steps": float(within.mean()),
                "within_5_steps_95ci": list(rs.wilson_interval(int(within.sum()), runs)),
                "within_10_steps": float(rs.within_steps(s, 10).mean()),
                "fell": float(f.mean()),
                "per_velocity": {f"{v}": float(within[velocity == v].mean()) for v in rs.VELOCITIES},
                "steps_hist": np.bincount(np.where(s < 0, 0, np.minimum(s, 20)), minlength=21).tolist(),
            })  # fmt: skip
    return out


def contra_rule2_window(a: float, b: float, d: float):
    """``coordination.rule_shifts`` with the contralateral rule-2 window ``[a − b v, a − b v +
    d)`` s (v: rule velocity), on the Config's edge list."""
    base = coordination.rule_shifts

    def rule_shifts(params, cfg, leg_state, targets, rel_load, tables):
        shifts = base(params, cfg, leg_state, targets, rel_load, tables)
        (swinging, time_in_state), direction, r = leg_state, targets[3], params.rules
        lo = a - b * r.velocity_scale * jnp.abs(params.velocity)
        contra = (1.0 - swinging) * clock.window(time_in_state, lo, lo + d, cfg.ctrl_dt, cfg)
        # Rule 2 (index 1): the ipsilateral edges keep their shift, the contralateral ones get
        # the window above.
        topo = channels.topology(channels.edges_of(cfg))
        sl = topo.slices[1]
        sender, is_contra = topo.sender[sl], CONTRA[topo.sender[sl], topo.receiver[sl]]
        table = channels.entries(tables, "r2_shift", direction)
        return shifts.at[sl].set(
            shifts[sl] * (1.0 - is_contra) + table * is_contra * contra[sender]
        )

    return rule_shifts


def probe_contra_rule2(windows: str, runs: int, seed: int, pool) -> list[dict]:
    """Scores of ``tuned_coupled`` with each ``a,b,d`` contralateral rule-2 window (';' list)."""
    base, rows = coordination.rule_shifts, []
    try:
        for w in windows.split(";"):
            a, b, d = map(float, w.split(","))
            coordination.rule_shifts = contra_rule2_window(a, b, d)
            jax.clear_caches()  # the window constants are baked in at trace time
            rows.append({"contra_r2_window": [a, b, d]} | score([BASE], runs, seed, pool)[0])
            print(json.dumps(rows[-1]), flush=True)
    finally:
        coordination.rule_shifts = base
        jax.clear_caches()
    return rows


def _provenance() -> dict:
    """Device and UTC time for an output JSON."""
    return {
        "device": str(jax.devices()[0].device_kind),
        "date_utc": time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()),
    }


def rescore(args) -> None:
    """Scores of earlier search variants (``--rescore FILE:i,j``) on further independent draws."""
    path, indices = args.rescore.rsplit(":", 1)
    with open(path) as f:
        found = json.load(f)["variants"]
    idx = [int(i) for i in indices.split(",")]
    thetas = [found[i]["theta"] for i in idx]
    doc = {"what": f"rescore of {os.path.basename(path)} variants", "indices": idx,
           "thetas": thetas, "runs": args.check_runs, "scores": {}, **_provenance()}  # fmt: skip
    os.environ["JAX_PLATFORMS"] = "cpu"
    with mp.get_context("spawn").Pool(args.workers) as pool:
        for seed in map(int, args.seeds.split(",")):
            doc["scores"][seed] = score(thetas, args.check_runs, seed, pool)
            print(seed, [round(r["within_5_steps"], 4) for r in doc["scores"][seed]], flush=True)
    with open(args.out, "w") as f:
        json.dump(doc, f, indent=1)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variants", type=int, default=256, help="Sobol sample size (power of 2)")
    ap.add_argument("--runs", type=int, default=2000, help="random starts per variant (search)")
    ap.add_argument("--seed", type=int, default=11, help="draws of the search")
    ap.add_argument("--check-seed", type=int, default=12, help="independent validation draws")
    ap.add_argument("--check-runs", type=int, default=4000)
    ap.add_argument("--top", type=int, default=8, help="variants validated")
    ap.add_argument("--sobol-seed", type=int, default=0)
    ap.add_argument("--spread", type=float, default=1.0, help="shrink SPACE's ranges about BASE")
    ap.add_argument("--workers", type=int, default=max(mp.cpu_count() - 1, 1))
    ap.add_argument("--contra-r2", default="", help="'a,b,d;…' windows to probe (no search)")
    ap.add_argument("--rescore", default="", help="'SEARCH.json:i,j,…': rescore those variants")
    ap.add_argument("--seeds", default="13,14,15,16", help="draws of --rescore (--check-runs each)")
    ap.add_argument("--out", required=True, help="JSON output")
    args = ap.parse_args(argv)
    if args.rescore:
        rescore(args)
        return
    if args.contra_r2:
        os.environ["JAX_PLATFORMS"] = "cpu"
        with mp.get_context("spawn").Pool(args.workers) as pool:
            base = score([BASE], args.check_runs, args.check_seed, pool)[0]
            rows = probe_contra_rule2(args.contra_r2, args.check_runs, args.check_seed, pool)
        doc = {"what": "contralateral rule-2 window probe on tuned_coupled", "baseline": base,
               "runs": args.check_runs, "seed": args.check_seed, "probes": rows,
               **_provenance()}  # fmt: skip
        with open(args.out, "w") as f:
            json.dump(doc, f, indent=1)
        return
    names = list(SPACE)
    base = np.array([BASE[n] for n in names])
    lo = base + args.spread * (np.array([SPACE[n][0] for n in names]) - base)
    hi = base + args.spread * (np.array([SPACE[n][1] for n in names]) - base)
    unit = qmc.Sobol(len(names), scramble=True, seed=args.sobol_seed).random(args.variants)
    thetas = [BASE] + [dict(zip(names, map(float, qmc.scale(u[None], lo, hi)[0]))) for u in unit]
    doc = {
        "what": __doc__.split("\n\n")[0], **_provenance(), "space": SPACE,
        "search": {"runs": args.runs, "seed": args.seed, "spread": args.spread}, "variants": [],
    }  # fmt: skip
    start = time.perf_counter()
    os.environ["JAX_PLATFORMS"] = "cpu"  # the host-analysis workers must not take the GPU
    with mp.get_context("spawn").Pool(args.workers) as pool:
        scores = score(thetas, args.runs, args.seed, pool)
        rows = [{"theta": t, "search": s} for t, s in zip(thetas, scores)]
        rows[0]["name"] = "tuned_coupled"
        print(f"search: {len(rows)} variants in {time.perf_counter() - start:.0f} s", flush=True)
        best = sorted(range(1, len(rows)), key=lambda i: -rows[i]["search"]["within_5_steps"])
        chosen = [0, *best[: args.top]]
        for i in chosen:
            print(f"{i:4d} search {rows[i]['search']['within_5_steps']:.4f}", rows[i]["theta"])
        for seed_name, seed in (("scenario", 5), ("check", args.check_seed)):
            found = score([rows[i]["theta"] for i in chosen], args.check_runs, seed, pool)
            for i, s in zip(chosen, found):
                rows[i][seed_name] = s | {"seed": seed, "runs": args.check_runs}
        for i in chosen:
            fn = as_fn(rows[i]["theta"])
            rows[i]["continuum"] = levers.continuum_eval(fn, presets.get_preset("tuned"), pool)
            rows[i]["disturbance"] = levers.disturbance_eval(fn, presets.get_preset("tuned"), pool)
            r = rows[i]
            print(
                f"{i:4d} search {r['search']['within_5_steps']:.4f} scenario "
                f"{r['scenario']['within_5_steps']:.4f} check {r['check']['within_5_steps']:.4f} "
                f"continuum {r['continuum']['all_pass']} disturbance "
                f"{r['disturbance']['recovered_within_3']}/{r['disturbance']['n']} "
                f"{time.perf_counter() - start:.0f} s", flush=True,
            )  # fmt: skip
        doc["variants"] = [{"index": i} | r for i, r in enumerate(rows)]
        doc["validated"] = chosen
        doc["wall_s"] = time.perf_counter() - start
    with open(args.out, "w") as f:
        json.dump(doc, f, indent=1, default=str)


if __name__ == "__main__":
    main()
