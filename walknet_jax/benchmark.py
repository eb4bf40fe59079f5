"""Throughput measurements (DESIGN §9): kinematic closed loop in env-steps/s.

Benchmarks are scripts, not timed tests: ``walknet bench`` and ``sweeps/benchmark_kinematic.py``
call these functions and print device, batch, compile time, throughput and memory.
"""

from __future__ import annotations

import resource
import time

import jax
import jax.numpy as jnp

from walknet_jax import presets
from walknet_jax.rollout import batch_params, rollout_batch
from walknet_jax.types import Config


def _peak_host_memory_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _device_memory_mb() -> float | None:
    stats = jax.devices()[0].memory_stats() or {}
    peak = stats.get("peak_bytes_in_use")
    return None if peak is None else peak / 2**20


def kinematic_throughput(
    batch: int,
    duration: float = 2.0,
    preset: str = presets.DEFAULT_PRESET,
    repeats: int = 2,
    record_stride: int = 10,
) -> dict:
    """Closed-loop controller + kinematic body: env-steps/s at one batch size.

    One env-step = one control step (10 ms) of one hexapod. Compilation is timed separately
    (first call); throughput is the best of ``repeats`` further calls.

    Returns:
        dict with ``device, batch, n_steps, compile_s, wall_s, env_steps_per_s,
        config_seconds_per_s, peak_host_mb, peak_device_mb``.
    """
    if batch < 1:
        raise ValueError(f"batch must be ≥ 1, got {batch}")
    cfg = Config(duration=duration, record_stride=record_stride)
    params = batch_params(presets.get_preset(preset), batch)
    params = params.replace(velocity=jnp.linspace(0.05, 0.6, batch, dtype=jnp.float32))
    keys = jax.random.split(jax.random.key(0), batch)
    start = time.perf_counter()
    jax.block_until_ready(rollout_batch(params, cfg, keys))
    compile_s = time.perf_counter() - start
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(rollout_batch(params, cfg, keys))
        best = min(best, time.perf_counter() - start)
    steps = batch * cfg.n_steps
    return {
        "body": "kinematic",
        "device": str(jax.devices()[0].device_kind),
        "backend": jax.default_backend(),
        "batch": batch,
        "n_steps": cfg.n_steps,
        "compile_s": round(compile_s - best, 3),
        "wall_s": round(best, 4),
        "env_steps_per_s": steps / best,
        "config_seconds_per_s": batch * duration / best,
        "peak_host_mb": round(_peak_host_memory_mb(), 1),
        "peak_device_mb": _device_memory_mb(),
    }


def format_result(r: dict) -> str:
    """One human-readable line of a benchmark result."""
    return (
        f"{r['body']:9s} {r['device']:>12s} batch {r['batch']:6d}: {r['env_steps_per_s']:12,.0f} "
        f"env-steps/s, {r['config_seconds_per_s']:10,.1f} config·s/s, compile {r['compile_s']:.1f} s, "
        f"host peak {r['peak_host_mb']:.0f} MB"
    )
