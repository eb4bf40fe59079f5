"""Sweeps: many hexapods at once, in memory or chunked into a zarr store (DESIGN §8–9).

The package itself is the in-memory sweep of ``batch``: ``walknet_jax.sweep(params, cfg,
velocities, ...)`` calls :func:`sweep`, and ``sweep.grid``, ``sweep.run_batched``,
``sweep.summarize`` … are the functions of ``batch`` (re-exported here). Sweeps too large
for memory, resumable, over several processes, are ``engine.run_spec`` of a ``spec.SweepSpec``
(``walknet sweep velocity / amputation / spec``).

Modules:

- ``batch`` — velocity × amputation × start-posture grids, run in compiled chunks, summarised;
- ``spec`` — ``SweepSpec``: which configurations a sweep runs, validated before compiling;
- ``engine`` — a spec run in chunks of compiled, sharded programs into ``dataset.zarr``;
- ``store`` — ``dataset.zarr`` itself: its template, resuming it, reading it back;
- ``program`` — the compiled programs of one chunk: rollouts, on-device gait summaries;
- ``records`` — which runs keep their full records (``none``, ``all``, ``every K`` …);
- ``writer`` — the background writer of chunks and their done flags;
- ``processes`` — one sweep over several processes and hosts (``jax.distributed``);
- ``join`` — joining those processes, with one-line errors;
- ``launch`` — ``--processes N``: N local processes of one sweep;
- ``lease`` — one live sweep per output directory (a lease file with a heartbeat);
- ``benchmark`` — closed-loop throughput of both bodies (``walknet bench``, DESIGN §9).
"""

import walknet_jax
from walknet_jax.sweep.batch import (
    MAX_SPEED,
    default_transient,
    grid,
    parse_values,
    run_batched,
    start_phases,
    summarize,
    summarize_record,
    sweep,
    validate_velocities,
)

__all__ = [
    "MAX_SPEED",
    "default_transient",
    "grid",
    "parse_values",
    "run_batched",
    "start_phases",
    "summarize",
    "summarize_record",
    "sweep",
    "validate_velocities",
]

walknet_jax.callable_module(__name__)  # walknet_jax.sweep(...) calls sweep()
