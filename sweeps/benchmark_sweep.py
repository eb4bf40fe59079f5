"""End-to-end sweep throughput beside the closed loop alone, on the same batch and duration.

In one process: ``benchmark``'s closed-loop timing (``walknet bench``: best of 2 calls after
compiling; kinematic at the sweep's duration, MJX at ``--bench-duration`` and scaled to the
sweep's) at a batch of the sweep's chunk size, then ``sweep.engine.run_spec`` of the whole
sweep into a fresh store (compile, simulate, analyse on the device, write), then one chunk of
the compiled sweep program timed alone. Prints env-steps/s of both and their ratio, compile
time, the share of the sweep's wall time spent outside the compiled program (wall − compile
− chunks × chunk time), the sweep's peak host RSS, the device, and the CPU time per env-step
of one bench call and of one sweep chunk (on a shared machine, where wall times swing with the
load, their ratio is the steadier comparison); ``--json`` writes them.

Sweeps (``--sweep``):

- ``cpu2496``: 32 velocities × 13 rule-gain vectors × 6 start postures = 2,496 kinematic runs
  × 30 s, ``tuned`` (the CPU sweep of the engine's first measurement: 26 % of the bench);
- ``million``: ``sweeps/rule_gain_continuum.py``, 1,008,000 kinematic runs × 30 s;
- ``mjx10k``: ``sweeps/mjx_10k.py``'s 10,296 MJX runs × 30 s, ``tuned_mjx``, one chunk; the
  target compares the sweep's wall time with the bench's compile + closed-loop time.

``--small`` shrinks each sweep to a CPU check of the same code (about a minute).

Usage (CPU, measured niced on a shared machine; run twice with ``--compile-cache DIR`` to see
a second sweep that loads its compiled programs)::

    nice -n 10 python sweeps/benchmark_sweep.py --sweep cpu2496 --chunk 1248
    python sweeps/benchmark_sweep.py --sweep million --chunk 63000 --json million.json
    python sweeps/benchmark_sweep.py --sweep mjx10k --json mjx.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import jax

from walknet_jax import host_devices

sys.path.insert(0, str(Path(__file__).resolve().parent))


def sweep_spec(name: str, small: bool, duration: float | None):
    """The named sweep (scaled down with ``small``) and its body."""
    import mjx_10k
    import rule_gain_continuum

    if name == "million":
        if small:
            return rule_gain_continuum.build_spec("0.05:0.75:4", "0,1,2", 2, 2.0, 0.5)
        return rule_gain_continuum.build_spec(duration=duration or 30.0)
    if name == "cpu2496":
        v, s, d, t = ("0.05:0.75:4", 2, 2.0, 0.5) if small else ("0.05:0.75:32", 6, 30.0, 10.0)
        args = argparse.Namespace(preset="tuned", velocities=v, seeds=s, duration=d, transient=t)
        spec = mjx_10k.build_spec(args)
        changes = {"name": "cpu2496", "body": "kinematic", "masks": [""]}
        return type(spec).from_dict(spec.to_dict() | changes | _duration(duration))
    v, s, d = ("0.1", 1, 0.2) if small else ("0.1:0.6:6", 6, 30.0)
    args = argparse.Namespace(preset="tuned_mjx", velocities=v, seeds=s, duration=d, transient=0.1)
    spec = mjx_10k.build_spec(args)
    if small:
        spec = type(spec).from_dict(spec.to_dict() | {"masks": ["", "L2"]})
    return type(spec).from_dict(spec.to_dict() | {"transient": 0.1 if small else 5.0})


def _duration(duration):
    """Spec changes for another duration (the transient at most a third of it)."""
    return {} if duration is None else {"duration": duration, "transient": min(10.0, duration / 3)}


def peak_rss_reset() -> None:
    """Reset the kernel's peak-RSS mark of this process (``VmHWM``), where Linux allows."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def peak_rss_mb() -> float:
    """Peak resident set size since the last reset (``VmHWM``), else since start, MB."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def cpu_seconds() -> float:
    """User + system CPU time of this process so far, s."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def bench(spec, batch: int, bench_duration: float | None) -> dict:
    """Closed loop alone at ``batch`` (as ``walknet bench``), scaled to the sweep's duration;
    then one more (compiled) call timed in CPU seconds."""
    from walknet_jax.rollout import rollout_batch
    from walknet_jax.sweep import benchmark
    from walknet_jax.types import Config

    d = min(bench_duration or spec.duration, spec.duration)
    if spec.body == "kinematic":
        r = benchmark.kinematic_throughput(batch, duration=d, preset=spec.preset)
        compile_s, wall = r["compile_s"], r["wall_s"]
        params, cfg, keys = benchmark.kinematic_inputs(batch, d, spec.preset)
        fn, args = (lambda p, k: rollout_batch(p, cfg, k)), (params, keys)
    else:
        cfg = Config(body="mjx", duration=d, n_substeps=spec.n_substeps, record_stride=10)
        fn, args = benchmark.mjx_programs(cfg, batch, spec.preset)["closed"]
        _, compile_s, wall = benchmark.timed(fn, args, repeats=2)
    start = cpu_seconds()
    jax.block_until_ready(fn(*args))
    steps = batch * round(d / Config.ctrl_dt)
    return {
        "batch": batch,
        "duration_s": d,
        "compile_s": compile_s,
        "sim_s": wall * spec.duration / d,
        "env_steps_per_s": steps / wall,
        "cpu_us_per_env_step": 1e6 * (cpu_seconds() - start) / steps,
    }


def chunk_seconds(spec, chunk: int) -> tuple[float, float]:
    """One chunk of the (already compiled) sweep program, timed alone: (best wall of 2, s;
    CPU µs per env-step of the last call)."""
    from walknet_jax.sweep import engine as E

    runner = E.prepare(spec, spec.plan(), chunk)
    best = float("inf")
    for _ in range(2):
        start, cpu = time.perf_counter(), cpu_seconds()
        E.fetch(runner, E.launch(runner, 0))
        best = min(best, time.perf_counter() - start)
    return best, 1e6 * (cpu_seconds() - cpu) / (chunk * spec.config().n_steps)


def measure(args) -> dict:
    from walknet_jax.sweep import engine as E

    spec = sweep_spec(args.sweep, args.small, args.duration)
    if args.records:
        spec = type(spec).from_dict(spec.to_dict() | {"records": args.records})
    one_chunk = args.sweep == "mjx10k"  # compared with the closed loop at that batch
    chunk = args.chunk or (spec.n_runs if one_chunk else E.auto_chunk_size(spec, spec.n_runs))
    ref = bench(spec, chunk, args.bench_duration)
    out = Path(args.out or tempfile.mkdtemp(prefix="benchmark_sweep_"))
    peak_rss_reset()
    res = E.run_spec(spec, out, chunk_size=chunk, overwrite=True, progress=not args.no_progress)
    rss = peak_rss_mb()
    if res.n_chunks == 1:  # the single chunk's device time, from dispatch to fetched
        t_chunk, cpu_step = res.timeline[0][2] - res.timeline[0][1], float("nan")
    else:
        t_chunk, cpu_step = chunk_seconds(spec, chunk)
    inside = res.chunks_run * t_chunk
    env = res.env_steps_per_s
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="minutes"),
        "device": jax.devices()[0].device_kind,
        "n_devices": len(jax.devices()),
        "sweep": args.sweep + (" --small" if args.small else ""),
        "body": spec.body,
        "n_runs": res.n_runs,
        "duration_s": spec.duration,
        "chunk": res.chunk_size,
        "n_chunks": res.n_chunks,
        "records": res.records,
        "sweep_wall_s": res.wall_s,
        "sweep_compile_s": res.compile_s,
        "sweep_env_steps_per_s": env,
        "sweep_env_steps_per_s_after_compile": env * res.wall_s / (res.wall_s - res.compile_s),
        "chunk_program_s": t_chunk,
        "chunk_cpu_us_per_env_step": cpu_step,
        "program_cpu_ratio": ref["cpu_us_per_env_step"] / cpu_step,
        "outside_program_share": (res.wall_s - res.compile_s - inside) / res.wall_s,
        "compile_share": res.compile_s / res.wall_s,
        "sweep_peak_rss_mb": rss,
        "bench": ref,
        "ratio": env / ref["env_steps_per_s"],
        "ratio_after_compile": env * res.wall_s / (res.wall_s - res.compile_s)
        / ref["env_steps_per_s"],
        "wall_vs_bench_compile_plus_sim": res.wall_s / (ref["compile_s"] + ref["sim_s"]),
        "out": str(out),
    }  # fmt: skip


def report(m: dict) -> str:
    """The numbers of :func:`measure` as five lines."""
    b = m["bench"]
    scaled = "" if b["duration_s"] == m["duration_s"] else ", scaled"
    head = (
        f"{m['sweep']}: {m['n_runs']:,} {m['body']} runs × {m['duration_s']:g} s on "
        f"{m['device']} × {m['n_devices']}, chunk {m['chunk']:,} ({m['n_chunks']} chunks), "
        f"records {m['records']}"
    )
    sweep = (
        f"  sweep end to end : {m['sweep_wall_s']:.1f} s, {m['sweep_env_steps_per_s']:,.0f} "
        f"env-steps/s (compile {m['sweep_compile_s']:.1f} s; "
        f"{m['sweep_env_steps_per_s_after_compile']:,.0f} after it)"
    )
    ref = (
        f"  bench closed loop: {b['env_steps_per_s']:,.0f} env-steps/s at batch {b['batch']:,} "
        f"(compile {b['compile_s']:.1f} s, {b['sim_s']:.1f} s for the sweep's duration{scaled})"
    )
    ratio = (
        f"  ratio sweep/bench: {m['ratio']:.3f} end to end, {m['ratio_after_compile']:.3f} "
        f"after compile; sweep wall / (bench compile + sim) = "
        f"{m['wall_vs_bench_compile_plus_sim']:.3f}"
    )
    outside = (
        f"  outside the compiled program: {100 * m['outside_program_share']:.1f} % of the wall "
        f"(compile {100 * m['compile_share']:.1f} %; one chunk {m['chunk_program_s']:.2f} s); "
        f"sweep peak RSS {m['sweep_peak_rss_mb']:,.0f} MB"
    )
    cpu = (
        f"  CPU time per env-step: bench {b['cpu_us_per_env_step']:.3f} µs, sweep chunk "
        f"{m['chunk_cpu_us_per_env_step']:.3f} µs (bench / chunk {m['program_cpu_ratio']:.3f})"
    )
    return f"{head}\n{sweep}\n{ref}\n{ratio}\n{outside}\n{cpu}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sweep", default="cpu2496", choices=("cpu2496", "million", "mjx10k"))
    p.add_argument("--chunk", type=int, default=None, help="runs per chunk (default: auto)")
    p.add_argument("--duration", type=float, default=None, help="s per run (default: sweep's)")
    p.add_argument("--bench-duration", type=float, default=None, help="s per bench call")
    p.add_argument("--records", default=None, help="override the sweep's records choice")
    p.add_argument("--out", default=None, help="sweep output directory (default: a temp dir)")
    p.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    p.add_argument("--small", action="store_true", help="a small version for a CPU check")
    p.add_argument("--cpu-devices", type=int, default=None, help="XLA host devices (CPU)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument(
        "--compile-cache",
        default=None,
        help="keep compiled programs in this directory (a second call then loads them); "
        "default: compile afresh",
    )
    args = p.parse_args(argv)
    host_devices.request_cpu_devices(args.cpu_devices)  # before JAX starts its backends
    if args.compile_cache:
        from walknet_jax.cli import compile_cache

        compile_cache.enable(args.compile_cache)
    m = measure(args)
    print(report(m), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(m, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
