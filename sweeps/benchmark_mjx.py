"""Throughput of the MJX body, in one run: bare ``mjx.step`` vs the closed loop (DESIGN §9).

For each batch size it compiles and times, on the same model and the same batch of start states:

* ``bare``   — ``vmap(mjx.step)`` in a ``lax.scan`` (servos hold their start posture);
* ``body``   — the MJX body alone (``mjx_body.sense`` + ``advance`` with scripted sinusoidal joint
  velocity commands, no controller): the body's own overhead over bare physics;
* ``closed`` — the closed loop ``walknet_jax.rollout.rollout_batch`` (controller + MJX body,
  ``cfg.body = 'mjx'``), recording every ``--record-stride`` control steps.

Reported per (mode, batch): physics steps/s (= batch × control steps × n_substeps / wall),
configuration·simulated-seconds/s, compile time (``lower().compile()``), the compiled program's
memory (arguments + outputs + temporaries), the device's peak memory so far, and the ratio
closed / bare. Throughput is the best of ``--repeats`` timed calls after compilation.

Optionally (``--velocity-sweep``) it also runs a small closed-loop velocity sweep on the MJX body
and writes ``summary.csv`` and the figures of ``walknet sweep velocity`` to ``--out``.

Usage::

    python sweeps/benchmark_mjx.py                          # CPU defaults: batches 1, 8, 32
    python sweeps/benchmark_mjx.py --batches 1024,8192,32768 --duration 1 --json out.json
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import platform
import resource
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from walknet_jax import presets
from walknet_jax.bodies import mjx_body
from walknet_jax.sweep import benchmark
from walknet_jax.types import Commands, Config

MODES = ("bare", "body", "closed")


def _versions() -> dict:
    import mujoco

    return {
        "jax": jax.__version__,
        "jaxlib": importlib.metadata.version("jaxlib"),
        "mujoco_mjx": importlib.metadata.version("mujoco-mjx"),
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
    }


def _device_peak_mb() -> float | None:
    stats = jax.devices()[0].memory_stats() or {}
    peak = stats.get("peak_bytes_in_use")
    return None if peak is None else round(peak / 2**20, 1)


def _program_mb(compiled) -> float | None:
    try:
        m = compiled.memory_analysis()
        total = m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes
        return round((total - m.alias_size_in_bytes) / 2**20, 1)
    except Exception:  # noqa: BLE001 (not every backend reports it)
        return None


def _programs(cfg: Config, batch: int, preset: str):
    """(fn, args) per mode: jitted functions and their inputs for one batch size."""
    programs = benchmark.mjx_programs(cfg, batch, preset)
    params, states = programs["params"], programs["states"]

    def body_only(params, states):
        phase = jnp.arange(18, dtype=jnp.float32).reshape(6, 3)

        def one(p, s):
            def step(s, t):
                sensors = mjx_body.sense(p, cfg, s)
                qd = (
                    0.5 * jnp.sin(2 * jnp.pi * t * cfg.ctrl_dt + phase)
                    - 0.1 * sensors.joint_velocities
                )
                cmd = Commands(
                    joint_velocities=qd,
                    swing=jnp.zeros(6),
                    stance=jnp.ones(6),
                    body_velocity=jnp.zeros(2),
                )
                return mjx_body.advance(p, cfg, s, cmd), None

            s = jax.lax.scan(step, s, jnp.arange(cfg.n_steps, dtype=jnp.float32))[0]
            return s.data.qpos

        return jax.vmap(one)(params, states)

    return {
        "bare": programs["bare"],
        "body": (jax.jit(body_only), (params, states)),
        "closed": programs["closed"],
    }


def measure(
    batch: int,
    duration: float,
    modes=MODES,
    preset: str = "seed2013",
    n_substeps: int = 5,
    record_stride: int = 10,
    repeats: int = 2,
) -> list[dict]:
    """Benchmark rows (one dict per mode) at one batch size."""
    cfg = Config(body="mjx", duration=duration, n_substeps=n_substeps, record_stride=record_stride)
    programs = _programs(cfg, batch, preset)
    rows = []
    for mode in modes:
        compiled, compile_s, best = benchmark.timed(*programs[mode], repeats)
        physics = batch * cfg.n_steps * cfg.n_substeps
        rows.append(
            {
                "mode": mode,
                "batch": batch,
                "sim_seconds": duration,
                "n_substeps": n_substeps,
                "physics_dt": cfg.ctrl_dt / n_substeps,
                "compile_s": round(compile_s, 2),
                "wall_s": round(best, 4),
                "physics_steps_per_s": physics / best,
                "config_seconds_per_s": batch * duration / best,
                "program_mb": _program_mb(compiled),
                "device_peak_mb": _device_peak_mb(),
                "host_peak_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            }
        )
        print(_format(rows[-1]), flush=True)
    bare = {r["batch"]: r["physics_steps_per_s"] for r in rows if r["mode"] == "bare"}
    for r in rows:
        if r["batch"] in bare:
            r["ratio_to_bare"] = r["physics_steps_per_s"] / bare[r["batch"]]
    return rows


def _format(r: dict) -> str:
    mem = r["device_peak_mb"] if r["device_peak_mb"] is not None else r["host_peak_mb"]
    return (
        f"{r['mode']:6s} batch {r['batch']:6d}: {r['physics_steps_per_s']:13,.0f} physics steps/s "
        f"{r['config_seconds_per_s']:10,.1f} config·s/s  compile {r['compile_s']:6.1f} s  "
        f"program {r['program_mb']} MB  peak {mem} MB"
    )


def velocity_sweep(
    out: Path,
    velocities: str,
    seeds: int,
    duration: float,
    transient: float,
    preset: str,
    chunk: int,
) -> dict:
    """Closed-loop MJX velocity sweep: summary.csv + figures (no zarr needed)."""
    from walknet_jax import sweep
    from walknet_jax.analysis import io
    from walknet_jax.cli import sweep as cli_sweep

    cfg = Config(body="mjx", duration=duration)
    batched, table = sweep.grid(presets.get_preset(preset), sweep.parse_values(velocities), seeds)
    start = time.perf_counter()
    record = sweep.run_batched(batched, cfg, chunk_size=chunk, progress=False)
    wall = time.perf_counter() - start
    summary = sweep.summarize_record(record, cfg, table, preset, transient)
    out.mkdir(parents=True, exist_ok=True)
    summary["has_record"] = True  # every run of an in-memory sweep keeps its record
    summary.to_csv(out / "summary.csv", index=False)
    ds = io.records_to_dataset(record, cfg)  # the figures read a Dataset, as from a store
    cli_sweep.write_figures(ds, summary, cfg, out, transient, f"{preset}, mjx")
    speed_err = (summary["speed_mps"] / summary["velocity"] - 1).abs()
    result = {
        "runs": len(summary),
        "wall_s_incl_compile": round(wall, 1),
        "falls": int(summary["fell"].astype(bool).sum()),
        "diverged": int(summary["diverged"].astype(bool).sum()),
        "max_speed_error": float(speed_err.max()),
    }
    print("velocity sweep:", json.dumps(result), flush=True)
    cols = ["velocity", "speed_mps", "period_s", "duty", "tcs", "frac_5down", "fell"]
    print(summary.groupby("velocity")[cols[1:]].mean().round(3).to_string(), flush=True)
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cpu = jax.default_backend() == "cpu"
    parser.add_argument("--batches", default="1,8,32" if cpu else "1024,4096,16384,65536")
    parser.add_argument("--duration", type=float, default=0.5 if cpu else 1.0, help="sim s per run")
    parser.add_argument("--modes", default=",".join(MODES))
    parser.add_argument("--preset", default="seed2013", choices=presets.PRESETS)
    parser.add_argument("--n-substeps", type=int, default=5)
    parser.add_argument("--record-stride", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--json", help="write all rows and metadata to this JSON file")
    parser.add_argument("--velocity-sweep", action="store_true", help="also run a velocity sweep")
    parser.add_argument("--sweep-velocities", default="0.05:0.6:16")
    parser.add_argument("--sweep-seeds", type=int, default=4)
    parser.add_argument("--sweep-duration", type=float, default=30.0)
    parser.add_argument("--sweep-transient", type=float, default=10.0)
    parser.add_argument("--out", default="results/_scratch/mjx_sweep")
    args = parser.parse_args(argv)
    modes = tuple(m for m in args.modes.split(",") if m)
    if any(m not in MODES for m in modes):
        raise SystemExit(f"error: --modes must be a subset of {MODES}")
    meta = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "device": str(jax.devices()[0].device_kind),
        "backend": jax.default_backend(),
        "n_devices": jax.device_count(),
        **_versions(),
    }
    print(json.dumps(meta), flush=True)
    rows = []
    result = {"meta": meta, "rows": rows}
    for batch in (int(b) for b in args.batches.split(",") if b.strip()):
        rows += measure(
            batch,
            args.duration,
            modes,
            args.preset,
            args.n_substeps,
            args.record_stride,
            args.repeats,
        )
        if args.json:  # after every batch size, so a run cut short keeps what it measured
            Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print("\nmode   batch   physics steps/s   config·s/s   ratio   compile s   program MB")
    for r in rows:
        print(
            f"{r['mode']:6s} {r['batch']:6d} {r['physics_steps_per_s']:16,.0f} "
            f"{r['config_seconds_per_s']:11,.1f} {r.get('ratio_to_bare', float('nan')):7.3f} "
            f"{r['compile_s']:10.1f} {r['program_mb']!s:>11s}"
        )
    if args.velocity_sweep:
        result["velocity_sweep"] = velocity_sweep(
            Path(args.out),
            args.sweep_velocities,
            args.sweep_seeds,
            args.sweep_duration,
            args.sweep_transient,
            args.preset,
            chunk=10**6,
        )
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
