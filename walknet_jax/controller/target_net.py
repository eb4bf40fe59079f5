"""Target-net: AEP / PEP memories for forward and backward walking and rule 4 (seed Sect. 3.1–3.2).

Each leg keeps two memories (fw and bw), selected by its ``target_fw`` / ``target_bw``
motivation units (a WTA pair driven by the global forward/backward units). Rule 4 (Dean 1990):
the swing target of a middle or hind leg follows the current foot position of its ipsilateral
anterior neighbour, mapped into the receiver's workspace: the sender's offset from the middle of
its own stance range is added to the receiver's default AEP (so a sender at mid-stance gives the
default AEP), limited to ``± r4_max_offset``. Front legs keep their default AEP. Its weights
and channels are those of rule 4's edges in the controller's edge list (``channels.py``).
"""

from __future__ import annotations

import jax.numpy as jnp

from walknet_jax.controller import channels
from walknet_jax.types import RuleParams, SwingParams


def memories(o_target_fw: jnp.ndarray, o_target_bw: jnp.ndarray, swing: SwingParams):
    """Default AEP and PEP x of the selected memory, (6,) each, m.

    Outputs of the two target units weight the memories (exactly one is active after the WTA).
    """
    total = jnp.maximum(o_target_fw + o_target_bw, 1e-6)
    wf, wb = o_target_fw / total, o_target_bw / total
    aep = wf * swing.aep_x_fw + wb * swing.aep_x_bw
    pep = wf * swing.pep_x_fw + wb * swing.pep_x_bw
    return aep, pep


def rule4_target(foot_x, aep_x, pep_x, gated, tables: dict, rules: RuleParams, direction, edges):
    """Swing target x per leg with rule-4 targeting, (6,), m.

    Args:
        foot_x: (6,) current foot x (body frame), m.
        aep_x: (6,) default AEP of the active memory, m.
        pep_x: (6,) default PEP of the active memory, m.
        gated: (E,) channel outputs times the rule gains (``channels.gated``).
        tables: ``channels.edge_tables`` (``r4_weight`` sender→receiver on rule 4's edges).
        rules: ``r4_max_offset``.
        direction: () +1 forward, −1 backward (the backward rules' mirrored weights).
        edges: the Config's edge list (``channels.edges_of``).

    Returns:
        (6,) target x: default AEP + Σ_s w[s,k]·(x_s − mid_s), clipped.
    """
    mid = 0.5 * (aep_x + pep_x)
    weight = channels.entries(tables, "r4_weight", direction) * channels.of_rule(gated, 3, edges)
    offset = channels.sender_sum(foot_x - mid, weight, 3, edges)
    limit = rules.r4_max_offset
    return aep_x + jnp.clip(offset, -limit, limit)
