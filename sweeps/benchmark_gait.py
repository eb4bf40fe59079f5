"""Per-run cost of the gait summary: numpy reference (gait.summarize) vs the compiled device one.

Usage: python sweeps/benchmark_gait.py [--batches 64,256,1024] [--lengths 1000,3000]
       [--capacity default|lossless|N] [--numpy-runs 64] [--repeats 5] [--json FILE] [--small]

Records are synthetic walks at 100 Hz, the last two thirds analysed (transient = T/3 · dt, i.e.
10 s of a 30-s record): per run a period of 0.5–1.2 s, a duty factor of 0.5–0.8, a tripod,
tetrapod or wave phase pattern jittered by up to ±0.05 cycle, each leg amputated with
probability 0.1, a body-x ramp and a noisy stability margin. The device version is what the
sweep engine compiles, ``jit(vmap(gait_device.summarize))``, fed arrays already on the device;
reported: compile (lower + compile, wall and process-CPU s), the best of ``--repeats`` calls
(wall, per run) and the mean process-CPU time per run. The numpy reference runs one record at
a time on the first ``--numpy-runs`` records of each length, and the device results on those
records are checked against it (float columns within 1e-5, phases circularly, labels equal).
"""

import argparse
import datetime
import json
import os
import platform
import time
from functools import partial

import jax
import numpy as np

from walknet_jax.analysis import gait
from walknet_jax.analysis import gait_device as gd

DT = 0.01
PATTERNS = np.stack([gait.TRIPOD_PATTERN, gait.TETRAPOD_PATTERNS[0], gait.WAVE_PATTERN])


def walks(n: int, n_t: int, seed: int = 0) -> dict:
    """``n`` synthetic walking records of ``n_t`` samples (module doc), numpy arrays."""
    rng = np.random.default_rng(seed)
    period = rng.integers(50, 121, n)[:, None, None]
    duty = rng.uniform(0.5, 0.8, n)[:, None, None]
    onset = np.round(
        (PATTERNS[rng.integers(0, 3, n)] + rng.uniform(-0.05, 0.05, (n, 6))) * period[:, 0]
    )
    t = np.arange(n_t)[None, :, None]
    swinging = np.empty((n, n_t, 6), np.uint8)
    for a in range(0, n, 4096):  # bounded temporaries for chunks of 65,536 runs
        b = slice(a, a + 4096)
        swinging[b] = np.mod(t - onset[b, None, :], period[b]) < (1 - duty[b]) * period[b]
    speed = rng.uniform(0.05, 0.5, n)[:, None].astype(np.float32)
    return {
        "swinging": swinging,
        "leg_mask": (rng.random((n, 6)) > 0.1).astype(np.uint8),
        "body_x": speed * (np.arange(n_t, dtype=np.float32) * DT),
        "stability_margin": rng.normal(0.05, 0.02, (n, n_t)).astype(np.float32),
        "fell": np.zeros(n, bool),
        "diverged": np.zeros(n, bool),
    }


def numpy_cost(rec: dict, transient: float, n: int) -> tuple[list, float, float]:
    """Reference rows (dicts) of the first ``n`` records and their (wall, CPU) s per run."""
    kw = {k: v[:n] for k, v in rec.items() if k != "swinging"}
    w0, c0 = time.perf_counter(), time.process_time()
    rows = gait.summarize_batch(rec["swinging"][:n], DT, transient=transient, **kw)
    return rows.to_dict("records"), (time.perf_counter() - w0) / n, (time.process_time() - c0) / n


def device_cost(rec: dict, transient: float, capacity, repeats: int) -> dict:
    """Compile and run ``jit(vmap(summarize))`` on the batch; timings and the outputs."""
    f = jax.jit(jax.vmap(partial(gd.summarize, dt=DT, transient=transient, capacity=capacity)))
    args = {k: jax.device_put(v) for k, v in rec.items()}
    jax.block_until_ready(args)
    sw = args.pop("swinging")
    w0, c0 = time.perf_counter(), time.process_time()
    compiled = f.lower(sw, **args).compile()
    compile_wall, compile_cpu = time.perf_counter() - w0, time.process_time() - c0
    out = jax.block_until_ready(compiled(sw, **args))  # warm-up
    walls, c0 = [], time.process_time()
    for _ in range(repeats):
        w0 = time.perf_counter()
        jax.block_until_ready(compiled(sw, **args))
        walls.append(time.perf_counter() - w0)
    n = sw.shape[0]
    return {
        "compile_wall_s": compile_wall,
        "compile_cpu_s": compile_cpu,
        "run_wall_us": min(walls) / n * 1e6,
        "run_cpu_us": (time.process_time() - c0) / repeats / n * 1e6,
        "out": jax.tree.map(np.asarray, out),
    }


def disagreements(out: dict, rows: list) -> int:
    """Columns of the reference rows the device misses beyond 1e-5 (phases circularly)."""
    bad = 0
    for i, r in enumerate(rows):
        for k in gd.SUMMARY_COLUMNS:
            d = out[k][i]
            if k.startswith("gait_class"):
                bad += gd.GAIT_CLASSES[int(d)] != r[k]
            elif isinstance(r[k], float) and (np.isnan(r[k]) or np.isnan(d)):
                bad += np.isnan(r[k]) != np.isnan(d)
            elif k.startswith("phase_") and not k.startswith("phase_R"):
                bad += gait.circular_distance(d, r[k]) > 1e-5
            else:
                bad += abs(float(d) - float(r[k])) > 1e-5 * max(1.0, abs(float(r[k])))
    return int(bad)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", default="64,256,1024", help="runs per compiled call")
    parser.add_argument("--lengths", default="1000,3000", help="samples per record (100 Hz)")
    parser.add_argument("--capacity", default="default", help="default, lossless or a number")
    parser.add_argument("--numpy-runs", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    parser.add_argument("--small", action="store_true", help="batches 16,64; lengths 500,1000")
    a = parser.parse_args()
    if a.small:
        a.batches, a.lengths, a.numpy_runs, a.repeats = "16,64", "500,1000", 16, 2
    dev = jax.devices()[0]
    head = {
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "device": f"{dev.platform}: {dev.device_kind}",
        "host": f"{platform.node()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}",
        "jax": jax.__version__,
    }
    print(" | ".join(f"{k} {v}" for k, v in head.items()), flush=True)
    results = []
    for n_t in [int(x) for x in a.lengths.split(",")]:
        transient = n_t // 3 * DT
        cap = {"default": None, "lossless": gd.lossless_capacity(n_t, DT, transient)}.get(
            a.capacity, a.capacity
        )
        cap = None if cap is None else int(cap)
        batches = [int(x) for x in a.batches.split(",")]
        rec = walks(max(batches + [a.numpy_runs]), n_t)
        rows, np_wall, np_cpu = numpy_cost(rec, transient, a.numpy_runs)
        print(f"T={n_t}: numpy {np_wall * 1e3:.2f} ms/run wall, {np_cpu * 1e3:.2f} ms CPU")
        for b in batches:
            r = device_cost({k: v[:b] for k, v in rec.items()}, transient, cap, a.repeats)
            checked = min(b, a.numpy_runs)
            bad = disagreements({k: v[:checked] for k, v in r.pop("out").items()}, rows[:checked])
            used = gd.default_capacity(n_t, DT, transient) if cap is None else cap
            row = {"samples": n_t, "batch": b, "capacity": used} | r
            row |= {"numpy_wall_ms": np_wall * 1e3, "numpy_cpu_ms": np_cpu * 1e3}
            row |= {"checked_runs": checked, "disagreeing_values": bad}
            results.append(head | row)
            print(
                f"  batch {b:6d} capacity {used:4d}: compile {r['compile_wall_s']:.1f} s wall "
                f"({r['compile_cpu_s']:.1f} s CPU), run {r['run_wall_us']:.1f} us/run wall "
                f"({r['run_cpu_us']:.1f} us CPU), numpy/device {np_cpu * 1e6 / r['run_cpu_us']:.0f}x (CPU)"
                f", {bad} disagreeing values in {checked} runs",
                flush=True,
            )
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
