"""Held-out check of a stick-insect fit on many noise seeds: Dürr efficacies ± SE.

The fitted controller is stochastic (PEP jitter, ``pep.jitter``), so its coupling efficacies are
estimates from finite runs. ``walknet fit --target stick`` checks its result on 10 unseen seeds
× 60 s (``fit.targets.STICK_HELDOUT_KEYS``); this script evaluates one or more fit.json files on
``--seeds`` further seeds (keys ``--first-key`` …, disjoint from every seed a fit uses) and
reports, per Dürr group, the mean over seeds, its standard error, the seed-to-seed standard
deviation, and whether the mean lies inside the Dürr (2005) range — the expected value of the
statistic rather than one sample of it. A GPU runs 256 seeds × 60 s in seconds.

Usage:
    python sweeps/research/stick_heldout.py results/fit/stick/fit.json [more fit.json] \
        --seeds 256 --duration 60 --out results/fit/stick/heldout_wide.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import rollout
from walknet_jax.fit import targets as fit_targets
from walknet_jax.fit.targets import DUERR_RANGES, STICK_SPECS, apply_specs
from walknet_jax.types import Config


def theta_of(fit_json: dict) -> np.ndarray:
    """(P,) fitted values of a stick fit.json, in ``STICK_SPECS`` order."""
    values = fit_json["fitted_params"]
    return np.array([values[s.name]["value"] for s in STICK_SPECS], np.float32)


def per_seed_efficacies(theta, keys, duration: float, transient: float = 5.0) -> dict:
    """Dürr groups per noise seed, averaged over the stick velocities: {group: (K,)}."""
    base = fit_targets.stick_problem().base
    cfg = Config(duration=duration)
    t0 = round(transient / cfg.ctrl_dt)

    def one(v, k):
        p = apply_specs(base.replace(velocity=v), STICK_SPECS, theta)
        sw = rollout.simulate(p, cfg, jax.random.key(k))[1].swinging[t0:]
        return fit_targets.duerr_groups(sw, cfg.ctrl_dt)

    vs = jnp.asarray(fit_targets.STICK_VELOCITIES, jnp.float32)
    fn = jax.jit(jax.vmap(lambda v: jax.vmap(lambda k: one(v, k))(jnp.asarray(keys))))
    per = jax.device_get(fn(vs))  # (V, K) each
    return {k: np.mean(np.asarray(per[k]), axis=0) for k in DUERR_RANGES}


def summarise(per_seed: dict) -> dict:
    """Mean, standard error, seed SD and the in-range verdict per group."""
    out = {}
    for k, (lo, hi) in DUERR_RANGES.items():
        x = per_seed[k]
        mean, sd = float(np.mean(x)), float(np.std(x, ddof=1))
        out[k] = {
            "mean": mean,
            "se": sd / np.sqrt(x.size),
            "sd_per_seed": sd,
            "range": [lo, hi],
            "in_range": bool(lo <= mean <= hi),
        }
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fits", nargs="+", help="fit.json files of stick fits")
    ap.add_argument("--seeds", type=int, default=256, help="noise seeds (default 256)")
    ap.add_argument("--first-key", type=int, default=50_000, help="first seed (default 50000)")
    ap.add_argument("--duration", type=float, default=60.0, help="s per run (default 60)")
    ap.add_argument("--out", default=None, help="JSON output (default: print only)")
    args = ap.parse_args(argv)
    if args.seeds < 2:
        raise SystemExit("error: --seeds must be ≥ 2 (a standard error needs two)")
    keys = tuple(range(args.first_key, args.first_key + args.seeds))
    doc = {
        "device": str(jax.devices()[0].device_kind),
        "seeds": args.seeds,
        "first_key": args.first_key,
        "duration_s": args.duration,
        "velocities_mps": list(fit_targets.STICK_VELOCITIES),
        "fits": {},
    }
    for path in args.fits:
        theta = theta_of(json.loads(Path(path).read_text()))
        start = time.perf_counter()
        res = summarise(per_seed_efficacies(theta, keys, args.duration))
        wall = time.perf_counter() - start
        doc["fits"][path] = {"theta": theta.tolist(), "wall_s": wall, "efficacy": res}
        print(f"{path} ({args.seeds} seeds × {args.duration:g} s, {wall:.1f} s):")
        for k, r in res.items():
            print(
                f"  {k:18s} {r['mean']:.3f} ± {r['se']:.3f} (seed SD {r['sd_per_seed']:.3f}) "
                f"range {r['range']} {'in' if r['in_range'] else 'OUT'}"
            )
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
