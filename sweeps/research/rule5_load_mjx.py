"""Rule 5 on the MJX body: does loading one leg prolong its stance, and what does the gain cost?

For each rule-5 PEP gain (``rules.r5_pep_gain``, m of PEP shift per unit of relative load) and
each extra downward force on the L2 coxa (N, ``xfrc_applied``), the closed loop walks at a few
velocities from several start postures; reported per (gain, force, velocity): the L2 load during
stance, L2's stance duration and lift-off position (foot x at swing onset), and the gait
statistics of the whole animal (TCS, frac_4down, frac_5down, falls), so one run shows both the
load effect and whether the continuum survives the gain. Written for a GPU::

    python sweeps/research/rule5_load_mjx.py --out results/rule5_mjx

Writes ``rule5.csv`` (one row per run) and ``rule5_summary.csv`` (medians per cell).
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from walknet_jax import legs, presets, rollout, sweep
from walknet_jax.analysis import gait
from walknet_jax.bodies import mjx_body
from walknet_jax.types import Config


def leg_steps(swinging, foot_x, leg, dt, transient):
    """Stance durations (s) and lift-off foot x (m) of one leg after the transient."""
    sw = swinging[:, leg] > 0.5
    onsets = np.flatnonzero(~sw[:-1] & sw[1:]) + 1
    ends = np.flatnonzero(sw[:-1] & ~sw[1:]) + 1
    first = int(transient / dt)
    stance, lift = [], []
    for t in onsets[onsets > first]:
        before = ends[ends < t]
        if before.size:
            stance.append((t - before[-1]) * dt)
        lift.append(foot_x[t - 1, leg])
    return np.array(stance), np.array(lift)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="tuned_mjx", choices=presets.PRESETS)
    p.add_argument("--gains", default="-0.005,-0.02,-0.04,-0.08")
    p.add_argument("--forces", default="0,60,120")
    p.add_argument("--velocities", default="0.1,0.3,0.6,0.75")
    p.add_argument("--postures", type=int, default=4)
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--transient", type=float, default=10.0)
    p.add_argument("--out", default="results/rule5_mjx")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    gains, forces, velocities = (
        sweep.parse_values(a).tolist() for a in (args.gains, args.forces, args.velocities)
    )
    cfg = Config(body="mjx", duration=args.duration)
    base = presets.get_preset(args.preset)
    batched, table = sweep.grid(base, velocities, args.postures, seed=0)
    cells = list(itertools.product(gains, forces))
    n = len(table)
    params = jax.tree_util.tree_map(lambda x: jnp.concatenate([x] * len(cells)), batched)
    gain_col = np.repeat([g for g, _ in cells], n)
    force_col = np.repeat([f for _, f in cells], n)
    params = params.replace(
        rules=params.rules.replace(r5_pep_gain=jnp.asarray(gain_col, jnp.float32))
    )

    def one(p, force, key):
        ctrl, body = rollout.initial_state(p, cfg, key)
        body = mjx_body.press_down(cfg, body, "L2_coxa", force)
        return rollout.simulate(p, cfg, key, carry=(ctrl, body))[1]

    keys = jax.random.split(jax.random.key(0), len(gain_col))
    t0 = time.perf_counter()
    rec = jax.jit(jax.vmap(one))(params, jnp.asarray(force_col, jnp.float32), keys)
    rec = jax.tree_util.tree_map(np.asarray, rec)
    print(
        f"{len(gain_col)} runs × {args.duration:g} s in {time.perf_counter() - t0:.1f} s "
        f"on {jax.devices()[0].device_kind}",
        flush=True,
    )
    leg = legs.leg_index("L2")
    rows = []
    for i in range(len(gain_col)):
        s = gait.summarize(
            rec.swinging[i],
            cfg.ctrl_dt,
            body_x=rec.x[i],
            fell=rec.fell[i],
            transient=args.transient,
        )
        stance, lift = leg_steps(rec.swinging[i], rec.foot_x[i], leg, cfg.ctrl_dt, args.transient)
        first = int(args.transient / cfg.ctrl_dt)
        in_stance = rec.swinging[i, first:, leg] < 0.5
        rows.append(
            {
                "r5_pep_gain": gain_col[i],
                "force_N": force_col[i],
                "velocity": float(table["velocity"].iloc[i % n]),
                "seed": int(table["seed"].iloc[i % n]),
                "L2_load_N": float(rec.load[i, first:, leg][in_stance].mean()),
                "L2_stance_s": float(np.median(stance)) if stance.size else np.nan,
                "L2_liftoff_x_m": float(np.median(lift)) if lift.size else np.nan,
                **{
                    k: s[k]
                    for k in ("tcs", "frac_4down", "frac_5down", "period_s", "speed_mps", "fell")
                },
            }
        )
    df = pd.DataFrame(rows)
    df.to_csv(out / "rule5.csv", index=False, float_format="%.5g")
    summary = df.groupby(["r5_pep_gain", "velocity", "force_N"]).agg(
        L2_load_N=("L2_load_N", "median"),
        L2_stance_s=("L2_stance_s", "median"),
        L2_liftoff_x_m=("L2_liftoff_x_m", "median"),
        tcs_min=("tcs", "min"),
        frac_4down_min=("frac_4down", "min"),
        frac_5down_min=("frac_5down", "min"),
        falls=("fell", "sum"),
    )
    summary.to_csv(out / "rule5_summary.csv", float_format="%.4g")
    with pd.option_context("display.width", 200, "display.max_rows", 200):
        print(summary.round(3).to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
