"""Parameter presets: ``seed2013`` (the seed's pseudocode constants), ``hector2021`` (the public
Hector Walknet as shipped, reference notes §A) and ``tuned`` (the smallest documented change that
meets the gait-continuum targets; see README "Presets").

A preset is just a ``Params`` value: sweeps replace fields along a batch axis.
"""

from __future__ import annotations

import numpy as np

from walknet_jax import legs
from walknet_jax import types as T
from walknet_jax.controller import motivation, posture, primitives, rule6
from walknet_jax.controller import swing_reflexes as reflexes

PRESETS = ("seed2013", "hector2021", "tuned", "tuned_coupled", "tuned_mjx")
DEFAULT_PRESET = "tuned"
#: Velocity range (m/s) over which each preset is meant to be swept (README, CLI defaults).
VELOCITY_RANGE = {
    "seed2013": (0.05, 0.6),
    "hector2021": (0.05, 0.6),
    "tuned": (0.05, 0.75),
    "tuned_coupled": (0.05, 0.75),
    "tuned_mjx": (0.05, 0.75),
}


def _segment_contra(front: float, middle: float, hind: float) -> np.ndarray:
    displ = np.array([front, middle, hind])[legs.SEGMENT]
    return legs.CONTRA * displ[:, None]


def _rules_seed2013() -> dict:
    """Rules 1–3 exactly as the seed's pseudocode (Sect. 3.2, DESIGN §4.3)."""
    return dict(  # noqa: C408 - keyword form mirrors the RuleParams fields
        gain=np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
        velocity_scale=np.array(1.0),
        r1_swing_shift=-0.20 * legs.IPSI_POST_TO_ANT,
        r1_stance_ratio=np.array(0.25),  # −0.05 = 0.25 × −0.20
        r1_delay_break=np.array(0.4),
        r1_delay_fast=np.array([0.8, 1.5]),
        r1_delay_slow=np.array([0.4, 0.5]),
        r1_delay_max=np.array(0.27),
        r2_shift=0.08 * legs.IPSI_POST_TO_ANT + 0.02 * legs.CONTRA,
        r2_start=np.array(0.27),
        r2_duration=np.array(0.05),
        r3_shift=0.125 * legs.IPSI_ANT_TO_POST + _segment_contra(0.03, 0.0, 0.01),
        r3_is_ipsi=legs.IPSI_ANT_TO_POST.copy(),
        r3_ipsi_sigmoid=np.array([1.0, 15.0, 0.37]),
        r3_ipsi_linear=np.array([0.236, 2.0]),
        r3_contra_linear=np.array([0.5, 0.5]),
        r3_window=np.array([0.03, 0.03]),
        r3_window_placement=np.array(0.0),
        r3_contra_max_speed=np.array(1e3),  # no limit
        r4_weight=legs.IPSI_ANT_TO_POST.copy(),
        r4_max_offset=np.array(0.05),
        # Rule 5: the seed gives no constant; 5 mm of PEP shift per unit of relative load excess.
        r5_pep_gain=np.array(-0.005),
        r5_coactivation=0.5 * legs.NEIGHBOURS,
        r5_threshold=np.array(0.5),
        middle_shift=-0.20 * legs.IPSI_HIND_TO_FRONT,
        # Middle-leg influence (seed Sect. 4.2 gives no constants): the front leg is held while
        # the hind leg swings or is in the early part of its stance and lifts when the hind leg
        # passes thr = L (0.5 + 0.35 v), so the two alternate (scenario `amputation`): with a
        # constant swing of ≈ 0.24 s, lift-off at half the hind leg's period needs the hind leg
        # 0.53 L ahead of its PEP at 0.1 m/s and 0.76 L at 0.75 m/s (rules.middle_leg_activity).
        middle_trigger_shift=0.30 * legs.IPSI_HIND_TO_FRONT,
        middle_threshold=np.array([0.5, 0.35]),
        pep_min_length=np.array(0.05),
        pep_max_backshift=np.array(0.12),
        pep_jitter=np.array(0.0),
        channel_inhibition=np.zeros(len(T.RULE_NAMES)),
        r3_ipsi_slow=np.array([-1.0, 0.0, 0.0]),  # no slow branch
    )


def _swing_seed2013() -> dict:
    # Default AEP–PEP distance 0.3 m (seed Sect. 3.2), centred per segment near the coxa.
    centre = legs.COXA_POSITIONS[:, 0] + np.array([0.05, 0.0, -0.06])[legs.SEGMENT]
    half = 0.15
    return dict(  # noqa: C408 - keyword form mirrors the SwingParams fields
        gain=np.array([12.0, 12.0, 12.0]),
        max_speed=np.array(6.0),
        crosstalk=np.array(1.0),
        lift=np.array(0.6),
        lift_tau=np.array([0.05, 0.15]),
        target_depth=np.array(0.03),
        aep_x_fw=centre + half,
        pep_x_fw=centre - half,
        aep_x_bw=centre - half,
        pep_x_bw=centre + half,
        foot_y=legs.SIDE * 0.31,
        # No posture adaptation after amputation (posture.py).
        amputation_shift_x=np.zeros((6, 6)),
        amputation_shift_y=np.zeros((6, 6)),
    )


def _base(rules: dict, swing: dict, min_swing: float, velocity: float) -> T.Params:
    w, bias, tau = motivation.default_network()
    params = T.Params(
        velocity=np.array(velocity),
        yaw_rate=np.array(0.0),
        leg_mask=np.ones(6),
        start_phase=np.array([0.0, 0.33, 0.66, 0.5, 0.83, 0.16]),
        motivation=T.MotivationParams(
            weights=w,
            bias=bias,
            tau=tau,
            sensor_gain=np.array(2.0),
            channel_tau=np.array(0.02),
            min_swing_time=np.array(min_swing),
            sensor_weights=motivation.SENSOR_WEIGHTS.copy(),
            unit_dynamics=np.array(0.0),  # low-pass
            starter_window=np.array(0.0),  # no starter weights in the seed's network
            primitive_gating=np.array(0.0),  # procedures gated by the swing / stance units
        ),
        rules=T.RuleParams(**rules),
        swing=T.SwingParams(**swing),
        # Searching and the levator reflex are off (swing_reflexes.py; neutral on flat ground).
        swing_reflex=T.SwingReflexParams(**reflexes.default_params()),
        stance=T.StanceParams(
            body_height=np.array(0.20),
            height_gain=np.array(10.0),
            leg_speed_coupling=np.array(0.0),
            velocity_feedback=np.array(1.0),
            propulsion_gain=np.array(1.0),
        ),
        # Rule 6 (TOT reflex) is off: not in the seed's Walknet (Sect. 3.2) nor in Hector's.
        rule6=T.Rule6Params(**rule6.default_params(gain=0.0)),
    )
    return T.as_array_tree(params)


def seed2013(velocity: float = 0.3) -> T.Params:
    """The seed's pseudocode constants (Sect. 3.2) on Hector-scale geometry."""
    return _base(_rules_seed2013(), _swing_seed2013(), min_swing=0.1, velocity=velocity)


def hector2021(velocity: float = 0.05) -> T.Params:
    """The public Hector Walknet (cognitiveWalker) as shipped (reference notes §A, §6).

    Its leg network (reference notes §1.3, ``primitives.py``): instantaneous units (no time
    constants; ``unit_dynamics`` 1), swing / stance self-excitation 0.6 / 0.25, mutual inhibition
    −0.75, leg unit → swing and stance 0.25, biases 0, PEP sensor → swing +6.75 and → stance
    −6.75, ground contact → stance +2.25, a swing starter (±6.75, on for 0.2 s = 20 steps after
    a swing onset's step; ground contact is not gated otherwise: ``min_swing_time`` 0) and the
    motor-primitive units (weight 0.8 back into swing and stance) that run Swing-net and
    Stance-net. Rule 2 window 0.37–0.42 s; linear rule-3 thresholds measured from the PEP (ipsi
    window 0.05 m) with the slow-speed branch ``0.079 + 4 v`` below 0.01; its weights and extra
    rule-1 edges; no lower PEP clip; its AEP/PEP. Its rules see ``default_speed`` in the
    ×12-rescaled body-model units; here ``velocity_scale`` converts the commanded body speed in
    m/s to that unit (v_body ≈ 2.2 × default_speed, reference notes §1.7). Every constant beside
    the reference's value: ``docs/hector2021.md``.
    """
    r = _rules_seed2013()
    rule1 = -0.2 * legs.IPSI_POST_TO_ANT - 0.13 * (legs.CONTRA * (legs.SEGMENT != 1)[:, None])
    rule1 += -0.13 * legs.IPSI_ANT_TO_POST * (legs.SEGMENT == 1)[:, None]  # ML→HL, MR→HR
    rule1 += -0.065 * legs.IPSI_ANT_TO_POST * (legs.SEGMENT == 0)[:, None]  # FL→ML, FR→MR
    ipsi3 = legs.IPSI_ANT_TO_POST * np.array([0.045, 0.06, 0.0])[legs.SEGMENT][:, None]
    r.update(
        velocity_scale=np.array(1.0 / 2.2),
        r1_swing_shift=rule1,
        r1_delay_break=np.array(0.03),
        # delay = 0.2 − 18 (v − 0.03) above 0.03, 0.2 − 6 (v − 0.03) below; clipped to [0, 0.4].
        r1_delay_fast=np.array([0.2 + 18 * 0.03, 18.0]),
        r1_delay_slow=np.array([0.2 + 6 * 0.03, 6.0]),
        r1_delay_max=np.array(0.4),
        r2_start=np.array(0.37),
        r3_shift=ipsi3 + _segment_contra(0.1, 0.0, 0.1 / 3),
        r3_ipsi_sigmoid=np.array([0.0, 15.0, 0.37]),
        r3_ipsi_linear=np.array([0.236, 2.0]),
        r3_ipsi_slow=np.array([0.01, 0.079, 4.0]),
        r3_contra_linear=np.array([0.5, 6.0]),
        r3_window=np.array([0.05, 0.03]),
        r3_window_placement=np.array(0.0),
        pep_min_length=np.array(0.05),
        pep_max_backshift=np.array(1e3),  # no lower clip
    )
    r["gain"][3] = 0.0  # rule 4 exists in Hector's code but is inactive
    r["gain"][4] = 0.0  # rules 5 and 6 are not implemented there
    r["gain"][5] = 0.0
    s = _swing_seed2013()
    # Hector AEP/PEP in leg coordinates (reference notes §1.5): front 0.12/−0.04, middle
    # 0.08/−0.08, hind 0.00/−0.16 (0.16 m steps), taken relative to each coxa.
    aep = legs.COXA_POSITIONS[:, 0] + np.array([0.12, 0.08, 0.0])[legs.SEGMENT]
    pep = legs.COXA_POSITIONS[:, 0] + np.array([-0.04, -0.08, -0.16])[legs.SEGMENT]
    s.update(aep_x_fw=aep, pep_x_fw=pep, aep_x_bw=pep, pep_x_bw=aep, foot_y=legs.SIDE * 0.313)
    params = _base(r, s, min_swing=0.0, velocity=velocity)
    w, bias, tau = primitives.hector_network()
    network = params.motivation.replace(
        weights=w,
        bias=bias,
        tau=tau,
        sensor_gain=np.array(1.0),
        sensor_weights=primitives.HECTOR_SENSOR_WEIGHTS.copy(),
        unit_dynamics=np.array(1.0),
        starter_window=np.array(0.2),
        primitive_gating=np.array(1.0),
    )
    return T.as_array_tree(params.replace(motivation=network))


def _tuned_2013(velocity: float = 0.3) -> T.Params:
    """The first tuned preset (before the rule-2 change of ``tuned``); ``tuned_mjx`` builds on it.

    The seed's contralateral influences (rule 2 +0.02, rule 3 0.03/0/0.01) are too weak for a
    tripod: without more, contralateral partners drift in and out of phase at high speed. One
    rule change, taken from the public Hector Walknet (``rule1_toNeighbor``, reference notes
    §1.4): rule 1 also acts between the two front legs and between the two hind legs
    (−0.13 m while the partner swings). Everything else stays within what the issue lets us tune:

    * Swing-net 1 gains 12 → 18 /s and velocity limit 6 → 6.25 rad/s (swing ≈ 0.24 s instead of
      0.3 s);
    * the middle legs' stance 0.30 → 0.34 m (AEP/PEP ±0.17 m) and the front legs' stance centred
      0.065 m (was 0.05 m) ahead of the coxa (AEP/PEP placement);
    * the kinematic body model moves faster with fewer legs on the ground
      (``leg_speed_coupling`` 0.67, reference notes §1.7);
    * velocity range 0.05–0.75 m/s.

    The choice came from a hill-climb on these knobs, scored on two independent sets of start
    postures and validated on two further sets (README, "Presets").
    """
    params = seed2013(velocity)
    r1 = -0.20 * legs.IPSI_POST_TO_ANT - 0.13 * legs.CONTRA * (legs.SEGMENT != 1)[:, None]
    centre = legs.COXA_POSITIONS[:, 0] + np.array([0.065, 0.0, -0.06])[legs.SEGMENT]
    half = np.array([0.15, 0.17, 0.15])[legs.SEGMENT]
    swing = params.swing.replace(
        gain=np.array([18.0, 18.0, 18.0]),
        max_speed=np.array(6.25),
        aep_x_fw=centre + half,
        pep_x_fw=centre - half,
        aep_x_bw=centre - half,
        pep_x_bw=centre + half,
    )
    params = params.replace(
        rules=params.rules.replace(r1_swing_shift=r1),
        swing=swing,
        stance=params.stance.replace(leg_speed_coupling=np.array(0.67)),
    )
    return T.as_array_tree(params)


def tuned(velocity: float = 0.3) -> T.Params:
    """seed2013 plus the smallest change found to meet every gait-continuum target (README).

    Two rule changes and the tuning the issue allows:

    * rule 1 also acts between the two front legs and between the two hind legs (−0.13 m while
      the partner swings; Hector's ``rule1_toNeighbor``, reference notes §1.4): the seed's
      contralateral influences alone are too weak to hold partners in anti-phase at high speed;
    * rule 2's ipsilateral shift 0.08 → 0.14 m, its window 0.27–0.32 s → 0.25–0.30 s after the
      sender's stance onset, and rule 1's stance-phase part (−0.05 m within ``delay_1b``) off, so
      that the rule-2 window no longer overlaps rule 1's opposite shift. With the seed's capture
      range (0.08 m of a 0.30–0.34 m stance) the slow wave settles, from most start postures, into
      a crossed wave (R3→L2→L1, L3→R2→R1) whose delay 3-1 grows with the period (≈ 0.6 T); with
      0.14 m rule 2 captures the anterior leg after each posterior touchdown and the ipsilateral
      metachronal wave emerges from nearly every start posture tried (one of 4 at 0.05 m/s keeps
      a 2 s delay): the median delay 3-1 stays at 1.0 s from periods of 7.3 s down to 1.7 s
      (seed Fig. 6);
    * everything of ``_tuned_2013``: Swing-net 1 gains 12 → 18 /s and 6.25 rad/s velocity limit
      (swing ≈ 0.22 s); middle stance 0.34 m; front stance centred 0.065 m ahead of the coxa; the
      kinematic body model moves faster with fewer legs on the ground (``leg_speed_coupling``
      0.67, reference notes §1.7); velocities 0.05–0.75 m/s.

    The rule-2 change came from a search scored exactly as ``tests/test_continuum.py`` scores a
    preset (``sweeps/research/tune_continuum.py``, start postures of seed 0) and was validated on
    two independent sets of start postures (seeds 1 and 2).
    """
    params = _tuned_2013(velocity)
    r2 = np.where(legs.IPSI_POST_TO_ANT > 0, 0.14, np.asarray(params.rules.r2_shift))
    rules = params.rules.replace(
        r2_shift=r2, r2_start=np.array(0.25), r1_stance_ratio=np.array(0.0)
    )
    return T.as_array_tree(params.replace(rules=rules))


def tuned_coupled(velocity: float = 0.3) -> T.Params:
    """``tuned`` with stronger and wider coordination couplings: converges from random starts.

    From random leg configurations ``tuned`` reaches its stable pattern within 5 steps in only
    73 % of runs (scenario ``random-start``): its rules act as narrow captures, and the left-right
    phase has almost no restoring force near anti-phase. Six changes: four from the literature
    or the public Hector code, two (the rule-3 window, contralateral rule 2) widened beyond any
    source by ``sweeps/research/random_start_levers.py`` (scored on random starts, validated on
    independent draws with every ``tests/test_continuum.py`` check):

    * rule 1 between every intrasegmental pair, the middle legs too (−0.13 m while the partner
      swings; Cruse et al. 1995 let rules 1 and 2 act between all contralateral neighbours,
      Dürr 2005 J Exp Biol 208:2253 measured rule 1 there);
    * Hector's further rule-1 edges, middle → hind −0.13 m and front → middle −0.065 m
      (reference notes §1.4);
    * rule 3's ipsilateral window 0.03 → 0.07 m (Hector's ``active_distance`` is 0.05 m);
    * rule 2's contralateral shift 0.02 → 0.05 m;
    * contralateral rule 3 only up to 0.3 m/s (neuroWalknet switches its rule 3c off at speed);
    * a 0.21 s minimum swing (contact ignored in the first 20 steps after the swing onset's step,
      as Hector's 0.2 s swing starter; ``tuned``: 0.1 s).

    It keeps the rule-2 window it was found and validated with: 0.25–0.31 s, i.e. steps 25 … 30
    (``r2_duration`` 0.06 s; ``tuned``: 0.05 s, steps 25 … 29). Both were what the float32 clock
    gave for "0.25–0.30 s" and "0.2 s" (it kept the window open one step long and ignored contact
    in swing steps 1 … 20); on the exact step clock (``clock.py``) the 0.05 s window with a 0.2 s
    minimum swing moves the delay 3-1 at 0.24 m/s from 0.598 to 0.600 of the period, across the
    ``tests/test_continuum.py`` bound (< 0.6), and each alone to 0.601 / 0.602.

    Everything else is ``tuned``. The middle-leg influence's trigger window is rule 3's
    ipsilateral window, so it widens with it.
    """
    params = tuned(velocity)
    r = params.rules
    contra = np.asarray(legs.CONTRA)
    ant_post = np.asarray(legs.IPSI_ANT_TO_POST)
    r1 = -0.20 * legs.IPSI_POST_TO_ANT - 0.13 * contra
    r1 = r1 - ant_post * np.array([0.065, 0.13, 0.0])[legs.SEGMENT][:, None]
    r2 = np.where(contra > 0, 0.05, np.asarray(r.r2_shift))
    rules = r.replace(
        r1_swing_shift=r1,
        r2_shift=r2,
        r3_window=np.array([0.07, np.asarray(r.r3_window)[1]]),
        r3_contra_max_speed=np.array(0.3),
        r2_duration=np.array(0.06),
    )
    motivation = params.motivation.replace(min_swing_time=np.array(0.21))
    return T.as_array_tree(params.replace(rules=rules, motivation=motivation))


def tuned_mjx(velocity: float = 0.3) -> T.Params:
    """The first tuned preset (``_tuned_2013``, without ``tuned``'s rule-2 change) for the MJX
    (physics) body; all MJX results in ``results/`` use it. Every difference from it:

    * ``stance.leg_speed_coupling`` 0.67 → 0: the commanded body speed does not jump with the
      number of stance legs. On the kinematic body that coupling is Walknet's body model; on a
      physical body it commands a 0.5–0.875·v step every time a leg lifts or lands, and the
      resulting accelerations (±5 m/s² at 0.75 m/s) pitch the body and unload the front legs.
      The measured speed then equals the command (tuned's is up to 30 % below it at low speed).
    * posture adaptation after amputation (``posture.py``; the identity for the intact body, so
      the intact results are those without it, bit for bit): the remaining legs' step ranges
      move toward a lost leg, as insects' do (Wendler 1964; Graham 1977: after a hind-leg loss
      the ipsilateral middle leg steps further back). A lost hind leg moves the ipsilateral
      middle leg 15 cm and the contralateral hind leg 12 cm rearward, every other remaining leg
      6 cm, and the ipsilateral front and middle feet 4 cm outward; a lost front leg moves the
      ipsilateral middle leg 14 cm and the contralateral front and middle legs 6 cm forward; a
      lost middle leg moves its ipsilateral front leg 4 cm back and its hind leg 4 cm forward.
      Several losses add up; positions are clipped into the legs' reach. Without it the MJX
      hexapod never walks after a hind-leg loss at 0.25–0.4 m/s (``results/mjx_amputation/``:
      the centre of mass leaves the support polygon whenever the ipsilateral middle leg swings,
      and the body tips over the missing corner). The directions follow the literature and the
      support polygon; the sizes are this package's choice (variants on CPU, then the GPU
      matrix of ``sweeps/mjx_amputation.py``).

    Same velocity range as ``tuned`` (0.05–0.75 m/s): the tripod (TCS ≥ 0.6) needs ≈ 0.7 m/s
    with these rules on either body.
    """
    params = _tuned_2013(velocity)
    rear = {"ipsi_front": -0.06, "contra_front": -0.06, "contra_middle": -0.06}
    shift_x = posture.role_matrix(
        front={"ipsi_middle": 0.14, "contra_front": 0.06, "contra_middle": 0.06},
        middle={"ipsi_front": -0.04, "ipsi_hind": 0.04},
        hind=rear | {"ipsi_middle": -0.15, "contra_hind": -0.12},
    )
    shift_y = posture.role_matrix(hind={"ipsi_front": 0.04, "ipsi_middle": 0.04})
    params = params.replace(
        stance=params.stance.replace(leg_speed_coupling=np.array(0.0)),
        swing=params.swing.replace(amputation_shift_x=shift_x, amputation_shift_y=shift_y),
    )
    return T.as_array_tree(params)


def get_preset(name: str, velocity: float | None = None) -> T.Params:
    """Params of a named preset. Raises ValueError listing the presets for an unknown name."""
    makers = {
        "seed2013": seed2013,
        "hector2021": hector2021,
        "tuned": tuned,
        "tuned_coupled": tuned_coupled,
        "tuned_mjx": tuned_mjx,
    }
    if name not in makers:
        raise ValueError(f"unknown preset {name!r}; presets are {', '.join(PRESETS)}")
    params = makers[name]()
    if velocity is not None:
        params = params.replace(velocity=np.float32(velocity) + 0 * params.velocity)
    return params
