"""One sweep as 2 processes × 1 CPU device vs 1 process × 2 CPU devices, end to end.

Usage: python sweeps/benchmark_processes.py [--runs 1024] [--duration 20] [--chunk 128]
       [--repeats 2] [--json FILE]

Both variants run the same `walknet sweep spec` (kinematic body, preset tuned, random start
postures, velocities 0.05–0.7 m/s) from a fresh output directory, alternating, ``--repeats``
times each:

- ``1x2``: ``walknet --cpu-devices 2 sweep spec S --out A --chunk C`` (one process, the chunk
  sharded over 2 host devices);
- ``2x1``: ``walknet --cpu-devices 1 sweep spec S --out B --chunk C --processes 2`` (two
  processes with one device each, loopback coordinator, each its share of the chunks).

Reported per run: wall s of the whole command (interpreter start, imports, compile, simulate,
analyse, write, summary) and the command's own runs/s (runs executed / wall of ``run_spec``).
The load average before and after each run is printed: on a shared machine it says how far the
numbers are from an idle one.
"""

import argparse
import datetime
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
VARIANTS = {
    "1x2": (["--cpu-devices", "2"], []),
    "2x1": (["--cpu-devices", "1"], ["--processes", "2"]),
}


def spec(runs: int, duration: float) -> dict:
    seeds = 32
    return {
        "name": "bench_processes",
        "preset": "tuned",
        "velocities": np.round(np.linspace(0.05, 0.7, max(1, runs // seeds)), 4).tolist(),
        "seeds": seeds,
        "duration": duration,
        "transient": min(5.0, duration / 2),
    }


def run_variant(name: str, spec_file: Path, out: Path, chunk: int) -> dict:
    top, extra = VARIANTS[name]
    cmd = [sys.executable, "-m", "walknet_jax.cli", *top, "sweep", "spec", str(spec_file)]
    cmd += ["--out", str(out), "--chunk", str(chunk), "--no-progress", *extra]
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    load0, start = os.getloadavg()[0], time.perf_counter()
    proc = subprocess.run(
        cmd, env=env | {"JAX_PLATFORMS": "cpu"}, capture_output=True, text=True, check=False
    )
    wall = time.perf_counter() - start
    if proc.returncode:
        raise SystemExit(f"{name} failed:\n{proc.stderr[-3000:]}")
    found = re.search(
        r"^(\d+) runs, .* in ([\d.]+) s \(([\d.]+) runs/s\)", proc.stdout, re.MULTILINE
    )
    return {
        "variant": name,
        "command": " ".join(["walknet", *cmd[3:]]),
        "wall_s": round(wall, 2),
        "run_spec_s": float(found.group(2)),
        "runs_per_s": float(found.group(3)),
        "end_to_end_runs_per_s": round(int(found.group(1)) / wall, 2),
        "load_before": round(load0, 2),
        "load_after": round(os.getloadavg()[0], 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1024, help="runs (multiple of 32)")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated s per run")
    parser.add_argument("--chunk", type=int, default=128, help="runs per chunk (both variants)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--json", default=None, help="also write the results here")
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_processes_") as tmp:
        spec_file = Path(tmp) / "spec.json"
        spec_file.write_text(json.dumps(spec(args.runs, args.duration)))
        for k in range(args.repeats):
            for name in VARIANTS:
                r = run_variant(name, spec_file, Path(tmp) / f"{name}_{k}", args.chunk)
                r["date"] = datetime.datetime.now(datetime.timezone.utc).isoformat("T", "minutes")
                print(json.dumps(r), flush=True)
                results.append(r)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
