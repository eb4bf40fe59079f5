"""Throughput measurements (DESIGN §9): kinematic closed loop in env-steps/s; MJX closed loop
against bare ``mjx.step`` on the same model and batch, in physics steps/s.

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


def kinematic_inputs(batch: int, duration: float, preset: str, record_stride: int = 10):
    """``(params, cfg, keys)`` of :func:`kinematic_throughput`: ``batch`` configurations of
    ``preset`` at velocities spread over 0.05–0.6 m/s, recording every ``record_stride`` steps;
    time ``rollout_batch(params, cfg, keys)``."""
    if batch < 1:
        raise ValueError(f"batch must be ≥ 1, got {batch}")
    cfg = Config(duration=duration, record_stride=record_stride)
    params = batch_params(presets.get_preset(preset), batch)
    params = params.replace(velocity=jnp.linspace(0.05, 0.6, batch, dtype=jnp.float32))
    return params, cfg, jax.random.split(jax.random.key(0), batch)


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
        dict with ``device, backend, n_devices`` (devices the batch ran on: > 1 where it was
        sharded over CPU host devices, ``rollout.host_sharded``), ``batch, n_steps, compile_s,
        wall_s, env_steps_per_s, config_seconds_per_s, peak_host_mb, peak_device_mb``.
    """
    params, cfg, keys = kinematic_inputs(batch, duration, preset, record_stride)
    start = time.perf_counter()
    out = jax.block_until_ready(rollout_batch(params, cfg, keys))
    compile_s = time.perf_counter() - start
    n_devices = len(out.x.sharding.device_set)  # > 1: sharded over CPU host devices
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
        "n_devices": n_devices,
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
    line = (
        f"{r['body']:9s} {r['device']:>12s} batch {r['batch']:6d}: {r['env_steps_per_s']:12,.0f} "
        f"env-steps/s, {r['config_seconds_per_s']:10,.1f} config·s/s, compile {r['compile_s']:.1f} s"
    )
    if r.get("n_devices", 1) > 1:
        line += f", {r['n_devices']} CPU devices"
    if r["body"] == "mjx":
        line += (
            f", {r['physics_steps_per_s']:,.0f} physics steps/s vs bare mjx.step "
            f"{r['bare_physics_steps_per_s']:,.0f} (ratio {r['ratio']:.3f})"
        )
    return line + f", host peak {r['peak_host_mb']:.0f} MB"


def timed(fn, args, repeats: int):
    """Compile ``fn`` for ``args`` and time it.

    Returns:
        (compiled program, compile s, best wall s over ``repeats`` calls).
    """
    start = time.perf_counter()
    compiled = fn.lower(*args).compile()
    compile_s = time.perf_counter() - start
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        best = min(best, time.perf_counter() - start)
    return compiled, compile_s, best


def mjx_programs(cfg: Config, batch: int, preset: str) -> dict:
    """Jitted ``bare`` (``vmap(mjx.step)`` scanned, servos holding) and ``closed`` (controller +
    MJX body) programs with their arguments, on the same model, batch and start states.

    Returns:
        dict ``{"bare": (fn, args), "closed": (fn, args), "params": …, "states": …}``.
    """
    from walknet_jax.bodies import mjx_body

    params = batch_params(presets.get_preset(preset), batch)
    params = params.replace(velocity=jnp.linspace(0.05, 0.6, batch, dtype=jnp.float32))
    keys = jax.random.split(jax.random.key(0), batch)
    states = jax.jit(jax.vmap(lambda p: mjx_body.init(p, cfg, None)))(params)
    model = mjx_body.model_info(cfg).model
    n_physics = cfg.n_steps * cfg.n_substeps

    def bare(data):
        step = jax.vmap(lambda d: mjx_body.mjx.step(model, d))
        return jax.lax.scan(lambda d, _: (step(d), None), data, None, length=n_physics)[0].qpos

    closed = jax.jit(lambda p, k: rollout_batch(p, cfg, k))
    return {
        "bare": (jax.jit(bare), (states.data,)),
        "closed": (closed, (params, keys)),
        "params": params,
        "states": states,
    }


def mjx_throughput(
    batch: int,
    duration: float = 1.0,
    preset: str = presets.DEFAULT_PRESET,
    repeats: int = 2,
    n_substeps: int = 5,
    record_stride: int = 10,
) -> dict:
    """Closed loop (controller + MJX body) and bare ``mjx.step`` on the same model and batch.

    ``bare`` scans ``vmap(mjx.step)`` over the same number of physics steps from the same start
    states (servos holding). One physics step = one ``mjx.step`` of one hexapod.

    Returns:
        dict with ``device, batch, physics_steps_per_s, bare_physics_steps_per_s, ratio,
        env_steps_per_s, compile_s, bare_compile_s, peak_device_mb``.
    """
    if batch < 1:
        raise ValueError(f"batch must be ≥ 1, got {batch}")
    cfg = Config(body="mjx", duration=duration, n_substeps=n_substeps, record_stride=record_stride)
    programs = mjx_programs(cfg, batch, preset)
    n_physics = cfg.n_steps * cfg.n_substeps
    _, bare_compile, bare_wall = timed(*programs["bare"], repeats)
    _, closed_compile, closed_wall = timed(*programs["closed"], repeats)
    physics = batch * n_physics
    return {
        "body": "mjx",
        "device": str(jax.devices()[0].device_kind),
        "backend": jax.default_backend(),
        "batch": batch,
        "n_steps": cfg.n_steps,
        "n_substeps": n_substeps,
        "compile_s": round(closed_compile, 2),
        "bare_compile_s": round(bare_compile, 2),
        "wall_s": round(closed_wall, 4),
        "physics_steps_per_s": physics / closed_wall,
        "bare_physics_steps_per_s": physics / bare_wall,
        "ratio": bare_wall / closed_wall,
        "env_steps_per_s": batch * cfg.n_steps / closed_wall,
        "config_seconds_per_s": batch * duration / closed_wall,
        "peak_host_mb": round(_peak_host_memory_mb(), 1),
        "peak_device_mb": _device_memory_mb(),
    }


def plot_throughput(results: list[dict], path) -> None:
    """Throughput vs batch (log–log), closed loop and, for MJX, bare ``mjx.step``."""
    from walknet_jax.analysis import plots

    fig, ax = plots._axes(None, (5.5, 3.8))
    for body in sorted({r["body"] for r in results}):
        rows = sorted((r for r in results if r["body"] == body), key=lambda r: r["batch"])
        batch = [r["batch"] for r in rows]
        key = "physics_steps_per_s" if body == "mjx" else "env_steps_per_s"
        ax.plot(batch, [r[key] for r in rows], "o-", label=f"{body} closed loop")
        if body == "mjx":
            ax.plot(
                batch, [r["bare_physics_steps_per_s"] for r in rows], "s--", label="bare mjx.step"
            )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("batch (configurations)")
    ax.set_ylabel("steps per second (physics or env steps/s)")
    ax.legend(fontsize=8)
    ax.set_title(f"walknet_jax throughput, {results[0]['device']}")
    plots._save(fig, path)
