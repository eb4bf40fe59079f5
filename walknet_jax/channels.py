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

import jax.numpy as jnp
import numpy as np

from walknet_jax import pep
from walknet_jax import rules as R
from walknet_jax import types as T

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


def init_channels(rules: T.RuleParams, direction, edges: tuple) -> jnp.ndarray:
    """(E,) initial channel activations: the walking direction's edges open (``init_controller``)."""
    topo = topology(edges)
    masks = jnp.where(direction > 0, _masks(topo, rules, 1), _masks(topo, rules, -1))
    return (masks * (1.0 - rules.channel_inhibition[topo.rule])).astype(jnp.float32)


def channel_inputs(o_forward, o_backward, o_leg, o_target_fw, o_target_bw, params, edges):
    """(E,) inputs of the edges' channel units: ``controller.channel_inputs`` at the edges."""
    topo = topology(edges)
    s, k = topo.sender, topo.receiver
    both = o_leg[s] * o_leg[k]
    missing = pep.middle_leg_missing(params.leg_mask)[k]
    is4, is_mid = (topo.rule == 3), (topo.rule == 5)

    def drive(masks, o_direction, o_target):
        d = o_direction * both
        base = jnp.where(is4, o_target[k] * both, d)
        return masks * jnp.where(is_mid, d * missing, base)

    fw = drive(_masks(topo, params.rules, 1), o_forward, o_target_fw)
    bw = drive(_masks(topo, params.rules, -1), o_backward, o_target_bw)
    return fw + bw - params.rules.channel_inhibition[topo.rule]


def shifts(activity: dict, rules: T.RuleParams, direction, edges: tuple) -> jnp.ndarray:
    """(E,) PEP shift of each edge before gating, m (``rules.all_shifts`` at the edges).

    Args:
        activity: per-sender factors (6,) each: ``r1``, ``r2``, ``r3_ipsi``, ``r3_contra``,
            ``stance``, ``r5_own``, ``middle_hold``, ``middle_trigger`` (``rules.*_activity``).
        rules: the forward rule parameters (the backward tables are read mirrored).
        direction: () +1 forward, −1 backward.
    """
    topo = topology(edges)
    fwd = direction > 0
    parts = []
    for r, sl in enumerate(topo.slices):
        s, k = topo.sender[sl], topo.receiver[sl]

        def at(name, s=s, k=k):
            table = getattr(rules, name)
            return jnp.where(fwd, table[s, k], table[MIRROR[s], MIRROR[k]])

        if r == 0:
            parts.append(at("r1_swing_shift") * activity["r1"][s])
        elif r == 1:
            parts.append(at("r2_shift") * activity["r2"][s])
        elif r == 2:
            ipsi = at("r3_is_ipsi")
            act = ipsi * activity["r3_ipsi"][s] + (1.0 - ipsi) * activity["r3_contra"][s]
            parts.append(at("r3_shift") * act * activity["stance"][s])
        elif r == 3:
            parts.append(jnp.zeros(len(s)))  # rule 4 moves the AEP, not the PEP
        elif r == 4:
            parts.append(activity["r5_own"][s])
        else:
            hold = at("middle_shift") * activity["middle_hold"][s]
            parts.append(hold + at("middle_trigger_shift") * activity["middle_trigger"][s])
    return jnp.concatenate(parts)


def coactivation(rules: T.RuleParams, direction) -> jnp.ndarray:
    """(6, 6) rule-5 coactivation table of the walking direction (``rules_for_direction``)."""
    table = rules.r5_coactivation
    return jnp.where(direction > 0, table, table[MIRROR][:, MIRROR])


def pep_shift(edge_shifts: jnp.ndarray, gated: jnp.ndarray, edges: tuple) -> jnp.ndarray:
    """(6,) total PEP shift of each receiver: Σ over its edges of shift · gated channel, m."""
    return (edge_shifts * gated) @ topology(edges).receiver_sum


def rule4_target(foot_x, aep_x, pep_x, gated, rules: T.RuleParams, direction, edges: tuple):
    """(6,) rule-4 swing target x (``target_net.rule4_target`` with the edges' channels), m."""
    topo = topology(edges)
    sl = topo.slices[3]
    s, k = topo.sender[sl], topo.receiver[sl]
    weight = jnp.where(direction > 0, rules.r4_weight[s, k], rules.r4_weight[MIRROR[s], MIRROR[k]])
    mid = 0.5 * (aep_x + pep_x)
    offset = ((foot_x - mid)[s] * (weight * gated[sl])) @ topo.r4_sum
    limit = rules.r4_max_offset
    return aep_x + jnp.clip(offset, -limit, limit)
