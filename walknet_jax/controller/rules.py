"""Coordination rules 1, 2, 3, 5 and the middle-leg influence as PEP shifts (seed Sect. 3.2).

Every rule acts along sender→receiver edges, and on each edge it is the product of two parts:
a per-sender **activity** (``rule1_activity`` …, collected by ``activities``; e.g. rule 1: 1
while the sender swings) and the edge's **table entry** in ``RuleParams`` (``r1_swing_shift[s,
k]``, m; > 0: earlier lift-off of the receiver, < 0: later). ``edge_shift`` writes each rule's
product once; ``channels.py`` evaluates it on an edge list, ``coordination.py`` multiplies each
edge by its coordination-channel unit (seed Sect. 3.3) and the rule's gain and sums each
receiver's edges. Rule 4 (targeting) acts on the AEP and lives in ``target_net.py``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import legs
from walknet_jax.controller import clock, gates
from walknet_jax.types import Config, RuleParams


def delay_1b(v: jnp.ndarray, rules: RuleParams) -> jnp.ndarray:
    """Rule 1 post-swing delay, s (seed pseudocode).

    ``0.8 − 1.5 v`` if ``v ≥ 0.4`` else ``0.4 − 0.5 v``, clipped to [0, 0.27] (seed2013 values).
    """
    fast = rules.r1_delay_fast[0] - rules.r1_delay_fast[1] * v
    slow = rules.r1_delay_slow[0] - rules.r1_delay_slow[1] * v
    return jnp.clip(jnp.where(v >= rules.r1_delay_break, fast, slow), 0.0, rules.r1_delay_max)


def rule1_activity(swinging, time_in_state, v, rules: RuleParams, cfg: Config):
    """(6,) per-sender factor of rule 1: swing + ``r1_stance_ratio`` · early stance.

    Rule 1: the sender's swing (and the first delay_1b of its stance) delays the receiver.
    ``IF motivSwing_sender ACTIVE: PEPthresh_receiver −= 0.20``;
    ``IF motivStance_sender became ACTIVE 0 … delay_1b ago: PEPthresh_receiver −= 0.05``
    (the −0.20 is ``r1_swing_shift``, the −0.05 its ``r1_stance_ratio`` = 0.25).

    Early stance: the steps ``k`` with ``k·dt < delay_1b`` after the stance onset (``clock.py``),
    e.g. k = 0 … 12 for 0.125 s at dt = 0.01 s; ``delay_1b(v)`` is converted every step.

    Args:
        swinging: (6,) sender swing state 0..1.
        time_in_state: (6,) control steps since the sender's last swing/stance onset
            (``clock.py``: 0 in the onset step).
        v: () rule velocity, m/s.
    """
    delay = delay_1b(v, rules)
    early_stance = (1.0 - swinging) * clock.window(time_in_state, 0.0, delay, cfg.ctrl_dt, cfg)
    return swinging + rules.r1_stance_ratio * early_stance


def rule2_activity(swinging, time_in_state, rules: RuleParams, cfg: Config):
    """(6,) per-sender factor of rule 2: 1 in the window after the sender's stance onset.

    Rule 2: 0.27–0.32 s after the sender's stance onset the receiver's PEP moves forward,
    ``Ipsilateral: += 0.08; contralateral: += 0.02`` (values in ``r2_shift``). The window holds
    the steps ``k`` with ``r2_start ≤ k·dt < r2_start + r2_duration`` (``clock.py``): 27 … 31
    for 0.27–0.32 s, 37 … 41 for Hector's 0.37–0.42 s at dt = 0.01 s.
    """
    lo, hi = rules.r2_start, rules.r2_start + rules.r2_duration
    return (1.0 - swinging) * clock.window(time_in_state, lo, hi, cfg.ctrl_dt, cfg)


def rule3_thresholds(v, stance_length, rules: RuleParams):
    """Rule 3 sender positions (distance ahead of the sender's own PEP), m.

    ``thr_ipsi = |AEP − PEP| / (1 + exp(−15 (v − 0.37)))`` and
    ``thr_contra = |AEP − PEP| · (0.5 + 0.5 v)`` in seed2013 (the sigmoid can be blended with a
    linear form for the hector2021 preset, piecewise: ``r3_ipsi_slow`` below its break).

    Args:
        v: () rule velocity, m/s.
        stance_length: (6,) sender |AEP − PEP|, m.

    Returns:
        thr_ipsi (6,), thr_contra (6,), m.
    """
    s, k, v0 = rules.r3_ipsi_sigmoid[0], rules.r3_ipsi_sigmoid[1], rules.r3_ipsi_sigmoid[2]
    lin = rules.r3_ipsi_linear[0] + rules.r3_ipsi_linear[1] * v
    slow = rules.r3_ipsi_slow  # Hector's slow-speed branch: 0.079 + 4 v for v ≤ 0.01
    lin = jnp.where(v <= slow[0], slow[1] + slow[2] * v, lin)
    ipsi = stance_length * (s * jax.nn.sigmoid(k * (v - v0)) + (1.0 - s) * lin)
    contra = stance_length * (rules.r3_contra_linear[0] + rules.r3_contra_linear[1] * v)
    return ipsi, contra


def rule3_activity(swinging, foot_x, pep_x, aep_x, direction, v, rules: RuleParams, cfg: Config):
    """(6,) each per-sender factors of rule 3: in the ipsi window, in the contra window, stance.

    Rule 3: the sender's stance position in a window triggers the receiver's swing.
    ``IF motivStance_sender ACTIVE AND legpos_sender IN window(thr): PEPthresh_receiver +=
    displ``. The position is measured from the sender's PEP (``p = d·(x − PEP)``, the distance
    still ahead of it), so at higher speed (larger thr) the rule fires earlier in the sender's
    stance (DESIGN §4.3). The window is ``[thr − w, thr]`` (placement 0) or ``[thr, thr + w]``
    (placement 1); the seed's text ("[thr, thr=0.03]") is ambiguous.

    Args:
        swinging: (6,) sender swing state.
        foot_x: (6,) foot x, body frame, m.
        pep_x: (6,) default PEP x of the active Target-net memory, m.
        aep_x: (6,) default AEP x of the active Target-net memory, m.
        direction: () +1 forward, −1 backward.
        v: () rule velocity, m/s.
    """
    position = direction * (foot_x - pep_x)
    thr_ipsi, thr_contra = rule3_thresholds(v, jnp.abs(aep_x - pep_x), rules)

    def in_window(thr, width):
        lo = thr - width + rules.r3_window_placement * width
        return gates.window(position, lo, lo + width, cfg, scale=0.01)

    ipsi = in_window(thr_ipsi, rules.r3_window[0])
    contra = in_window(thr_contra, rules.r3_window[1])
    contra = jnp.where(v <= rules.r3_contra_max_speed, contra, 0.0)  # off at speed (3c)
    return ipsi, contra, 1.0 - swinging


def rule5_own(rel_load_signal, swinging, rules: RuleParams):
    """(6,) rule-5 shift of each leg's own PEP, m (its edge is the diagonal, sender = receiver).

    Rule 5 / load-dependent PEP (Schilling et al. 2007): more load → PEP to the rear.

    Args:
        rel_load_signal: (6,) load signal relative to the mean load, with coactivation.
        swinging: (6,) own swing state (no load effect during swing).
    """
    return rules.r5_pep_gain * jnp.clip(rel_load_signal, -1.0, 2.0) * (1.0 - swinging)


def middle_leg_activity(swinging, foot_x, pep_x, aep_x, direction, v, rules: RuleParams, cfg):
    """(6,) each per-sender factors of the middle-leg influence: hold (swing or early stance),
    trigger (in the window below the threshold).

    Hind → front influence after middle-leg loss (seed Sect. 4.2), rule-1- and rule-3-like.
    The hind leg takes the role the lost middle leg played for the front leg: while the hind
    leg swings or is in the early part of its stance (its position ``p = d·(x − PEP)`` above
    ``thr = |AEP − PEP|·(c0 + c1·v)``, ``middle_threshold`` = (c0, c1); the threshold grows with
    speed like rule 3's, because the swing lasts about the same at every speed while the stance
    shortens), the front leg's PEP moves back (``middle_shift``, as rule 1); when the hind leg
    passes ``thr`` (window ``[thr − w, thr]``, ``w = r3_window[0]``, as rule 3) it moves forward
    (``middle_trigger_shift``), so the front leg lifts off near the hind leg's mid-stance and
    the two alternate. Its channel is gated by the missing middle leg
    (``pep.middle_leg_missing``).

    Args:
        swinging: (6,) sender swing state; foot_x: (6,) foot x, body frame, m.
        pep_x: (6,) default PEP x, m; aep_x: (6,) default AEP x, m.
        direction: () +1 forward, −1 backward.
        v: () rule velocity, m/s.
    """
    position = direction * (foot_x - pep_x)
    c0, c1 = rules.middle_threshold[0], rules.middle_threshold[1]
    thr = jnp.minimum(c0 + c1 * v, 1.0) * jnp.abs(aep_x - pep_x)
    stance = 1.0 - swinging
    early = stance * gates.above(position - thr, cfg, scale=0.01)
    trigger = stance * gates.window(position, thr - rules.r3_window[0], thr, cfg, scale=0.01)
    return swinging + early, trigger


def activities(
    swinging, time_in_state, foot_x, pep_x, aep_x, direction, velocity, rel_load_signal, rules, cfg
) -> dict:
    """Per-sender factors (6,) of every rule (``edge_shift`` multiplies them by the tables).

    ``swinging``, ``time_in_state``, ``foot_x``, ``pep_x``, ``aep_x`` and ``direction`` are
    those of the activity functions above.

    Args:
        velocity: () commanded body velocity, m/s (the rules see ``velocity_scale · |v|``).
        rel_load_signal: (6,) rule-5 load signal (``pep.load_signal``).

    Returns:
        dict of ``r1``, ``r2``, ``r3_ipsi``, ``r3_contra``, ``stance``, ``r5_own``,
        ``middle_hold``, ``middle_trigger``, (6,) each.
    """
    v = rules.velocity_scale * jnp.abs(velocity)
    ipsi, contra, stance = rule3_activity(swinging, foot_x, pep_x, aep_x, direction, v, rules, cfg)
    hold, trigger = middle_leg_activity(swinging, foot_x, pep_x, aep_x, direction, v, rules, cfg)
    return {
        "r1": rule1_activity(swinging, time_in_state, v, rules, cfg),
        "r2": rule2_activity(swinging, time_in_state, rules, cfg),
        "r3_ipsi": ipsi,
        "r3_contra": contra,
        "stance": stance,
        "r5_own": rule5_own(rel_load_signal, swinging, rules),
        "middle_hold": hold,
        "middle_trigger": trigger,
    }


#: Per rule (order of ``types.RULE_NAMES``): the (6, 6) ``RuleParams`` tables it reads on its
#: edges (``edge_shift``; rule 4: its target weights, ``target_net.rule4_target``). The first
#: one's non-zero entries are the rule's edges, whose channels are driven; an edge is carried
#: wherever one of its weight tables (all but the ``SELECTORS``) is non-zero (``channels.py``).
RULE_TABLES = (
    ("r1_swing_shift",),
    ("r2_shift",),
    ("r3_shift", "r3_is_ipsi"),
    ("r4_weight",),
    (),  # rule 5: the diagonal, no table
    ("middle_shift", "middle_trigger_shift"),
)
#: 0/1 tables that select between two forms of a rule on an edge (not weights of their own).
SELECTORS = ("r3_is_ipsi",)


def edge_shift(rule: int, a: dict, table, own) -> jnp.ndarray:
    """PEP shift of one rule's edges before channel gating, (E_r,) m: table entry × activity.

    Args:
        rule: index in ``types.RULE_NAMES``.
        a: ``activities`` at each of the rule's edges' senders, (E_r,) each.
        table: name → (E_r,) entries of that ``RULE_TABLES`` table at the rule's edges, the
            walking direction's (``backward_rules`` when walking backward).
        own: (E_r,) 1 where the edge's sender is its receiver, else 0.
    """
    if rule == 0:  # Rule 1, seed Sect. 3.2: the sender swings or is early in its stance.
        return table("r1_swing_shift") * a["r1"]
    if rule == 1:  # Rule 2: the sender is 0.27–0.32 s into its stance.
        return table("r2_shift") * a["r2"]
    if rule == 2:  # Rule 3: the sender in stance, its position in the ipsi / contra window.
        ipsi = table("r3_is_ipsi")
        active = ipsi * a["r3_ipsi"] + (1.0 - ipsi) * a["r3_contra"]
        return table("r3_shift") * active * a["stance"]
    if rule == 4:  # Rule 5: the leg's own load moves its own PEP.
        return own * a["r5_own"]
    if rule == 5:  # Middle-leg influence, seed Sect. 4.2: hold, then trigger.
        hold = table("middle_shift") * a["middle_hold"]
        return hold + table("middle_trigger_shift") * a["middle_trigger"]
    return jnp.zeros(jnp.shape(own))  # rule 4 moves the AEP, not the PEP


#: (6, 6) permutation swapping front and hind legs of each side (L1↔L3, R1↔R3; middle fixed).
FRONT_HIND_MIRROR = np.eye(6)[[legs.leg_index(f"{n[0]}{4 - int(n[1])}") for n in legs.LEG_NAMES]]
#: Leg index mirrored front↔hind: the backward table's entry (s, k) is the forward (M[s], M[k]).
MIRROR = np.argmax(FRONT_HIND_MIRROR, axis=1)
#: RuleParams fields that are (6, 6) sender→receiver tables (mirrored for backward walking).
EDGE_FIELDS = (
    "r1_swing_shift",
    "r2_shift",
    "r3_shift",
    "r3_is_ipsi",
    "r4_weight",
    "r5_coactivation",
    "middle_shift",
    "middle_trigger_shift",
)


def backward_rules(rules: RuleParams) -> RuleParams:
    """The rules of backward walking: every sender→receiver table mirrored front↔hind.

    In backward walking the hind legs lead. The seed (Sect. 4.2, after Düsterhus and Schmitz
    2009) reports that a rule-1-like influence is active in backward walking "and shows a
    functionally analogous behavior as during forward walking although the target motoneuron
    pools are inverted", and the same "in principle" for rule 3; Schilling and Cruse (2008)
    extend Walknet to backward walking by swapping the AEP/PEP memories. We therefore keep every
    rule's form and constants and only exchange the anterior/posterior roles: edge
    ``s→r`` becomes ``m(s)→m(r)`` with ``m`` = L1↔L3, R1↔R3 (``P S P``, P a permutation), so
    rules 1/2 act from the body's front legs (posterior in the walking direction) to the legs
    behind them, rule 3 and rule-4 targeting from the hind legs forward, the segment-dependent
    contralateral rule-3 constants follow their segment's walking-direction role, and the
    middle-leg influence runs front → hind. The metachronal wave then runs front → hind in the
    body frame, i.e. again from the rear to the front of the walking direction. The controller
    reads the same entries edge by edge (``channels.edge_tables``).
    """
    return rules.replace(**{f: getattr(rules, f)[..., MIRROR, :][..., MIRROR] for f in EDGE_FIELDS})
