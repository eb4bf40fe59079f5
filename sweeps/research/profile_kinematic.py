"""Per-fusion CPU profile of the kinematic closed loop: which XLA thunks take the time.

Compiles ``rollout_batch`` at one batch size, runs it once under ``jax.profiler`` and prints the
thunks (fusions, dots, loops) by total time per control step, each with its output shape, the
JAX op it comes from and the main HLO ops fused into it. Times under the profiler are inflated;
read the shares, not the absolute numbers.

Usage: python sweeps/research/profile_kinematic.py [--batch 4096] [--steps 20] [--top 40]
"""

import argparse
import collections
import glob
import gzip
import json
import re
import tempfile

import jax
import jax.numpy as jnp

from walknet_jax import presets, rollout
from walknet_jax.controller import specialize
from walknet_jax.types import Config

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--batch", type=int, default=4096)
parser.add_argument("--steps", type=int, default=20, help="control steps in the profiled call")
parser.add_argument("--top", type=int, default=40)
args = parser.parse_args()

cfg = Config(duration=args.steps * 0.01, record_stride=10)
params = rollout.batch_params(presets.get_preset(presets.DEFAULT_PRESET), args.batch)
params = params.replace(velocity=jnp.linspace(0.05, 0.6, args.batch, dtype=jnp.float32))
keys = jax.random.split(jax.random.key(0), args.batch)
cfg = specialize.specialize(params, cfg)  # what rollout.rollout_batch runs for these Params
compiled = jax.jit(lambda p, k: rollout.rollout_batch(p, cfg, k)).lower(params, keys).compile()
hlo = compiled.as_text()
jax.block_until_ready(compiled(params, keys))
with tempfile.TemporaryDirectory() as trace_dir:
    jax.profiler.start_trace(trace_dir, create_perfetto_trace=True)
    jax.block_until_ready(compiled(params, keys))
    jax.profiler.stop_trace()
    (path,) = glob.glob(f"{trace_dir}/**/*.trace.json.gz", recursive=True)
    with gzip.open(path) as f:
        events = json.load(f)["traceEvents"]

total, count = collections.Counter(), collections.Counter()
for e in events:
    if e.get("ph") == "X" and not e["name"].startswith(("ThunkExecutor", "$", "end:")):
        total[e["name"]] += e.get("dur", 0)
        count[e["name"]] += 1


def describe(name: str) -> str:
    m = re.search(r"%" + re.escape(name) + r" = (\S+) \w+\(.*", hlo)
    if not m:
        return ""
    op = re.search(r'op_name="([^"]*)"', m.group(0))
    op = op.group(1).split("closed_call/")[-1] if op else ""
    ops = collections.Counter()
    called = re.search(r"calls=(%[\w.\-]+)", m.group(0))
    if called:
        body = re.search(re.escape(called.group(1)) + r" (\(.*?\n\})", hlo, re.DOTALL).group(1)
        ops = collections.Counter(re.findall(r"= \w+\[[^\]]*\][^ ]* (\w[\w-]*)\(", body))
        for k in ("parameter", "bitcast", "broadcast", "constant", "slice"):
            ops.pop(k, None)
    top = ", ".join(f"{k} {v}" for k, v in ops.most_common(6))
    return f"{m.group(1):26s} {op[:32]:32s} {top}"


steps = cfg.n_steps
print(
    f"batch {args.batch}, {steps} steps; thunk time {sum(total.values()) / 1e3 / steps:.2f} ms/step"
)
for name, us in total.most_common(args.top):
    share = us / sum(total.values())
    print(f"{us / 1e3 / steps:7.3f} ms/step {share:6.1%} {name[:30]:30s} {describe(name)}")
