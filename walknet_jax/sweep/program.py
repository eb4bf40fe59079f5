"""The compiled programs of one sweep chunk: rollouts, on-device gait summaries, chosen records.

DESIGN §8–9. A chunk of B runs goes through two jitted programs on the device, compiled once
per sweep and at the same time (:func:`compile_chunk`). :func:`simulate_chunk`: each run's
closed loop (``rollout.closed_loop_step``) samples only what the analysis and the store need —
the swing states, body x and stability margin every ``record_stride`` control steps, and the
pose (``foot_x, x, y, yaw``) every ``pose_stride`` of those samples. :func:`analyse_chunk`:
``gait_device.summarize`` (vmapped) turns every run into its DESIGN §6.1 summary row, and the
records of the runs that keep them are picked. The samples stay on the device between the
two; only the rows and, where chosen, the records of some runs (``records='subset'``: the
lanes ``record_lanes``) leave it: in summary mode no (B, T) array reaches the host.

The sweep's Config is specialised once for all its runs (:func:`sweep_config`: the union of
``specialize.specialize`` over the runs' distinct controller Params), so every chunk runs the
same compiled programs (:func:`trace_count` counts their compilations).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import controller
from walknet_jax.bodies import get_body
from walknet_jax.controller import specialize
from walknet_jax.rollout import closed_loop_step, initial_state
from walknet_jax.types import Config

#: Record variables a sweep stores per run (dims after ``run``: ``time, leg`` or
#: ``pose_time[, leg]``).
RECORD_NAMES = ("swinging", "foot_x", "x", "y", "yaw")
#: Params subtrees that ``specialize.specialize`` reads: axes under them need the union.
SPECIALIZED = ("rules.", "motivation.", "rule6.", "swing_reflex.")
#: Distinct controller Params specialised per batch in :func:`sweep_config`.
SPECIALIZE_BLOCK = 4096
_TRACES = [0]
_COMPILED: dict = {}  # compile_chunk's executables, by layout and argument shapes / shardings


def trace_count() -> int:
    """How many times the chunk programs have been traced (= compiled) in this process."""
    return _TRACES[0]


@dataclasses.dataclass(frozen=True)
class Layout:
    """Static settings of the chunk program (hashable; another Layout compiles anew).

    Attributes:
        cfg: the sweep's specialised Config; pose_stride: record samples per pose sample.
        random_start: draw run i's start posture from its key.
        dt: record interval, s; transient: s discarded before statistics.
        records: ``'none'``, ``'all'`` (every lane), ``'subset'`` (the lanes
            ``record_lanes``) or ``'full'`` (every lane, also ``body_x``,
            ``stability_margin``, ``fell``, ``diverged``: ``sweep.engine.run_in_memory``).
        batch: the batch axis' ``NamedSharding`` over the devices.
    """

    cfg: Config
    pose_stride: int
    random_start: bool
    dt: float
    transient: float
    records: str
    batch: object


def sample_rollout(params, cfg: Config, key, pose_stride: int) -> dict:
    """One hexapod's closed loop, sampled for the sweep (T = ``n_steps // record_stride``).

    Returns:
        dict: ``swinging`` (T, 6) bool (NaN → stance), ``body_x`` (T,) m,
        ``stability_margin`` (T,) m, ``foot_x`` (T // pose_stride, 6) m, ``x, y`` and ``yaw``
        (T // pose_stride,) m and rad, ``fell`` and ``diverged`` () bool (at any sample).
    """
    body = get_body(cfg.body)
    prepared = controller.prepare(params, cfg)  # loop-invariant, outside the time scan

    def control(c, _):
        return closed_loop_step(params, cfg, body, c, None, prepared), None

    def record(state, _):
        carry, fell, diverged = state
        carry, _ = jax.lax.scan(control, carry, None, length=cfg.record_stride)
        d = body.diagnostics(params, cfg, carry[1])
        fell = fell | (jnp.asarray(d["fell"]) > 0.5)
        diverged = diverged | (jnp.asarray(d["diverged"]) > 0.5)
        out = {"swinging": carry[0].swinging > 0.5, "body_x": d["x"]}
        return (carry, fell, diverged), out | {"stability_margin": d["stability_margin"]}

    def pose_group(state, _):
        state, out = jax.lax.scan(record, state, None, length=pose_stride)
        d = body.diagnostics(params, cfg, state[0][1])
        feet = body.sense(params, cfg, state[0][1]).foot_positions
        return state, (out, {"foot_x": feet[:, 0], "x": d["x"], "y": d["y"], "yaw": d["yaw"]})

    n_pose, tail = divmod(cfg.n_steps // cfg.record_stride, pose_stride)
    state = (initial_state(params, cfg, key), jnp.zeros((), bool), jnp.zeros((), bool))
    state, (out, pose) = jax.lax.scan(pose_group, state, None, length=n_pose)
    out = jax.tree_util.tree_map(lambda a: a.reshape((-1,) + a.shape[2:]), out)
    if tail:  # record samples after the last full pose group
        state, rest = jax.lax.scan(record, state, None, length=tail)
        out = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), out, rest)
    return out | pose | {"fell": state[1], "diverged": state[2]}


def summaries(rec: dict, leg_mask, dt: float, transient: float) -> dict:
    """(B,) DESIGN §6.1 summary columns of a chunk (``gait_device.summarize``, vmapped), and
    ``events_overflow``: the run had more swing onsets than the event buffers hold (its
    event-derived columns are NaN; ``gait_device`` module doc).

    A diverged run's row is undefined: floats NaN, ``n_steps`` 0, gait classes
    ``'undefined'`` (``fell`` and ``diverged`` kept).
    """
    from walknet_jax.analysis import gait_device

    def one(sw, mask, body_x, margin, fell, diverged):
        return gait_device.summarize_flagged(
            sw,
            dt,
            leg_mask=mask,
            body_x=body_x,
            stability_margin=margin,
            fell=fell,
            diverged=diverged,
            transient=transient,
        )

    args = ("swinging", "body_x", "stability_margin", "fell", "diverged")
    sw, body_x, margin, fell, div = (rec[k] for k in args)
    rows = jax.vmap(one)(sw.astype(jnp.uint8), leg_mask, body_x, margin, fell, div)
    undefined = gait_device.GAIT_CLASSES.index("undefined")

    def undefined_if_diverged(name, v):
        if name in ("fell", "diverged", gait_device.OVERFLOW):
            return v
        if jnp.issubdtype(v.dtype, jnp.floating):
            return jnp.where(div, jnp.nan, v)
        fill = undefined if name.startswith("gait_class") else 0
        return jnp.where(div, jnp.asarray(fill, v.dtype), v)

    return {k: undefined_if_diverged(k, v) for k, v in rows.items()}


@functools.partial(jax.jit, static_argnames=("layout",))
def simulate_chunk(params, run_index, seed, *, layout: Layout) -> dict:
    """One chunk's closed loops: (B,) runs → their :func:`sample_rollout` samples.

    Args:
        params: batched Params (B leading); run_index: (B,) uint32 global run indices;
        seed: () uint32 base seed (run i's key is ``fold_in(key(seed), i)``).

    Returns:
        dict of :func:`sample_rollout` (B leading) and ``start_phase``, ``leg_mask`` (B, 6),
        all sharded as the batch (``layout.batch``).
    """
    _TRACES[0] += 1  # Python side effect: runs only while tracing
    base = jax.random.key(seed)
    keys = jax.vmap(lambda i: jax.random.fold_in(base, i))(run_index)
    if layout.random_start:  # as sweep.start_phases: 0 = AEP .. 1 = PEP, per run from its key
        params = params.replace(start_phase=jax.vmap(lambda k: jax.random.uniform(k, (6,)))(keys))
    rec = jax.vmap(lambda p, k: sample_rollout(p, layout.cfg, k, layout.pose_stride))(params, keys)
    rec |= {"start_phase": params.start_phase, "leg_mask": params.leg_mask}
    return jax.tree_util.tree_map(lambda x: jax.lax.with_sharding_constraint(x, layout.batch), rec)


@functools.partial(jax.jit, static_argnames=("layout",))
def analyse_chunk(rec: dict, record_lanes, *, layout: Layout) -> dict:
    """One chunk's gait summaries and chosen records, from :func:`simulate_chunk`'s output.

    Args:
        rec: :func:`simulate_chunk`'s dict; record_lanes: (R,) int32 lanes of the chunk whose
            records are returned (``layout.records == 'subset'``; else ignored).

    Returns:
        flat dict: every summary column (B,), ``start_phase`` (B, 6) and the records
        :data:`RECORD_NAMES` ((R or B, …): ``swinging`` uint8, pose float32; none for
        ``records='none'``; for ``'full'`` also ``body_x``, ``stability_margin`` (B, T)).
    """
    out = summaries(rec, rec["leg_mask"], layout.dt, layout.transient)
    out["start_phase"] = rec["start_phase"]
    swinging = rec["swinging"].astype(jnp.uint8)
    if layout.records == "full":
        return out | {k: v for k, v in rec.items() if k != "leg_mask"} | {"swinging": swinging}
    if layout.records == "none":
        return out
    records = {k: rec[k] for k in RECORD_NAMES} | {"swinging": swinging}
    if layout.records == "subset":
        records = {k: v[record_lanes] for k, v in records.items()}
    return out | records


def compile_chunk(layout: Layout, params, run_index, record_lanes, seed) -> tuple:
    """``(simulate, analyse)`` executables for these arguments' shapes and shardings, and
    the seconds spent tracing and compiling them (0 when cached from an earlier sweep).

    The two XLA compilations run at the same time, in two threads.
    """
    args = jax.tree_util.tree_leaves((params, run_index, record_lanes, seed))
    key = (layout, jax.tree_util.tree_structure(params))
    key += tuple((x.shape, x.dtype, x.sharding) for x in args)
    if key in _COMPILED:
        return _COMPILED[key], 0.0
    start = time.perf_counter()
    sim = simulate_chunk.lower(params, run_index, seed, layout=layout)
    rec = jax.tree_util.tree_map(
        lambda o: jax.ShapeDtypeStruct(o.shape, o.dtype, sharding=layout.batch), sim.out_info
    )
    ana = analyse_chunk.lower(rec, record_lanes, layout=layout)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        _COMPILED[key] = tuple(pool.map(lambda lowered: lowered.compile(), (sim, ana)))
    return _COMPILED[key], time.perf_counter() - start


# ------------------------------------------------------------------ one Config for the sweep
def sweep_config(spec, plan) -> Config:
    """The spec's Config specialised for all its runs (``specialize.specialize``'s union).

    Without an axis under :data:`SPECIALIZED` every run has the preset's controller Params;
    otherwise the runs with distinct values there are specialised in blocks and merged.
    """
    cfg, base = spec.config(), spec.base_params()
    columns = [
        v[2].reshape(plan.n_runs, -1) for v in plan.values.values() if v[0].startswith(SPECIALIZED)
    ]
    if not columns:
        return specialize.specialize(base, cfg)
    _, distinct = np.unique(np.concatenate(columns, axis=1), axis=0, return_index=True)
    blocks = np.array_split(np.sort(distinct), -(-distinct.size // SPECIALIZE_BLOCK))
    cfgs = [specialize.specialize(spec.chunk_params(plan, b, base), cfg) for b in blocks]
    return functools.reduce(_merge, cfgs)


def _merge(a: Config, b: Config) -> Config:
    """A Config valid for the runs of both specialised Configs (union of what they carry)."""
    same_net = a.motivation_connections == b.motivation_connections
    return a.replace(
        rule_edges=tuple(sorted(set(a.rule_edges) | set(b.rule_edges))),
        motivation_connections=tuple(
            sorted(set(a.motivation_connections) | set(b.motivation_connections))
        ),
        motivation_weights=a.motivation_weights
        if same_net and a.motivation_weights == b.motivation_weights
        else None,
        rule6=False if a.rule6 is False and b.rule6 is False else None,
        swing_reflexes=False if a.swing_reflexes is False and b.swing_reflexes is False else None,
        pep_jitter=False if a.pep_jitter is False and b.pep_jitter is False else None,
    )
