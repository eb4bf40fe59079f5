"""Coordination channels on an edge list: one channel unit per (rule, sender, receiver) edge.

Each influence of rules 1–5 and the middle-leg influence reaches its receiver through a
coordination-channel unit (seed Sect. 3.2–3.3, Fig. 4). The controller carries these units as
one vector ``(E,)`` over a static, sorted edge list, and every step computes each edge's drive
(``channel_inputs``), its gated output (``gated``), its PEP shift (``shifts``: the rule's table
entry times its sender's activity, ``rules.edge_shift``) and each receiver's sums
(``pep_shift``, ``sender_sum`` for rule 4's target). There is one such code path for two lists:

- ``ALL_EDGES``, all ``N_RULES · 6 · 6`` = 216 edges, for a Config whose ``rule_edges`` is
  None: the fully general controller of a fit, a gradient or a user's own jit (traced Params);
- ``Config.rule_edges``, only the edges whose tables are non-zero in either walking direction
  (``edges_for``; the presets: 56), set from concrete Params by ``specialize.specialize`` at
  the rollout boundary.

A channel left out only ever multiplies a zero table entry, so both give the same shifts. Two
steps have an implementation per list (``Topology.dense``): the values at the edges' senders and
receivers (broadcasts for ``ALL_EDGES``, static gathers for a sub-list) and the per-receiver
sums (over the (rule, sender) axes of the reshaped ``(N_RULES, 6, 6)`` table for ``ALL_EDGES``,
one-hot products for a sub-list; the two sum in another order, float rounding ~1e-8 m).
``as_table`` scatters an edge vector into its ``(N_RULES, 6, 6)`` table (plots, records).
"""

from __future__ import annotations

import functools
import itertools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import types as T
from walknet_jax.controller import motivation, pep
from walknet_jax.controller import rules as R

#: Leg index mirrored front↔hind (L1↔L3, R1↔R3): backward table (s, k) = forward (M[s], M[k]).
MIRROR = R.MIRROR
#: Per rule (order of ``types.RULE_NAMES``): the table whose non-zeros are the edges whose
#: channel is driven (None = the diagonal, rule 5), and the weight tables whose non-zeros make
#: an edge of the list (``edges_for``; ``rules.RULE_TABLES`` less the 0/1 selectors).
MASK_TABLE = tuple(names[0] if names else None for names in R.RULE_TABLES)
EDGE_TABLES = tuple(tuple(n for n in names if n not in R.SELECTORS) for names in R.RULE_TABLES)
#: Precision of the per-receiver products (one-hot, rule 4's table): float32 on every backend.
_EXACT = jax.lax.Precision.HIGHEST
#: Every (rule, sender, receiver), sorted: the edge list of a Config without ``rule_edges``.
ALL_EDGES = tuple((r, s, k) for r in range(T.N_RULES) for s in range(6) for k in range(6))


def edges_of(cfg: T.Config | None) -> tuple:
    """The edge list a Config carries: ``cfg.rule_edges``, or ``ALL_EDGES`` where it is unset."""
    return cfg.rule_edges if cfg is not None and cfg.rule_edges else ALL_EDGES


def edges_for(rules: T.RuleParams) -> tuple:
    """Sorted static edge list of concrete ``RuleParams`` (any leading batch axes).

    Union over the batch and both walking directions of the non-zero entries of every table
    that feeds a rule (rule 5: the diagonal).
    """
    edges = []
    for r, fields in enumerate(EDGE_TABLES):
        pattern = np.eye(6, dtype=bool) if not fields else np.zeros((6, 6), dtype=bool)
        for f in fields:
            table = np.abs(np.asarray(getattr(rules, f))).reshape(-1, 6, 6) > 0
            pattern |= table.any(axis=0)
        pattern |= pattern[MIRROR][:, MIRROR]
        edges += [(r, int(s), int(k)) for s, k in zip(*np.nonzero(pattern))]
    return tuple(edges)


def missing_edges(rules: T.RuleParams, edges: tuple) -> list:
    """Edges with a non-zero table entry in ``rules`` that ``edges`` leaves out (validation)."""
    have = set(edges)
    return [e for e in edges_for(rules) if e not in have]


class Topology(NamedTuple):
    """Static index arrays of an edge list, (E,) each, and the per-rule slices."""

    rule: np.ndarray
    sender: np.ndarray
    receiver: np.ndarray
    slices: tuple  # per rule: slice of its edges
    onehot: np.ndarray  # (E, 6) one-hot of each edge's receiver
    receiver_sum: np.ndarray  # (E, 6) ``onehot``, 0 on rule-4 edges
    own: np.ndarray  # (E,) 1.0 where the edge's sender is its receiver
    dense: bool  # the list is ``ALL_EDGES``


@functools.lru_cache(maxsize=32)
def topology(edges: tuple) -> Topology:
    """Index arrays of a sorted edge list (cached per list)."""
    e = np.asarray(edges, dtype=np.int32).reshape(-1, 3)
    if list(map(tuple, e)) != sorted(map(tuple, e)):
        raise ValueError("Config.rule_edges must be sorted (rule, sender, receiver) triples")
    rule, sender, receiver = e[:, 0], e[:, 1], e[:, 2]
    bounds = np.searchsorted(rule, np.arange(T.N_RULES + 1))
    slices = tuple(slice(int(a), int(b)) for a, b in itertools.pairwise(bounds))
    onehot = np.eye(6, dtype=np.float32)[receiver]
    receiver_sum = np.where((rule == 3)[:, None], 0.0, onehot).astype(np.float32)
    own = (sender == receiver).astype(np.float32)
    dense = tuple(edges) == ALL_EDGES
    return Topology(rule, sender, receiver, slices, onehot, receiver_sum, own, dense)


def _at_edges(vectors: jnp.ndarray, topo: Topology) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(n, 6) per-leg vectors → their values at each edge's sender and receiver, (n, E) each.

    ``ALL_EDGES``: broadcasts over the (rule, sender, receiver) axes. A sub-list: static
    gathers (products with one-hot matrices measured slower in the full step).
    """
    if topo.dense:
        n, shape = vectors.shape[0], (vectors.shape[0], T.N_RULES, 6, 6)
        at_s = jnp.broadcast_to(vectors[:, None, :, None], shape).reshape(n, -1)
        return at_s, jnp.broadcast_to(vectors[:, None, None, :], shape).reshape(n, -1)
    return vectors[:, topo.sender], vectors[:, topo.receiver]


def _at_senders_by_rule(vectors: jnp.ndarray, topo: Topology) -> tuple:
    """(n, 6) per-leg vectors → per rule, their values at its edges' senders, (n, E_r) each.

    ``ALL_EDGES``: one broadcast over the receiver axis, the same for every rule (slices of an
    all-edge broadcast cost their transposes in a gradient). A sub-list: as ``_at_edges``.
    """
    if topo.dense:
        n = vectors.shape[0]
        return (jnp.broadcast_to(vectors[:, :, None], (n, 6, 6)).reshape(n, 36),) * T.N_RULES
    at_s, _ = _at_edges(vectors, topo)
    return tuple(at_s[:, sl] for sl in topo.slices)


def _masks(topo: Topology, rules: T.RuleParams, direction: int | None):
    """(E,) 1 where the edge is one of the rule's edges walking forward (+1) / backward (−1)."""
    parts = []
    for r, sl in enumerate(topo.slices):
        s, k = topo.sender[sl], topo.receiver[sl]
        if direction is not None and direction < 0:
            s, k = MIRROR[s], MIRROR[k]
        name = MASK_TABLE[r]
        if name is None:
            parts.append(jnp.asarray((s == k).astype(np.float32)))
        else:
            parts.append((jnp.abs(getattr(rules, name)[s, k]) > 0).astype(jnp.float32))
    return jnp.concatenate(parts)


def edge_tables(params: T.Params, edges: tuple) -> dict:
    """Loop-invariant per-edge values of one hexapod's Params (the gathers of the tables).

    ``controller.prepare`` computes them once per rollout, outside the time scan, so the step
    itself does no gathers from (6, 6) tables.

    Returns:
        dict of ``mask_fw``, ``mask_bw`` (E,) drive masks walking forward / backward,
        ``inhibition``, ``gain`` (E,) of each edge's rule, ``missing`` (E,) the receiver's
        middle leg missing, ``coactivation`` (fw, bw) (6, 6) rule-5 tables, and per table
        name of ``rules.RULE_TABLES`` (fw, bw) entries on its rule's edges.
    """
    topo = topology(edges)
    rules = params.rules
    out = {
        "mask_fw": _masks(topo, rules, 1),
        "mask_bw": _masks(topo, rules, -1),
        "inhibition": rules.channel_inhibition[topo.rule],
        "gain": rules.gain[topo.rule],
        "missing": pep.middle_leg_missing(params.leg_mask)[topo.receiver],
        "coactivation": (rules.r5_coactivation, rules.r5_coactivation[MIRROR][:, MIRROR]),
    }
    for r, names in enumerate(R.RULE_TABLES):
        sl = topo.slices[r]
        s, k = topo.sender[sl], topo.receiver[sl]
        for name in names:
            table = getattr(rules, name)
            out[name] = (table[s, k], table[MIRROR[s], MIRROR[k]])
    return out


def init_channels(rules: T.RuleParams, direction, edges: tuple) -> jnp.ndarray:
    """(E,) initial channel activations: the walking direction's edges open (``init_controller``)."""
    topo = topology(edges)
    masks = jnp.where(direction > 0, _masks(topo, rules, 1), _masks(topo, rules, -1))
    return (masks * (1.0 - rules.channel_inhibition[topo.rule])).astype(jnp.float32)


def channel_inputs(o_forward, o_backward, o_leg, o_target_fw, o_target_bw, tables, edges):
    """(E,) inputs of the edges' coordination-channel units.

    The channels of the forward rules' edges are driven by the forward unit, those of the
    backward rules' edges (front↔hind mirrored, ``rules.backward_rules``) by the backward unit
    (seed Sect. 3.3, Fig. 4: the fw/bw units select the coordination influences). A channel
    requires both legs' leg units; rule 4 channels are driven by the receiver's target_fw
    (target_bw) unit; the middle-leg channel opens only when the middle leg of that side is
    missing. ``rules.channel_inhibition`` is an inhibitory input per rule (curve walking
    silences rule 4 this way, seed Sect. 4). In forward walking the backward terms are exactly
    0, so the inputs equal those of the forward-only network.

    Args:
        o_forward: () forward unit output (``o_backward``: the backward unit's).
        o_backward: () backward unit output.
        o_leg: (6,) leg unit outputs (``o_target_fw``, ``o_target_bw``: (6,) Target-net unit
            outputs); tables: ``edge_tables``; edges: the edge list.
    """
    topo = topology(edges)
    at_s, at_k = _at_edges(jnp.stack([o_leg, o_target_fw, o_target_bw]), topo)
    both = at_s[0] * at_k[0]
    is4, is_mid = (topo.rule == 3), (topo.rule == 5)

    def drive(masks, o_direction, o_target):
        d = o_direction * both
        base = jnp.where(is4, o_target * both, d)
        return masks * jnp.where(is_mid, d * tables["missing"], base)

    fw = drive(tables["mask_fw"], o_forward, at_k[1])
    bw = drive(tables["mask_bw"], o_backward, at_k[2])
    return fw + bw - tables["inhibition"]


def gated(channel: jnp.ndarray, tables: dict) -> jnp.ndarray:
    """(E,) channel outputs times their rule's gain: the weight of each edge's influence."""
    return motivation.outputs(channel) * tables["gain"]


def entries(tables: dict, name: str, direction) -> jnp.ndarray:
    """The walking direction's half of the (fw, bw) pair ``name`` of ``edge_tables``: a
    table's entries on its rule's edges, or the (6, 6) rule-5 coactivation table."""
    fw, bw = tables[name]
    return jnp.where(direction > 0, fw, bw)


def shifts(activity: dict, tables: dict, direction, edges: tuple) -> jnp.ndarray:
    """(E,) PEP shift of each edge before gating, m (``rules.edge_shift`` of its rule).

    Args:
        activity: per-sender factors (6,) each (``rules.activities``).
        tables: ``edge_tables`` (forward and mirrored backward entries).
        direction: () +1 forward, −1 backward.
    """
    topo = topology(edges)
    names = ("r1", "r2", "r3_ipsi", "r3_contra", "stance", "r5_own", "middle_hold")
    names = (*names, "middle_trigger")
    per_rule = _at_senders_by_rule(jnp.stack([activity[n] for n in names]), topo)
    table = lambda name: entries(tables, name, direction)
    parts = []
    for r, (sl, values) in enumerate(zip(topo.slices, per_rule, strict=True)):
        a = dict(zip(names, values, strict=True))
        parts.append(R.edge_shift(r, a, table, topo.own[sl]))
    return jnp.concatenate(parts)


def coactivation(tables: dict, direction) -> jnp.ndarray:
    """(6, 6) rule-5 coactivation table of the walking direction (``rules.backward_rules``)."""
    return entries(tables, "coactivation", direction)


def pep_shift(edge_shifts: jnp.ndarray, gated: jnp.ndarray, edges: tuple) -> jnp.ndarray:
    """(6,) total PEP shift of each receiver: Σ over its edges of shift · gated channel, m."""
    contributions = edge_shifts * gated
    topo = topology(edges)
    if topo.dense:  # summed over the (rule, sender) axes of the (N_RULES, 6, 6) table
        return jnp.sum(contributions.reshape(T.N_RULES, 6, 6), axis=(0, 1))
    # HIGHEST: a full float32 sum on GPUs too (their default f32 matmul may round to TF32).
    return jnp.dot(contributions, topo.receiver_sum, precision=_EXACT)


def sender_sum(values: jnp.ndarray, weights: jnp.ndarray, rule: int, edges: tuple):
    """(6,) Σ over each receiver's edges of rule ``rule`` of ``values[sender] · weight``.

    Args:
        values: (6,) one value per sender leg.
        weights: (E_r,) one weight per edge of the rule (``of_rule``).
    """
    topo = topology(edges)
    if topo.dense:  # the rule's (6, 6) sender × receiver table
        return jnp.dot(values, weights.reshape(6, 6), precision=_EXACT)
    sl = topo.slices[rule]
    return jnp.dot(values[topo.sender[sl]] * weights, topo.onehot[sl], precision=_EXACT)


def of_rule(x: jnp.ndarray, rule: int, edges: tuple) -> jnp.ndarray:
    """(E_r,) the entries of an (E,) edge vector on the edges of rule ``rule``."""
    return x[topology(edges).slices[rule]]


def as_table(x: jnp.ndarray, edges: tuple) -> jnp.ndarray:
    """An (…, E) edge vector (a state's ``channel``) as its (…, N_RULES, 6, 6) table
    ``[rule, sender, receiver]``, 0 where the list has no edge."""
    topo = topology(edges)
    table = jnp.zeros((*x.shape[:-1], T.N_RULES, 6, 6), x.dtype)
    return table.at[..., topo.rule, topo.sender, topo.receiver].set(x)
