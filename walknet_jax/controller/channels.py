"""Sparse coordination channels: only the rules' real edges are carried (seed Sect. 3.2–3.3).

The dense controller carries one channel unit per (rule, sender, receiver), ``(N_RULES, 6, 6)``
= 216 units, and updates all of them every step, although each rule connects only a few pairs
(the presets: 56 edges for both walking directions together, 38 of them for one). With a static
edge list ``Config.rule_edges`` (``(rule, sender, receiver)`` triples, sorted) the controller
carries and updates only those channels, shape ``(E,)``, and computes each edge's PEP shift as
its table entry times a per-sender factor (``rules.rule1_activity`` …), exactly the dense
rule's expression for that entry. A channel left out only ever multiplies a zero table entry,
so the dense and the sparse form give the same shifts; only the per-receiver sums run in another
order (float rounding, ~1e-8 m).

``edges_for(rules)`` builds the list from concrete Params: every (sender, receiver) where a
table that feeds the rule is non-zero, in either walking direction (front↔hind mirrored,
``rules.backward_rules``). ``specialize.specialize`` sets it at the rollout boundary.
"""

from __future__ import annotations

import functools
import itertools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import types as T
from walknet_jax.controller import pep
from walknet_jax.controller import rules as R

#: Leg index mirrored front↔hind (L1↔L3, R1↔R3): backward table (s, k) = forward (M[s], M[k]).
MIRROR = np.argmax(R.FRONT_HIND_MIRROR, axis=1)
#: Per rule (order of ``types.RULE_NAMES``): the table whose non-zeros gate its channel drive
#: (``rules.edge_masks``; None = the diagonal, rule 5), and the tables its shifts multiply.
MASK_TABLE = ("r1_swing_shift", "r2_shift", "r3_shift", "r4_weight", None, "middle_shift")
EDGE_TABLES = (
    ("r1_swing_shift",),
    ("r2_shift",),
    ("r3_shift",),
    ("r4_weight",),
    (),
    ("middle_shift", "middle_trigger_shift"),
)
#: Precision of the per-receiver sums (one-hot products): float32 on every backend.
_EXACT = jax.lax.Precision.HIGHEST
#: Every (rule, sender, receiver): the dense channel set.
ALL_EDGES = tuple((r, s, k) for r in range(T.N_RULES) for s in range(6) for k in range(6))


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
    receiver_sum: np.ndarray  # (E, 6) one-hot of the receiver, 0 on rule-4 edges
    r4_sum: np.ndarray  # (E_4, 6) one-hot of the receiver of each rule-4 edge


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
    return Topology(rule, sender, receiver, slices, receiver_sum, onehot[slices[3]])


def _at_edges(vectors: jnp.ndarray, topo: Topology) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(n, 6) per-leg vectors → their values at each edge's sender and receiver, (n, E) each.

    (Static gathers; products with one-hot matrices measured slower in the full step.)
    """
    return vectors[:, topo.sender], vectors[:, topo.receiver]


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


#: Rule index → the RuleParams tables its per-edge shifts (and rule 4's target) read.
SHIFT_TABLES = {
    0: ("r1_swing_shift",),
    1: ("r2_shift",),
    2: ("r3_shift", "r3_is_ipsi"),
    3: ("r4_weight",),
    5: ("middle_shift", "middle_trigger_shift"),
}


def edge_tables(params: T.Params, edges: tuple) -> dict:
    """Loop-invariant per-edge values of one hexapod's Params (the gathers of the tables).

    ``rollout.simulate`` computes them once per rollout (``controller.prepare``), outside the
    time scan, so the step itself does no gathers from (6, 6) tables.

    Returns:
        dict of ``mask_fw``, ``mask_bw`` (E,) drive masks walking forward / backward,
        ``inhibition``, ``gain`` (E,) of each edge's rule, ``missing`` (E,) the receiver's
        middle leg missing, ``coactivation`` (fw, bw) (6, 6) rule-5 tables, and per table
        name of ``SHIFT_TABLES`` (fw, bw) entries on its rule's edges.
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
    for r, names in SHIFT_TABLES.items():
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
    """(E,) inputs of the edges' channel units: ``coordination.channel_inputs`` at the edges.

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


def shifts(activity: dict, tables: dict, direction, edges: tuple) -> jnp.ndarray:
    """(E,) PEP shift of each edge before gating, m (``rules.all_shifts`` at the edges).

    Args:
        activity: per-sender factors (6,) each: ``r1``, ``r2``, ``r3_ipsi``, ``r3_contra``,
            ``stance``, ``r5_own``, ``middle_hold``, ``middle_trigger`` (``rules.*_activity``).
        tables: ``edge_tables`` (forward and mirrored backward entries).
        direction: () +1 forward, −1 backward.
    """
    topo = topology(edges)
    fwd = direction > 0

    def at(name):
        fw, bw = tables[name]
        return jnp.where(fwd, fw, bw)

    names = ("r1", "r2", "r3_ipsi", "r3_contra", "stance", "r5_own", "middle_hold")
    names = (*names, "middle_trigger")
    values, _ = _at_edges(jnp.stack([activity[n] for n in names]), topo)
    a = dict(zip(names, values, strict=True))
    parts = []
    for r, sl in enumerate(topo.slices):
        if r == 0:
            parts.append(at("r1_swing_shift") * a["r1"][sl])
        elif r == 1:
            parts.append(at("r2_shift") * a["r2"][sl])
        elif r == 2:
            ipsi = at("r3_is_ipsi")
            act = ipsi * a["r3_ipsi"][sl] + (1.0 - ipsi) * a["r3_contra"][sl]
            parts.append(at("r3_shift") * act * a["stance"][sl])
        elif r == 3:
            parts.append(jnp.zeros(sl.stop - sl.start))  # rule 4 moves the AEP, not the PEP
        elif r == 4:
            parts.append(a["r5_own"][sl])
        else:
            hold = at("middle_shift") * a["middle_hold"][sl]
            parts.append(hold + at("middle_trigger_shift") * a["middle_trigger"][sl])
    return jnp.concatenate(parts)


def coactivation(tables: dict, direction) -> jnp.ndarray:
    """(6, 6) rule-5 coactivation table of the walking direction (``rules_for_direction``)."""
    fw, bw = tables["coactivation"]
    return jnp.where(direction > 0, fw, bw)


def pep_shift(edge_shifts: jnp.ndarray, gated: jnp.ndarray, edges: tuple) -> jnp.ndarray:
    """(6,) total PEP shift of each receiver: Σ over its edges of shift · gated channel, m."""
    # HIGHEST: a full float32 sum on GPUs too (their default f32 matmul may round to TF32).
    contributions = edge_shifts * gated
    return jnp.dot(contributions, topology(edges).receiver_sum, precision=_EXACT)


def rule4_target(foot_x, aep_x, pep_x, gated, tables, rules, direction, edges: tuple):
    """(6,) rule-4 swing target x (``target_net.rule4_target`` with the edges' channels), m."""
    topo = topology(edges)
    sl = topo.slices[3]
    fw, bw = tables["r4_weight"]
    weight = jnp.where(direction > 0, fw, bw)
    mid = 0.5 * (aep_x + pep_x)
    terms = (foot_x - mid)[topo.sender[sl]] * (weight * gated[sl])
    offset = jnp.dot(terms, topo.r4_sum, precision=_EXACT)
    limit = rules.r4_max_offset
    return aep_x + jnp.clip(offset, -limit, limit)
