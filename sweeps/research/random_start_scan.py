"""Random-start convergence vs contralateral coupling strength (random-start scenario, a GPU scan).

``tuned`` converges from random leg configurations to its stable pattern within 5 L1 steps in
~73 % of the runs (``walknet scenario random-start``), the slow part being the phase between the
two sides. This scan asks whether stronger or weaker contralateral coordination rules change
that: every variant scales the contralateral entries of rule 1 (``r1_swing_shift``: front and
hind partners), rule 2 (``r2_shift``) and rule 3 (``r3_shift``) by a factor, and rule 2's
ipsilateral shift by another; each variant runs the scenario's random starts
(``random_start.run_batch``: same draws, velocities 0.4–0.75 m/s, 30 s, kinematic body) and is
scored with the scenario's own ``pattern.steps_to_convergence``. Host analysis runs in a process
pool (spawned: JAX is multithreaded).

Usage (one GPU call, ~1 min on an H200 for 128 variants × 256 runs):
    python sweeps/research/random_start_scan.py --runs 256 --out results/scenarios/random-start/contra_scan.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing as mp
import time

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import legs, presets, rollout
from walknet_jax.scenarios import pattern
from walknet_jax.scenarios import random_start as rs
from walknet_jax.types import Config

R1_CONTRA = (0.0, 1.0, 1.5, 2.0)
R2_CONTRA = (0.0, 1.0, 2.0, 3.0)
R3_CONTRA = (0.0, 1.0, 2.0, 3.0)
R2_IPSI = (1.0, 0.7)


def steps_of(swinging: np.ndarray) -> int:
    """Steps of L1 to convergence of one (T, 6) record (−1: never)."""
    r = pattern.steps_to_convergence(swinging.astype(float), Config().ctrl_dt, 0)
    return -1 if r["steps"] is None else int(r["steps"])


def variant(base, r1c: float, r2c: float, r3c: float, r2i: float):
    """``base`` with its contralateral rule-1/2/3 shifts and ipsilateral rule-2 shift scaled."""
    contra = jnp.asarray(legs.CONTRA, jnp.float32)
    ipsi_pa = jnp.asarray(legs.IPSI_POST_TO_ANT, jnp.float32)
    r = base.rules
    return base.replace(
        rules=r.replace(
            r1_swing_shift=r.r1_swing_shift * (1 - contra) + r1c * r.r1_swing_shift * contra,
            r2_shift=r.r2_shift * (1 - contra - ipsi_pa)
            + r2i * r.r2_shift * ipsi_pa
            + r2c * r.r2_shift * contra,
            r3_shift=r.r3_shift * (1 - contra) + r3c * r.r3_shift * contra,
        )
    )


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=256, help="random starts per variant (default 256)")
    ap.add_argument("--workers", type=int, default=max(mp.cpu_count() - 2, 1))
    ap.add_argument("--out", required=True, help="JSON output")
    args = ap.parse_args(argv)
    base, cfg = presets.get_preset("tuned"), Config(duration=rs.DURATION)
    velocity, keys = rs.draws(args.runs)
    rows, start = [], time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        for r1c, r2c, r3c, r2i in itertools.product(R1_CONTRA, R2_CONTRA, R3_CONTRA, R2_IPSI):
            p = variant(base, r1c, r2c, r3c, r2i)
            params = rollout.batch_params(p, args.runs).replace(velocity=jnp.asarray(velocity))
            rec = jax.device_get(rs.run_batch(params, cfg, keys)[0])
            steps = np.array(pool.map(steps_of, list(np.asarray(rec.swinging)), chunksize=8))
            within = rs.within_steps(steps)
            row = {
                "r1_contra": r1c, "r2_contra": r2c, "r3_contra": r3c, "r2_ipsi": r2i,
                "within_5_steps": float(within.mean()),
                "within_10_steps": float(rs.within_steps(steps, 10).mean()),
                "never": float((steps < 0).mean()),
                "fell": float(np.asarray(rec.fell).any(axis=1).mean()),
                "per_velocity": {f"{v}": float(within[velocity == v].mean()) for v in rs.VELOCITIES},
            }  # fmt: skip
            rows.append(row)
            print(json.dumps(row), f"{time.perf_counter() - start:.0f} s", flush=True)
    doc = {"device": str(jax.devices()[0].device_kind), "runs_per_variant": args.runs,
           "duration_s": rs.DURATION, "velocities_mps": list(rs.VELOCITIES), "variants": rows}  # fmt: skip
    with open(args.out, "w") as f:
        json.dump(doc, f, indent=1)


if __name__ == "__main__":
    main()
