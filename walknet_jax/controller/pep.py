"""PEP threshold, PEP sensor and the load signal (seed Sect. 3.1–3.2, DESIGN §4.2–4.3).

Each leg's lift-off threshold is ``PEPthresh_k = PEP_k + d · Σ_rules shift_k`` along x only (the
seed's simplification on even ground), where ``d = +1`` walking forward and ``−1`` backward, so
that a shift > 0 always means an earlier lift-off. It is clipped so that a step keeps the
minimum length ``pep_min_length`` and does not run more than ``pep_max_backshift`` behind the
default PEP (the leg's workspace).

Step-to-step variability (``RuleParams.pep_jitter``): insects do not repeat a step exactly, and
their coupling rules are obeyed in most but not all steps (Dürr 2005: rule 1 ipsilaterally in
84–95 %). Here each leg's threshold carries a random offset ``σ·z`` (z standard normal), drawn
anew when the leg touches down and held through its stance, so that the lift-off position
scatters from step to step; it is added to the rule shifts before the clip. σ = 0 (every
preset) is the deterministic Walknet.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from walknet_jax import legs
from walknet_jax.controller import gates
from walknet_jax.types import Config, RuleParams


def pep_threshold(
    pep_x: jnp.ndarray,
    aep_x: jnp.ndarray,
    shift: jnp.ndarray,
    direction: jnp.ndarray,
    rules: RuleParams,
) -> jnp.ndarray:
    """Shifted PEP threshold per leg.

    Args:
        pep_x: (6,) default PEP x of the active Target-net memory, body frame, m.
        aep_x: (6,) current swing target (AEP) x, m.
        shift: (6,) total PEP shift, m (> 0 earlier lift-off).
        direction: () +1 forward, −1 backward.
        rules: rule parameters (clip limits).

    Returns:
        (6,) threshold x, m.
    """
    # Work in the stance coordinate u = d·x, in which the foot moves towards smaller u.
    u_pep = direction * pep_x + shift
    u_max = direction * aep_x - rules.pep_min_length
    u_min = direction * pep_x - rules.pep_max_backshift
    return direction * jnp.clip(u_pep, u_min, jnp.maximum(u_max, u_min))


def jitter(
    key: jnp.ndarray,
    offset: jnp.ndarray,
    sigma: jnp.ndarray,
    was_swinging: jnp.ndarray,
    swinging: jnp.ndarray,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Advance the PEP jitter by one control step.

    Args:
        key: (2,) uint32 PRNG key of this hexapod's jitter stream.
        offset: (6,) current offsets, m.
        sigma: () standard deviation, m.
        was_swinging: (6,) swing state of the previous step.
        swinging: (6,) swing state of this step (0..1; soft values blend the old and the new
            offset).

    Returns:
        (next key, (6,) offsets: a fresh ``σ·z`` for every leg that touched down this step).
    """
    key, draw = jax.random.split(key)
    touchdown = jnp.clip(was_swinging - swinging, 0.0, 1.0)
    fresh = sigma * jax.random.normal(draw, (6,), dtype=jnp.float32)
    return key, offset + touchdown * (fresh - offset)


def pep_margin(foot_x: jnp.ndarray, threshold: jnp.ndarray, direction: jnp.ndarray):
    """(6,) how far each foot is beyond its PEP threshold in the walking direction, m."""
    return direction * (threshold - foot_x)


def pep_sensor(
    foot_x: jnp.ndarray,
    threshold: jnp.ndarray,
    direction: jnp.ndarray,
    cfg: Config,
    margin_prev: jnp.ndarray | None = None,
) -> jnp.ndarray:
    """1 where the foot is at or behind its PEP threshold (in the walking direction), (6,).

    ``margin_prev``: last step's :func:`pep_margin`; given, the straight-through derivative
    interpolates the crossing between the two steps (``gates.crossing``: a threshold that a
    rule moves across the foot in one step moves the lift-off too).
    """
    margin = pep_margin(foot_x, threshold, direction)
    if margin_prev is None:
        return gates.above(margin, cfg, scale=0.01)
    return gates.crossing(margin, margin_prev, cfg, scale=0.01, inclusive=True)


#: The body weight the load signal is measured against, N (kinematic and MJX body alike).
NOMINAL_WEIGHT = legs.TOTAL_MASS * 9.81


def relative_load(load: jnp.ndarray, leg_mask: jnp.ndarray) -> jnp.ndarray:
    """Load of each leg relative to its share of the body weight, minus 1, (6,).

    The share is the nominal body weight divided by the number of loaded legs: 0 when the loaded
    legs share the weight equally, −1 for an unloaded (swinging or missing) leg. Measuring
    against the nominal weight, not against the momentary total, lets an extra load show: a
    force pressing one leg's coxa down also raises the other legs' forces, and relative to their
    mean the loaded leg would barely stand out (rule 5, seed Sect. 3.2; the experiments of
    Bässler 1977 and Cruse 1985 load one leg). On the kinematic body the static load sums to the
    weight, so both readings agree.
    """
    load = load * leg_mask
    n_loaded = jnp.sum((load > 1e-6 * NOMINAL_WEIGHT).astype(jnp.float32))
    share = NOMINAL_WEIGHT / jnp.maximum(n_loaded, 1.0)
    return load / share - 1.0


def load_signal(rel_load: jnp.ndarray, rules: RuleParams) -> jnp.ndarray:
    """Rule 5 coactivation: local relative load plus neighbours' supra-threshold load, (6,).

    (Schilling et al. 2007, seed Sect. 3.2: "if above threshold, these signals are simply added
    to the local signal recorded by the leg".)
    """
    passed = jnp.maximum(rel_load - rules.r5_threshold, 0.0)
    # HIGHEST: a float32 product on GPUs too (their default f32 matmul may round to TF32).
    return rel_load + jnp.dot(passed, rules.r5_coactivation, precision=jax.lax.Precision.HIGHEST)


def middle_leg_missing(leg_mask: jnp.ndarray) -> jnp.ndarray:
    """(6,) for each leg: 1 when the middle leg of its side is missing.

    The seed (Sect. 4.2) gates the hind→front influence by the middle leg's load. An amputated
    middle leg carries zero load at all times, whereas a present one is unloaded only during its
    swings; gating by the momentary load would open the channel at every middle-leg swing, so the
    gate uses the stride-long absence of load, i.e. the presence mask.
    """
    return 1.0 - leg_mask[jnp.asarray(legs.MIDDLE_OF_SIDE)]
