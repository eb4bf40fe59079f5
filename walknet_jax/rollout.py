"""Closed-loop rollout of controller + body: the jit / scan / vmap boundary (DESIGN §3).

``simulate`` is the pure, unjitted scan (compose transforms with it freely); ``rollout`` jits it
for one hexapod and ``rollout_batch`` jits its ``vmap`` over a leading batch axis of Params and
keys. What is recorded every ``cfg.record_stride`` control steps is a ``Record``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp

from walknet_jax import controller, specialize
from walknet_jax.bodies import get_body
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
        carry: optional (controller state, body state) to continue from.
        perturb: optional ``Perturbation`` applied at every control step (scenarios).

    Returns:
        (final carry, Record with ``n_steps // record_stride`` samples).
    """
    body = get_body(cfg.body)
    if carry is None:
        carry = initial_state(params, cfg, key)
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


def rollout(params: Params, cfg: Config, key: jax.Array) -> Record:
    """Jitted rollout of one hexapod; returns its Record.

    ``cfg`` is first specialised to concrete ``params`` (``specialize.py``: only the real
    coordination edges, rule 6 and the swing reflexes compiled out where their gains are 0).
    """
    return _rollout(params, specialize.specialize(params, cfg), key)


def rollout_batch(params: Params, cfg: Config, keys: jax.Array) -> Record:
    """Jitted, vmapped rollout over the leading axis of ``params`` leaves and ``keys``.

    Every leaf of ``params`` must carry the batch axis (use ``sweep.broadcast_params``).
    ``cfg`` is first specialised to concrete ``params`` over the whole batch (as ``rollout``).
    """
    return _rollout_batch(params, specialize.specialize(params, cfg), keys)


def batch_params(params: Params, n: int) -> Params:
    """Broadcast every leaf of ``params`` to a leading batch axis of size ``n``."""
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), params)
