"""In-memory sweeps: batched Params over velocity × start posture × amputation (jit boundary).

A sweep flattens its axes into one ``run`` axis. Each run's start posture comes from its own key,
``fold_in(key(seed), global_index)``, so a run's result never depends on chunking or batch size.
Runs are executed in chunks of one compiled, vmapped rollout (the last chunk padded), with a
progress bar. The chunked / sharded / resumable engine with zarr regions and on-device gait
summaries is ``sweep.engine`` (what ``walknet sweep velocity / amputation / spec`` use); this
module keeps whole Records in memory (tests, notebooks, scripts that need every field).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from walknet_jax import legs, presets
from walknet_jax.analysis import gait
from walknet_jax.rollout import Record, rollout_batch
from walknet_jax.types import Config, Params

MAX_SPEED = 2.0  # m/s: far beyond any Hector-scale gait; larger commands are input errors


def parse_values(spec: str) -> np.ndarray:
    """``'0.05:0.6:16'`` (start:stop:count, inclusive) or ``'0.1,0.2'`` → float array.

    Raises:
        ValueError: with the accepted forms, for malformed or empty specs.
    """
    spec = spec.strip()
    try:
        if ":" in spec:
            start, stop, count = spec.split(":")
            values = np.linspace(float(start), float(stop), int(count))
        else:
            values = np.array([float(v) for v in spec.split(",") if v.strip()])
    except ValueError:
        raise ValueError(
            f"cannot parse {spec!r}: use start:stop:count (e.g. 0.05:0.6:16) or a list a,b,c"
        ) from None
    if values.size == 0:
        raise ValueError(f"{spec!r} gives no values")
    return values


def validate_velocities(velocities: np.ndarray) -> None:
    """Raise ValueError for NaN or out-of-range (|v| > MAX_SPEED m/s) velocities."""
    v = np.asarray(velocities, dtype=float)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"velocity must be finite, got {v.tolist()}")
    if np.any(np.abs(v) > MAX_SPEED):
        raise ValueError(f"velocity must lie in [-{MAX_SPEED}, {MAX_SPEED}] m/s, got {v.tolist()}")


def start_phases(seed: int, run_indices: np.ndarray) -> jnp.ndarray:
    """(n, 6) random start postures (position along the stance, 0 = AEP .. 1 = PEP) per run."""
    base = jax.random.key(seed)
    keys = jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.asarray(run_indices, jnp.uint32))
    return jax.vmap(lambda k: jax.random.uniform(k, (6,)))(keys)


def grid(params: Params, velocities, n_seeds: int, masks=None, seed: int = 0):
    """Batched Params for velocity × mask × start posture, and the run table.

    Args:
        params: base parameters (one hexapod).
        velocities: (n_v,) commanded velocities, m/s.
        n_seeds: start postures per (velocity, mask).
        masks: optional list of (6,) presence masks (default: intact only).
        seed: base seed of the start postures.

    Returns:
        (batched params with leading run axis, DataFrame with run, velocity, seed, amputated).
    """
    velocities = np.asarray(velocities, dtype=float)
    validate_velocities(velocities)
    if n_seeds < 1:
        raise ValueError(f"seeds must be ≥ 1, got {n_seeds}")
    masks = [np.ones(6)] if masks is None else [np.asarray(m, float) for m in masks]
    for m in masks:
        if m.shape != (6,) or m.sum() < 1:
            raise ValueError(f"a mask must have shape (6,) with at least one leg, got {m}")
    rows = [(v, s, m) for v in velocities for m in masks for s in range(n_seeds)]
    n = len(rows)
    table = pd.DataFrame(
        {
            "run": np.arange(n),
            "velocity": [r[0] for r in rows],
            "seed": [seed * 100000 + r[1] for r in rows],
            "amputated": [legs.mask_name(r[2]) for r in rows],
        }
    )
    batched = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), params)
    batched = batched.replace(
        velocity=jnp.asarray([r[0] for r in rows], jnp.float32),
        leg_mask=jnp.asarray(np.stack([r[2] for r in rows]), jnp.float32),
        start_phase=start_phases(seed, np.arange(n)),
    )
    return batched, table


def run_batched(
    batched: Params, cfg: Config, chunk_size: int = 256, progress: bool = True, seed: int = 0
) -> Record:
    """Run every configuration of ``batched`` in chunks of one compiled program.

    Returns:
        Record with a leading run axis (numpy arrays).
    """
    n = int(np.shape(batched.velocity)[0])
    chunk = max(1, min(chunk_size, n))
    n_chunks = math.ceil(n / chunk)
    base = jax.random.key(seed)
    outputs = []
    bar = tqdm(total=n, unit="run", desc="walknet", disable=not progress)
    for c in range(n_chunks):
        idx = np.arange(c * chunk, (c + 1) * chunk)
        real = idx < n
        idx_clipped = np.minimum(idx, n - 1)  # pad the last chunk by repeating its last run
        part = jax.tree_util.tree_map(lambda x, ix=idx_clipped: x[ix], batched)
        keys = jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.asarray(idx_clipped, jnp.uint32))
        rec = jax.device_get(rollout_batch(part, cfg, keys))
        outputs.append(jax.tree_util.tree_map(lambda x, keep=real: np.asarray(x)[keep], rec))
        bar.update(int(real.sum()))
    bar.close()
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis=0), *outputs)


def default_transient(duration: float) -> float:
    """Seconds discarded before statistics where none is given: min(10 s, duration / 3) s."""
    return min(gait.DEFAULT_TRANSIENT, duration / 3.0)


def summarize(
    record: Record, cfg: Config, *, leg_mask=None, transient: float | None = None
) -> dict:
    """Gait statistics of one run's Record (``walknet_jax.summarize``): :func:`gait.summarize`
    of its swing record, body x, stability margin and fall / divergence flags.

    Args:
        record: Record of one hexapod (``rollout.rollout``): ``swinging`` (T, 6).
        cfg: the Config it ran with (sample interval ``ctrl_dt · record_stride`` s).
        leg_mask: (6,) presence mask (default: all six legs).
        transient: seconds discarded before statistics (default :func:`default_transient`).

    Returns:
        dict of the summary columns (``period_s``, ``gait_class``, ``speed_mps``, …; see
        :func:`gait.summarize`), NaN where a statistic is undefined.

    Raises:
        ValueError: for a Record with a batch axis (use :func:`summarize_record`).
    """
    record = jax.device_get(record)
    if np.ndim(record.swinging) != 2:
        raise ValueError(
            f"record.swinging must have shape (T, 6) (one run), got {np.shape(record.swinging)}; "
            "summarize a batch with sweep.summarize_record"
        )
    return gait.summarize(
        record.swinging,
        cfg.ctrl_dt * cfg.record_stride,
        leg_mask=leg_mask,
        body_x=record.x,
        stability_margin=record.stability_margin,
        fell=record.fell,
        diverged=bool(np.asarray(record.diverged).any()),
        transient=default_transient(cfg.duration) if transient is None else transient,
    )


def summarize_record(
    record: Record, cfg: Config, table: pd.DataFrame, preset: str, transient: float = 10.0
) -> pd.DataFrame:
    """Per-run summary table with the DESIGN §6.1 columns (one row per run)."""
    rows = []
    for i in range(len(table)):
        run = jax.tree_util.tree_map(lambda x, i=i: x[i], record)
        mask = legs.parse_mask(table["amputated"].iloc[i])
        rows.append(summarize(run, cfg, leg_mask=mask, transient=transient))
    summary = pd.DataFrame(rows)
    out = table.copy()
    out.insert(1, "preset", preset)
    return pd.concat([out.reset_index(drop=True), summary.reset_index(drop=True)], axis=1)


def sweep(
    params: Params | str,
    cfg: Config,
    velocities,
    *,
    seeds: int = 1,
    masks=None,
    seed: int = 0,
    transient: float | None = None,
    chunk_size: int = 256,
    progress: bool = True,
) -> tuple[pd.DataFrame, Record]:
    """Velocity × amputation × start-posture sweep in memory (``walknet_jax.sweep``).

    :func:`grid`, :func:`run_batched` and :func:`summarize_record` in one call; for sweeps too
    large for memory, resumable on disk, use ``sweep.engine.run_spec``.

    Args:
        params: base parameters of one hexapod, or a preset name (``presets.PRESETS``).
        cfg: static configuration (body, duration, record stride).
        velocities: (n_v,) commanded velocities, m/s.
        seeds: start postures per (velocity, mask).
        masks: optional list of (6,) presence masks (default: intact only).
        seed: base seed of the start postures and of the rollout keys.
        transient: seconds discarded before statistics (default :func:`default_transient`).
        chunk_size: runs per compiled batch.
        progress: show a progress bar.

    Returns:
        (summary DataFrame, one row per run: ``run, preset, velocity, seed, amputated`` and the
        :func:`gait.summarize` columns; Record with a leading run axis, numpy arrays).
    """
    preset = ""
    if isinstance(params, str):
        preset, params = params, presets.get_preset(params)
    batched, table = grid(params, velocities, seeds, masks, seed=seed)
    record = run_batched(batched, cfg, chunk_size, progress, seed)
    transient = default_transient(cfg.duration) if transient is None else transient
    return summarize_record(record, cfg, table, preset, transient), record
