"""Closed-loop rollout of controller + body: the jit / scan / vmap boundary (DESIGN §3).

``simulate`` is the pure, unjitted scan (compose transforms with it freely); ``rollout`` jits it
for one hexapod and ``rollout_batch`` jits its ``vmap`` over a leading batch axis of Params and
keys. What is recorded every ``cfg.record_stride`` control steps is a ``Record``.

On a CPU with several XLA host devices (``walknet`` and the benchmark scripts ask for them, see
``host_devices.py``), ``rollout_batch`` shards the batch axis over them (``host_sharded``): each
device runs its slice of the same program on its own thread; each configuration's Record is
the one it gets on one device at the per-device batch size.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp

from walknet_jax import controller, host_devices
from walknet_jax.bodies import get_body
from walknet_jax.controller import specialize
from walknet_jax.struct import PyTreeNode
from walknet_jax.types import Config, ControllerState, Params


class Record(PyTreeNode):
    """What a rollout records, T = n_steps // record_stride samples (leading batch axes in sweeps).

    Attributes:
        time: (T,) s.
        swinging: (T, 6) 1 while the leg is in its swing state.
        contact: (T, 6) ground contact 0..1.
        foot_x: (T, 6) foot x, body frame, m.
        foot_z: (T, 6) foot z, body frame, m.
        load: (T, 6) analog load, N.
        pep_threshold: (T, 6) shifted PEP threshold x, m.
        x, y, yaw: (T,) body pose in the world, m and rad.
        stability_margin: (T,) static stability margin, m (< 0: unstable).
        fell: (T,) 1 once a fall has been flagged.
        diverged: (T,) 1 once the state became non-finite.
    """

    time: jax.Array
    swinging: jax.Array
    contact: jax.Array
    foot_x: jax.Array
    foot_z: jax.Array
    load: jax.Array
    pep_threshold: jax.Array
    x: jax.Array
    y: jax.Array
    yaw: jax.Array
    stability_margin: jax.Array
    fell: jax.Array
    diverged: jax.Array


#: A perturbation: ``perturb(params, cfg, sensors, ctrl_state, body_state, commands) ->
#: (body_state, commands)``, applied every control step after the controller and before the
#: body advances (scenarios use it to push feet, hold a swing, or change the terrain the body
#: sees; ``sensors.time`` tells when). A static Python callable: it is traced into the scan.
Perturbation = Callable[..., tuple]


def closed_loop_step(params: Params, cfg: Config, body, carry, perturb=None, prepared=None):
    """One control step of controller + body: ``carry = (controller state, body state)``.

    ``prepared``: optional ``controller.prepare(params, cfg)``, computed once per rollout.
    """
    ctrl_state, body_state = carry
    sensors = body.sense(params, cfg, body_state)
    ctrl_state, commands = controller.walknet_step(params, cfg, ctrl_state, sensors, prepared)
    if perturb is not None:
        body_state, commands = perturb(params, cfg, sensors, ctrl_state, body_state, commands)
    body_state = body.advance(params, cfg, body_state, commands)
    return ctrl_state, body_state


def sample(params: Params, cfg: Config, body, carry) -> Record:
    """The ``Record`` sample of one control step's ``carry``."""
    ctrl_state, body_state = carry
    sensors = body.sense(params, cfg, body_state)
    diag = body.diagnostics(params, cfg, body_state)
    return Record(
        time=sensors.time,
        swinging=ctrl_state.swinging,
        contact=sensors.contact,
        foot_x=sensors.foot_positions[:, 0],
        foot_z=sensors.foot_positions[:, 2],
        load=sensors.load,
        pep_threshold=controller.pep_threshold_of(params, ctrl_state),
        x=diag["x"],
        y=diag["y"],
        yaw=diag["yaw"],
        stability_margin=diag["stability_margin"],
        fell=diag["fell"],
        diverged=diag["diverged"],
    )


def initial_state(params: Params, cfg: Config, key: jax.Array):
    """(controller state, body state) at t = 0."""
    body = get_body(cfg.body)
    noise_key = None
    if key is not None:  # the jitter's own stream (raw uint32 key data in the scan carry)
        noise_key = jax.random.fold_in(key, 1)
        if jnp.issubdtype(noise_key.dtype, jax.dtypes.prng_key):
            noise_key = jax.random.key_data(noise_key)
    return controller.init_controller(params, cfg, noise_key), body.init(params, cfg, key)


def simulate(
    params: Params,
    cfg: Config,
    key: jax.Array,
    carry: tuple | None = None,
    perturb: Perturbation | None = None,
) -> tuple[tuple[ControllerState, object], Record]:
    """Run ``cfg.n_steps`` control steps from ``carry`` (default: the initial state).

    Args:
        params: one hexapod's parameters.
        cfg: static configuration (``n_steps``, ``record_stride``, body).
        key: PRNG key (used by bodies that randomise their start).
        carry: optional (controller state, body state) to continue from (its controller timers
            are taken as whole control steps, ``controller.as_step_counts``).
        perturb: optional ``Perturbation`` applied at every control step (scenarios).

    Returns:
        (final carry, Record with ``n_steps // record_stride`` samples).
    """
    body = get_body(cfg.body)
    if carry is None:
        carry = initial_state(params, cfg, key)
    else:
        carry = (controller.as_step_counts(carry[0]), *carry[1:])
    n_records = cfg.n_steps // cfg.record_stride
    prepared = controller.prepare(params, cfg)  # loop-invariant, outside the time scan

    def inner(c, _):
        return closed_loop_step(params, cfg, body, c, perturb, prepared), None

    def outer(c, _):
        c, _ = jax.lax.scan(inner, c, None, length=cfg.record_stride)
        return c, sample(params, cfg, body, c)

    return jax.lax.scan(outer, carry, None, length=n_records)


@functools.partial(jax.jit, static_argnames=("cfg",))
def _rollout(params: Params, cfg: Config, key: jax.Array) -> Record:
    return simulate(params, cfg, key)[1]


@functools.partial(jax.jit, static_argnames=("cfg",))
def _rollout_batch(params: Params, cfg: Config, keys: jax.Array) -> Record:
    return jax.vmap(lambda p, k: simulate(p, cfg, k)[1])(params, keys)


def rollout(params: Params, cfg: Config, key: jax.Array | int = 0) -> Record:
    """Jitted rollout of one hexapod; returns its Record (``walknet_jax.simulate``).

    ``cfg`` is first specialised to concrete ``params`` (``specialize.py``: only the real
    coordination edges, rule 6 and the swing reflexes compiled out where their gains are 0).

    Args:
        params: one hexapod's parameters (no batch axis; batches go to ``rollout_batch``).
        cfg: static configuration (body, duration, record stride).
        key: PRNG key, or an int seed of one (``jax.random.key(key)``).

    Returns:
        Record with ``cfg.n_steps // cfg.record_stride`` samples.
    """
    if isinstance(key, int):
        key = jax.random.key(key)
    return _rollout(params, specialize.specialize(params, cfg), key)


def rollout_batch(params: Params, cfg: Config, keys: jax.Array) -> Record:
    """Jitted, vmapped rollout over the leading axis of ``params`` leaves and ``keys``.

    Every leaf of ``params`` must carry the batch axis (use ``batch_params``).
    ``cfg`` is first specialised to concrete ``params`` over the whole batch (as ``rollout``).
    With several CPU devices the batch is sharded over them (``host_sharded``).
    """
    cfg = specialize.specialize(params, cfg)
    return host_sharded(_rollout_batch, params, cfg, keys)


#: Smallest batch per device that ``host_sharded`` shards: XLA compiles batches of 1–3 to
#: other vector code, whose results differ in the last bits (as on one device: a batch of 2
#: vs 8), and such small batches gain nothing from more devices.
MIN_PER_DEVICE = 4


def host_sharded(fn, params: Params, cfg: Config, keys: jax.Array):
    """``fn(params, cfg, keys)`` with the batch axis sharded over the local CPU devices.

    Applies only where there are several local devices, all CPUs (``jax_num_cpu_devices`` or
    ``--xla_force_host_platform_device_count``), the inputs are concrete and not yet placed on
    several devices, and the batch has at least ``MIN_PER_DEVICE`` configurations per device.
    A batch that is no multiple of the device count is padded by repeating its last
    configuration, and the padding is cut off the result. Anything else (one device, GPUs,
    traced or already sharded inputs) calls ``fn`` unchanged.

    Each configuration's computation is the same on any device, so the Record is the one
    device's at the per-device batch size, bit for bit (``tests/test_host_devices.py``). Like
    any change of batch size, that may move the last bits of the analog fields: XLA compiles
    some batch sizes to other vector code. At 4,096 × 1 s (``tuned``) 2 and 4 devices give the
    rows of one device at 1,024 or 2,048, while one device at 4,096 and 8 devices differ from
    those by ≤ 1.1e-5 N in ``load`` and ≤ 3e-8 m in ``pep_threshold``, every other field
    identical.
    """
    devices = jax.local_devices()
    leaves = jax.tree_util.tree_leaves((params, keys))
    batch = keys.shape[0] if keys is not None else jnp.shape(leaves[0])[0]
    if (
        len(devices) < 2
        or batch < MIN_PER_DEVICE * len(devices)
        or any(d.platform != "cpu" for d in devices)
        or any(isinstance(x, jax.core.Tracer) for x in leaves)
        or any(isinstance(x, jax.Array) and len(x.sharding.device_set) > 1 for x in leaves)
    ):
        return fn(params, cfg, keys)
    pad = -batch % len(devices)
    sharding, _ = host_devices.mesh_sharding(devices)

    def place(x):
        if pad:
            x = jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)])
        return jax.device_put(x, sharding)

    out = fn(jax.tree_util.tree_map(place, params), cfg, None if keys is None else place(keys))
    return jax.tree_util.tree_map(lambda x: x[:batch], out) if pad else out


def batch_params(params: Params, n: int) -> Params:
    """Broadcast every leaf of ``params`` to a leading batch axis of size ``n``."""
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), params)
