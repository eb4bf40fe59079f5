"""Several XLA host devices on a CPU, and the batch sharding over local devices.

XLA's CPU backend gives a process one device by default. A batched rollout is hundreds of
small fusions per control step (minor axes of 3–6); one device runs most of them on one
thread. With the CPU split into several host devices and the batch axis sharded over them
(``rollout.host_sharded``), every device runs its slice of the same program on its own
thread: on the 2-core development machine the kinematic batch rollout at 4,096 runs about
1.5–2× faster (``results/benchmarks.md``). On a GPU the CPU device count changes nothing (the
GPUs stay the default devices; ``host_sharded`` shards over CPU devices only).

The device count must be fixed before JAX starts its backends, so the entry points call
``request_cpu_devices`` first: the ``walknet`` console script (``--cpu-devices N`` or
``WALKNET_CPU_DEVICES``) and ``sweeps/benchmark_kinematic.py``. A library import asks for
nothing. Where the user already chose (``--xla_force_host_platform_device_count`` in
``XLA_FLAGS`` or ``JAX_NUM_CPU_DEVICES``), that choice stands.
"""

from __future__ import annotations

import os

import jax
from jax.sharding import NamedSharding
from jax.sharding import PartitionSpec as P

#: Environment variable with the number of CPU devices the entry points ask for.
ENV = "WALKNET_CPU_DEVICES"


def default_cpu_devices() -> int:
    """CPU devices asked for by default: one per core, ``os.cpu_count()`` (on 2 cores, 2 and 4
    devices ran equally fast, 8 slower; ``results/benchmarks.md``)."""
    return os.cpu_count() or 1


def request_cpu_devices(n: int | None = None) -> int | None:
    """Ask JAX for ``n`` CPU devices (default ``$WALKNET_CPU_DEVICES`` or
    ``default_cpu_devices()``) via ``jax_num_cpu_devices``; call before any JAX computation.

    Does nothing, and returns ``None``, where the user already set the count
    (``--xla_force_host_platform_device_count`` in ``XLA_FLAGS``, ``JAX_NUM_CPU_DEVICES``) or
    where JAX's backends are already running (e.g. ``cli.main`` called inside a test process:
    the count is then left as it is). Does not touch ``XLA_FLAGS``, so child processes do not
    inherit the setting.

    Returns:
        the count asked for, or ``None``.
    """
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return None
    if os.environ.get("JAX_NUM_CPU_DEVICES") or jax.config.jax_num_cpu_devices >= 0:
        return None
    if n is None:
        n = int(os.environ.get(ENV) or default_cpu_devices())
    if n < 1:
        raise ValueError(f"the CPU device count must be ≥ 1, got {n}")
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except RuntimeError:  # backends already initialised
        return None
    return n


def mesh_sharding(devices) -> tuple[NamedSharding, NamedSharding]:
    """(batch-axis sharding, replicated sharding) over a 1-D mesh of ``devices``."""
    auto = (jax.sharding.AxisType.Auto,)  # sharding propagated by XLA (the controller is unaware)
    mesh = jax.make_mesh((len(devices),), ("batch",), axis_types=auto, devices=devices)
    return NamedSharding(mesh, P("batch")), NamedSharding(mesh, P())
