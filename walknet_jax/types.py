"""The one vocabulary of walknet_jax: Params, Config, Sensors, Commands, controller State.

Three kinds of objects, never mixed (DESIGN §3):

* **Params** — every leaf a ``jax.Array`` (sweepable along a batch axis, differentiable).
* **Config** — frozen, hashable, static (which body, which Swing-net, time step, horizon).
* **State** — the scan carry (controller state here; body states live in ``bodies/``).

Shapes are for one hexapod; a sweep adds leading batch axes. Units are SI (m, s, rad, N).
Sender→receiver matrices are indexed ``[sender, receiver]`` in leg order ``L1 L2 L3 R1 R2 R3``.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import jax
import jax.numpy as jnp

from walknet_jax.struct import PyTreeNode

Array = jax.Array

# Motivation-unit indices (seed Sect. 3.3). Global units first, then ten units per leg: the
# seed's five (leg, swing, stance, Target-net fw / bw) and the public Hector Walknet's four
# motor-primitive units and its swing starter (``primitives.py``, reference notes §1.3).
WALK, STAND, FORWARD, BACKWARD = 0, 1, 2, 3
N_GLOBAL_UNITS = 4
LEG_UNIT_KINDS = (
    "leg",
    "swing",
    "stance",
    "target_fw",
    "target_bw",
    "swing_to_front",
    "swing_to_back",
    "stance_to_back",
    "stance_to_front",
    "swing_starter",
)
LEG, SWING, STANCE, TARGET_FW, TARGET_BW = range(5)
SWING_TO_FRONT, SWING_TO_BACK, STANCE_TO_BACK, STANCE_TO_FRONT, SWING_STARTER = range(5, 10)
N_UNITS = N_GLOBAL_UNITS + 6 * len(LEG_UNIT_KINDS)
#: Units of the seed's network (global and the first five kinds per leg): the whole network of
#: a controller compiled without the primitive units (``Config.primitive_units = False``).
N_BASE_UNITS = N_GLOBAL_UNITS + 6 * 5
#: Coordination channels, one motivation unit each per (rule, sender, receiver) (seed Sect. 3.3).
RULE_NAMES = ("rule1", "rule2", "rule3", "rule4", "rule5", "middle_leg")
N_RULES = len(RULE_NAMES)


def leg_unit(kind: int, leg: int) -> int:
    """Index of leg ``leg``'s unit of kind ``kind`` in the motivation-unit vector."""
    return N_GLOBAL_UNITS + kind * 6 + leg


def n_units(cfg: Config | None) -> int:
    """Length of the motivation-unit vector a Config carries (``N_UNITS`` or ``N_BASE_UNITS``)."""
    return N_BASE_UNITS if cfg is not None and cfg.primitive_units is False else N_UNITS


class MotivationParams(PyTreeNode):
    """Motivation-unit network (seed Sect. 3.3, DESIGN §4.2).

    Unit i: ``a_i ← a_i + r_i (bias_i + Σ_j W_ij o_j + input_i − a_i)``, ``o = clip(a, 0, 1)``,
    ``r_i = min(dt/τ_i, 1)`` (low-pass) or 1 (instantaneous: no memory), see ``unit_dynamics``.

    Attributes:
        weights: (N_UNITS, N_UNITS) ``W[target, source]`` (dimensionless).
        bias: (N_UNITS,) constant drive.
        tau: (N_UNITS,) time constants, s.
        sensor_gain: () gain of the PEP / ground-contact sensor inputs into swing and stance units.
        channel_tau: () time constant of the coordination-channel units, s.
        min_swing_time: () a swing lasts at least this long: ground contact is ignored in its
            first ``clock.steps(min_swing_time)`` control steps (0.2 s: 20 steps), s; 0 = never.
        sensor_weights: (2, 2) ``[sensor, unit]`` weights of the PEP sensor (row 0) and ground
            contact (row 1) into the swing (column 0) and stance (column 1) units, multiplied by
            ``sensor_gain`` (seed presets ``[[2, −2], [−1, 1]]``; Hector ``[[6.75, −6.75],
            [0, 2.25]]``).
        unit_dynamics: () 0 = low-pass, each unit with its ``tau`` (and the channel units with
            ``channel_tau``); 1 = instantaneous, as the public Hector Walknet's units: a unit's
            activation is ``bias + Σ W o`` of the last step's outputs plus this step's sensor
            inputs, no memory (the rate ``min(dt/τ, 1)`` = 1); in between a blend of the two.
        starter_window: () the swing-starter units (``primitives.py``) are on in the first
            ``steps(starter_window)`` steps after a swing onset's step, s (Hector 0.2); they act
            only through their weights (0 in the seed's network).
        primitive_gating: () 0 = Swing-net and Stance-net are multiplied by the swing and stance
            unit outputs (seed Sect. 3.3); 1 = each runs while one of its motor-primitive units
            (swing_to_front / swing_to_back, stance_to_back / stance_to_front) is above 0.5
            (Hector, ``primitives.py``).
    """

    weights: Array
    bias: Array
    tau: Array
    sensor_gain: Array
    channel_tau: Array
    min_swing_time: Array
    sensor_weights: Array
    unit_dynamics: Array
    starter_window: Array
    primitive_gating: Array


class RuleParams(PyTreeNode):
    """Coordination rules 1–5 and the middle-leg influence (seed Sect. 3.2, DESIGN §4.3).

    Shift matrices are (6, 6) ``[sender, receiver]`` PEP shifts in m (> 0: earlier lift-off);
    zero where the rule connects no pair. ``gain`` scales each rule as a whole.

    Attributes:
        gain: (N_RULES,) multipliers of rule 1, 2, 3, 4, 5 and the middle-leg influence.
        velocity_scale: () the rules see ``v_rule = velocity_scale · |v|`` (1 in seed2013).
        r1_swing_shift: (6, 6) shift while the sender swings (−0.20 m ipsi post→ant).
        r1_stance_ratio: () fraction of the swing shift applied within delay_1b after stance onset.
        r1_delay_break: () velocity where delay_1b switches formula, m/s (0.4).
        r1_delay_fast: (2,) intercept, slope of ``delay_1b = a − b·v`` for v ≥ break (0.8, 1.5).
        r1_delay_slow: (2,) intercept, slope for v < break (0.4, 0.5).
        r1_delay_max: () upper clip of delay_1b, s (0.27).
        r2_shift: (6, 6) shift in the rule-2 window (+0.08 ipsi, +0.02 contra), m.
        r2_start: () window start after the sender's stance onset, s (0.27).
        r2_duration: () window length, s (0.05).
        r3_shift: (6, 6) rule-3 displacement (0.125 ipsi; contra 0.03/0/0.01 by segment), m.
        r3_is_ipsi: (6, 6) 1 on ipsilateral rule-3 edges, 0 on contralateral ones.
        r3_ipsi_sigmoid: (3,) weight s, slope k, midpoint v0 of the sigmoid threshold form:
            ``thr_ipsi = L·[s/(1+exp(−k(v−v0))) + (1−s)(c0 + c1 v)]`` (seed: 1, 15, 0.37).
        r3_ipsi_linear: (2,) c0, c1 of the linear form (Hector: 0.236, 2).
            For a rule velocity ``v ≤ r3_ipsi_slow[0]`` the linear form is
            ``r3_ipsi_slow[1] + r3_ipsi_slow[2]·v`` instead.
        r3_contra_linear: (2,) ``thr_contra = L·(c0 + c1 v)`` (seed: 0.5, 0.5).
        r3_window: (2,) window width ipsi, contra, m (seed: 0.03, 0.03).
        r3_window_placement: () 0: window [thr − w, thr]; 1: [thr, thr + w] (DESIGN §4.3).
        r3_contra_max_speed: () contralateral rule 3 acts only while the rule velocity is at
            most this, m/s (seed: no limit, 1e3; neuroWalknet switches its rule 3c off at speed).
        r4_weight: (6, 6) Target-net edges (ipsi ant→post), dimensionless.
        r4_max_offset: () largest AEP displacement rule 4 may cause, m.
        r5_pep_gain: () PEP shift per unit of relative load excess (< 0 shifts back), m.
        r5_coactivation: (6, 6) weight of a neighbour's supra-threshold load in the local signal.
        r5_threshold: () relative load above which a neighbour's load is passed on.
        middle_shift: (6, 6) hind→front shift while the hind leg swings or is in the early part
            of its stance (farther than ``middle_threshold`` ahead of its PEP), gated by missing
            middle load (seed Sect. 4.2), m.
        middle_trigger_shift: (6, 6) hind→front shift while the hind leg's stance position is in
            the window ``[thr − r3_window[0], thr]`` below that threshold (front lift-off), m.
        middle_threshold: (2,) c0, c1 of ``thr = |AEP − PEP|·(c0 + c1·v)``, the hind leg's
            distance still ahead of its PEP (v: rule velocity, m/s; the form of the seed's
            contralateral rule-3 threshold).
        pep_min_length: () PEP threshold ≤ AEP − this (minimum step), m.
        pep_max_backshift: () PEP threshold ≥ PEP − this (workspace limit), m.
        pep_jitter: () step-to-step variability: standard deviation of a random offset of each
            leg's PEP threshold, drawn anew at each of its stance onsets (``pep.py``), m;
            0 = deterministic.
        channel_inhibition: (N_RULES,) external inhibitory input to each rule's coordination-
            channel units (seed Sect. 3.3: channels "can be modulated (e.g., during curve
            walking)"; ≥ 1 silences the rule through its units, e.g. rule 4 in curves), 0 = none.
        r3_ipsi_slow: (3,) v_break (m/s, rule velocity), c0, c1 of the slow branch of the linear
            ipsilateral rule-3 threshold (Hector: 0.01, 0.079, 4); v_break < 0 = no branch.
    """

    gain: Array
    velocity_scale: Array
    r1_swing_shift: Array
    r1_stance_ratio: Array
    r1_delay_break: Array
    r1_delay_fast: Array
    r1_delay_slow: Array
    r1_delay_max: Array
    r2_shift: Array
    r2_start: Array
    r2_duration: Array
    r3_shift: Array
    r3_is_ipsi: Array
    r3_ipsi_sigmoid: Array
    r3_ipsi_linear: Array
    r3_contra_linear: Array
    r3_window: Array
    r3_window_placement: Array
    r3_contra_max_speed: Array
    r4_weight: Array
    r4_max_offset: Array
    r5_pep_gain: Array
    r5_coactivation: Array
    r5_threshold: Array
    middle_shift: Array
    middle_trigger_shift: Array
    middle_threshold: Array
    pep_min_length: Array
    pep_max_backshift: Array
    pep_jitter: Array
    channel_inhibition: Array
    r3_ipsi_slow: Array


class SwingParams(PyTreeNode):
    """Swing-nets 1–3 (seed Sect. 3.1) and the Target-net memories.

    Attributes:
        gain: (3,) proportional gains of the α, β, γ controllers, 1/s.
        max_speed: () joint-velocity saturation, rad/s.
        crosstalk: () Swing-net 1: β velocity per unit of α protraction velocity.
        lift: () Swing-net 2/3: peak offset of the β reference produced by the lift element, rad.
        lift_tau: (2,) Swing-net 2: fast and slow time constants of the antagonistic β element;
            Swing-net 3: ``lift_tau[1]`` is the high-pass time constant, s.
        target_depth: () the swing target lies this far below the ground, m (ensures touchdown).
        aep_x_fw, pep_x_fw: (6,) forward-walking AEP / PEP x, body frame, m.
        aep_x_bw, pep_x_bw: (6,) backward-walking AEP / PEP x, body frame, m.
        foot_y: (6,) lateral foot position of the default posture, body frame, m.
        amputation_shift_x: (6, 6) ``[missing, receiver]`` posture adaptation after amputation
            (``posture.py``): a missing leg shifts each remaining leg's AEP and PEP (both
            walking directions) by this along the body axis, m (> 0 forward); 0 = none.
        amputation_shift_y: (6, 6) ``[missing, receiver]``: and its lateral foot position by
            this away from the body midline, m; 0 = none.
    """

    gain: Array
    max_speed: Array
    crosstalk: Array
    lift: Array
    lift_tau: Array
    target_depth: Array
    aep_x_fw: Array
    pep_x_fw: Array
    aep_x_bw: Array
    pep_x_bw: Array
    foot_y: Array
    amputation_shift_x: Array
    amputation_shift_y: Array


class SwingReflexParams(PyTreeNode):
    """Searching and the levator reflex, expansions of Swing-net (seed Sect. 3.1, 4.2;
    ``swing_reflexes.py``). Both are off in the presets (gain 0) and neutral on flat ground.

    Attributes:
        search_gain: () 0 = off, 1 = on: a swing still without ground contact after
            ``search_delay`` (the foot has reached its target above a hole) keeps extending the
            leg downward with a forward–backward search loop until it touches ground
            (Dürr 2001; Bläsing 2006).
        search_delay: () swing time after which an unfinished swing starts searching, s.
        search_speed: () downward speed of the search target, m/s.
        search_depth: () largest extra depth of the search target below the swing target, m.
        search_amplitude: () x amplitude of the search loop, m.
        search_frequency: () frequency of the search loop, Hz.
        levator_gain: () 0 = off, 1 = on: a foot contact during swing while the foot is still
            more than ``levator_distance`` behind its swing target is a stimulus at the front
            of the leg (an obstacle), not ground: the leg is briefly retracted and lifted, then
            the swing resumes (Levator reflex, seed Sect. 4.2; Cruse et al. 1998).
        levator_distance: () a swing contact this far (or more) short of the target x is an
            obstacle, m.
        levator_retract: () the foot retracts this far behind the point of contact, m.
        levator_lift: () and is lifted this far above the height of the contact, m.
        levator_duration: () duration of the retract-and-lift movement, s.
        levator_clearance: () the lifted height is kept until the foot is this far past the
            point of contact, m.
    """

    search_gain: Array
    search_delay: Array
    search_speed: Array
    search_depth: Array
    search_amplitude: Array
    search_frequency: Array
    levator_gain: Array
    levator_distance: Array
    levator_retract: Array
    levator_lift: Array
    levator_duration: Array
    levator_clearance: Array


class StanceParams(PyTreeNode):
    """Stance-net and height control (seed Sect. 3.1).

    Attributes:
        body_height: () desired height of the body origin above ground, m.
        height_gain: () negative-feedback gain of height control, 1/s.
        leg_speed_coupling: () kinematic body speed factor per missing stance leg (Walknet's body
            model moves slower with more legs on the ground; reference notes §1.7); 0 = constant.
        velocity_feedback: () MJX body: positive velocity feedback gain of α and γ.
        propulsion_gain: () MJX body: gain of the propulsive velocity command.
    """

    body_height: Array
    height_gain: Array
    leg_speed_coupling: Array
    velocity_feedback: Array
    propulsion_gain: Array


class Rule6Params(PyTreeNode):
    """Rule 6, the treading-on-tarsus reflex (Graham 1979; seed Sect. 4.2; ``rule6.py``).

    Attributes:
        gain: () 0 = rule off (the presets), 1 = on; multiplies the channel output.
        edges: (6, 6) ``[sender, receiver]`` whose tarsus elicits whose reflex (ipsilateral
            anterior → posterior: L1→L2, L2→L3, R1→R2, R2→R3), dimensionless.
        radius: () the receiver's foot within this horizontal distance of the sender's foot at
            the end of its swing treads on the sender's tarsus, m.
        step_length: () length of the short step away (opposite to the walking direction),
            relative to the ground, m.
        lift_scale: () lift of the TOT step relative to a swing from rest (Swing-net 2/3).
        drive: () strength of the TOT pulse into the receiver's swing (+) and stance (−) units.
        pulse_duration: () length of that pulse, s.
        max_duration: () a TOT step still in the air after this long gives up: the swing goes
            on to the normal swing target (a guard against unreachable targets), s.
        stimulus: (6,) external tactile stimulus on each leg's tarsus (an experimenter's
            brush, Schmitz and Hassfeld 1989), 0..1.
        stimulus_window: (2,) start and end of the external stimulus, s.
    """

    gain: Array
    edges: Array
    radius: Array
    step_length: Array
    lift_scale: Array
    drive: Array
    pulse_duration: Array
    max_duration: Array
    stimulus: Array
    stimulus_window: Array


class Params(PyTreeNode):
    """Every sweepable / differentiable number of one hexapod.

    Attributes:
        velocity: () commanded walking velocity, m/s (< 0: backward).
        yaw_rate: () commanded turning rate, rad/s (curve walking).
        leg_mask: (6,) 1 = leg present, 0 = amputated.
        start_phase: (6,) initial position of each foot along its stance, 0 = AEP, 1 = PEP.
        swing_reflex: searching and levator reflex (``SwingReflexParams``).
        motivation, rules, swing, stance, rule6: see their classes.
    """

    velocity: Array
    yaw_rate: Array
    leg_mask: Array
    start_phase: Array
    motivation: MotivationParams
    rules: RuleParams
    swing: SwingParams
    swing_reflex: SwingReflexParams
    stance: StanceParams
    rule6: Rule6Params


@dataclasses.dataclass(frozen=True)
class Config:
    """Static configuration (hashable; changing it recompiles).

    Attributes:
        body: ``'kinematic'`` or ``'mjx'``.
        swing_net: 1, 2 or 3 (seed Sect. 3.1).
        ctrl_dt: controller period, s (100 Hz as Walknet on Hector).
        duration: simulated time of a rollout, s.
        record_stride: record every n-th control step.
        n_substeps: physics steps per control step (MJX body).
        impl: MJX implementation, ``'jax'`` or ``'warp'``.
        soft: use the smooth relaxation (fitting, DESIGN §7).
        tau_soft: temperature of the smooth relaxation, in units of each gate's natural scale.
        terrain: MJX body: ``()`` = flat floor (``models/hexapod.xml``), else a terrain spec
            ``(kind, *numbers)`` of ``walknet_jax.bodies.terrain`` (a hole, a bar …) built into a
            variant of the same model.
        rule_edges: coordination channels carried, sorted ``(rule, sender, receiver)``
            triples; ``None`` = every one, ``channels.ALL_EDGES`` (216). The state's
            ``channel`` is (E,) over the list (``channels.py``). ``rollout``/``rollout_batch``
            set it from the Params (``specialize.py``).
        motivation_connections: ``None`` = the motivation network's ``W @ o`` dense, else
            sorted ``(target, source)`` pairs holding every non-zero weight (set from the
            Params by ``specialize.py``).
        motivation_weights: ``None``, or the weights of ``motivation_connections`` (one float
            each, same order) where every configuration of the batch has the same network:
            ``W @ o`` is then a product with a constant matrix (a single matrix product over
            the batch; set by ``specialize.py`` on the CPU backend).
        rule6: rule 6 compiled in (``None``/``True``) or out (``False``, valid only with
            ``Rule6Params.gain`` 0; ``specialize.py`` sets it so for such Params).
        swing_reflexes: searching and the levator reflex compiled in (``None``/``True``) or out
            (``False``, valid only with both gains 0; set so by ``specialize.py``).
        pep_jitter: the step-to-step PEP jitter (``RuleParams.pep_jitter``) compiled in
            (``None``/``True``) or out (``False``, valid only with ``pep_jitter`` 0; set so by
            ``specialize.py``).
        primitive_units: the motor-primitive and swing-starter units (``primitives.py``)
            compiled in (``None``/``True``: ``N_UNITS`` units) or out (``False``: the seed's
            ``N_BASE_UNITS``, valid only where no weight reaches them and
            ``primitive_gating`` is 0; set so by ``specialize.py``).
    """

    body: Literal["kinematic", "mjx"] = "kinematic"
    swing_net: Literal[1, 2, 3] = 1
    ctrl_dt: float = 0.01
    duration: float = 20.0
    record_stride: int = 1
    n_substeps: int = 5
    impl: Literal["jax", "warp"] = "jax"
    soft: bool = False
    tau_soft: float = 0.05
    terrain: tuple = ()
    rule_edges: tuple | None = None
    motivation_connections: tuple | None = None
    motivation_weights: tuple | None = None
    rule6: bool | None = None
    swing_reflexes: bool | None = None
    pep_jitter: bool | None = None
    primitive_units: bool | None = None
    straight_through: bool = False

    def __post_init__(self) -> None:
        if self.body not in ("kinematic", "mjx"):
            raise ValueError(f"Config.body must be 'kinematic' or 'mjx', got {self.body!r}")
        if self.swing_net not in (1, 2, 3):
            raise ValueError(f"Config.swing_net must be 1, 2 or 3, got {self.swing_net!r}")
        if not (self.ctrl_dt > 0):
            raise ValueError(f"Config.ctrl_dt must be > 0 s, got {self.ctrl_dt}")
        if not (self.duration > 0):
            raise ValueError(f"Config.duration must be > 0 s, got {self.duration}")
        if self.record_stride < 1 or self.n_substeps < 1:
            raise ValueError("Config.record_stride and Config.n_substeps must be ≥ 1")
        if self.impl not in ("jax", "warp"):
            raise ValueError(f"Config.impl must be 'jax' or 'warp', got {self.impl!r}")
        if self.rule_edges is not None and not all(
            isinstance(e, tuple) and len(e) == 3 and 0 <= e[0] < N_RULES and 0 <= min(e[1:])
            and max(e[1:]) < 6 for e in self.rule_edges
        ):  # fmt: skip
            raise ValueError("Config.rule_edges must be (rule, sender, receiver) triples")
        if self.motivation_weights is not None and (
            self.motivation_connections is None
            or len(self.motivation_weights) != len(self.motivation_connections)
        ):
            raise ValueError(
                "Config.motivation_weights needs motivation_connections of the same length"
            )

    @property
    def n_steps(self) -> int:
        """Number of control steps of a rollout."""
        return round(self.duration / self.ctrl_dt)

    def replace(self, **changes) -> Config:
        return dataclasses.replace(self, **changes)


class Sensors(PyTreeNode):
    """What a body reports to the controller at one control step.

    Attributes:
        joint_angles: (6, 3) α, β, γ, rad.
        joint_velocities: (6, 3) rad/s.
        foot_positions: (6, 3) feet in the body frame, m.
        contact: (6,) ground contact, 0..1.
        load: (6,) analog load: foot normal force, N (kinematic body: static estimate).
        body_velocity: (3,) forward, lateral velocity (m/s) and yaw rate (rad/s), body frame.
        body_height: () height of the body origin above ground, m.
        time: () simulated time, s: the body's int32 step count times ``ctrl_dt``
            (``clock.seconds``).
    """

    joint_angles: Array
    joint_velocities: Array
    foot_positions: Array
    contact: Array
    load: Array
    body_velocity: Array
    body_height: Array
    time: Array


class Commands(PyTreeNode):
    """What the controller sends to a body.

    Attributes:
        joint_velocities: (6, 3) desired joint velocities, rad/s (sum of the gated Swing-net and
            Stance-net outputs, as Walknet sums its motor primitives).
        swing: (6,) swing motivation output, 0..1.
        stance: (6,) stance motivation output, 0..1.
        body_velocity: (2,) commanded forward velocity (m/s) and yaw rate (rad/s) — the pull of
            the kinematic body model.
    """

    joint_velocities: Array
    swing: Array
    stance: Array
    body_velocity: Array


class Rule6State(PyTreeNode):
    """Scan carry of rule 6, the treading-on-tarsus reflex (``rule6.py``).

    Attributes:
        channel: (6, 6) rule-6 coordination-channel unit activations ``[sender, receiver]``.
        active: (6,) 1 from the trigger until the end of the leg's TOT step.
        target: (6,) x target of the TOT step, body frame, m.
        timer: (6,) int32 control steps since the last trigger (``clock.py``).
    """

    channel: Array
    active: Array
    target: Array
    timer: Array


class SwingReflexState(PyTreeNode):
    """Scan carry of the levator reflex (``swing_reflexes.py``).

    Attributes:
        active: (6,) 1 from a levator-reflex trigger until the end of the leg's swing.
        timer: (6,) int32 control steps since the last trigger (``clock.py``).
        obstacle_x: (6,) x of the point of contact, body frame (moves back as the body walks), m.
        lift_z: (6,) z the lifted foot is held at until it has passed the obstacle, body frame, m.
        contact: (6,) ground contact of the last step (a reflex needs a contact's onset).
    """

    active: Array
    timer: Array
    obstacle_x: Array
    lift_z: Array
    contact: Array


class ControllerState(PyTreeNode):
    """Scan carry of the controller for one hexapod.

    Attributes:
        activation: (n,) motivation-unit activations, ``n = n_units(cfg)``.
        channel: (E,) coordination-channel unit activations, one per edge of the Config's
            list (``channels.edges_of``; ``channels.as_table``: as ``[rule, sender, receiver]``).
        swinging: (6,) 1.0 while the leg is in its swing state (swing output > stance output).
        time_in_state: (6,) int32 control steps since the last swing or stance onset, 0 in the
            step of the onset (``clock.py``; a float count in ``relax.py``'s soft loop).
        pep_shift: (6,) PEP shift computed last step (seen by the PEP sensor one step later), m.
        aep_target: (6,) current swing target x (Target-net), m.
        lift_state: (6, 2) Swing-net 2/3 filter states.
        swing_reflex: levator-reflex state.
        rule6: treading-on-tarsus reflex state.
        noise_key: (2,) uint32 PRNG key of the PEP jitter (``pep.jitter``), advanced each step.
        pep_offset: (6,) current random PEP offset of each leg, m (0 without jitter).
        starter: (6,) int32 consecutive steps each swing-starter unit's input has been above
            its threshold (``primitives.starter``; 0 while compiled out).
        pep_margin: (6,) last step's distance of each foot beyond its PEP threshold, m (> 0:
            beyond; the straight-through PEP sensor interpolates its crossing, ``pep.py``).
    """

    activation: Array
    channel: Array
    swinging: Array
    time_in_state: Array
    pep_shift: Array
    aep_target: Array
    lift_state: Array
    swing_reflex: SwingReflexState
    rule6: Rule6State
    noise_key: Array
    pep_offset: Array
    starter: Array
    pep_margin: Array


def as_array_tree(tree):
    """Convert every leaf of a Params-like tree to a float32 ``jax.Array``."""
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.float32), tree)
