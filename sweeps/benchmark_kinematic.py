"""Kinematic-body closed-loop throughput over batch sizes (default batches 1, 256, 4096).

Usage: python sweeps/benchmark_kinematic.py [--batches 1,256,4096] [--duration 2] [--json FILE]
       [--cpu-devices N]

On a CPU the batch is sharded over N XLA host devices (default $WALKNET_CPU_DEVICES or one per
core; ``walknet_jax/host_devices.py``), as ``walknet bench`` does.
"""

import argparse
import datetime
import json

from walknet_jax import host_devices
from walknet_jax.sweep import benchmark

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--batches", default="1,256,4096")
parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds per timing run")
parser.add_argument("--json", default=None, help="also write the results to this JSON file")
parser.add_argument("--cpu-devices", type=int, default=None, help="XLA host devices (CPU)")
args = parser.parse_args()
host_devices.request_cpu_devices(args.cpu_devices)  # before JAX starts its backends

results = []
for batch in [int(b) for b in args.batches.split(",")]:
    r = benchmark.kinematic_throughput(batch, duration=args.duration)
    r["date"] = datetime.date.today().isoformat()
    print(benchmark.format_result(r), flush=True)
    results.append(r)
if args.json:
    with open(args.json, "w") as f:
        json.dump(results, f, indent=2)
