"""Target-net: AEP / PEP memories for forward and backward walking and rule 4 (seed Sect. 3.1–3.2).

Each leg keeps two memories (fw and bw), selected by its ``target_fw`` / ``target_bw``
motivation units (a WTA pair driven by the global forward/backward units). Rule 4 (Dean 1990):
the swing target of a middle or hind leg follows the current foot position of its ipsilateral
anterior neighbour, mapped into the receiver's workspace: the sender's offset from the middle of
its own stance range is added to the receiver's default AEP (so a sender at mid-stance gives the
default AEP), limited to ``± r4_max_offset``. Front legs keep their default AEP.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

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


def rule4_target(
    foot_x: jnp.ndarray,
    aep_x: jnp.ndarray,
    pep_x: jnp.ndarray,
    channel: jnp.ndarray,
    rules: RuleParams,
) -> jnp.ndarray:
    """Swing target x per leg with rule-4 targeting, (6,), m.

    Args:
        foot_x: (6,) current foot x (body frame), m.
        aep_x: (6,) default AEP of the active memory, m.
        pep_x: (6,) default PEP of the active memory, m.
        channel: (6, 6) rule-4 channel outputs (already multiplied by the rule gain).
        rules: ``r4_weight`` (6, 6) sender→receiver, ``r4_max_offset``.

    Returns:
        (6,) target x: default AEP + Σ_s w[s,k]·(x_s − mid_s), clipped.
    """
    mid = 0.5 * (aep_x + pep_x)
    # HIGHEST: a float32 product on GPUs too (their default f32 matmul may round to TF32).
    offset = jnp.dot(foot_x - mid, rules.r4_weight * channel, precision=jax.lax.Precision.HIGHEST)
    limit = rules.r4_max_offset
    return aep_x + jnp.clip(offset, -limit, limit)
