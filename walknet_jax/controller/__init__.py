"""The Walknet controller of one hexapod, one module per box of the seed's Figs. 4–5.

Fig. 4 of the seed is the architecture: motivation units (red) over procedures (black boxes),
the body in a dashed box below; Fig. 5 is one leg controller, Swing-net on the left, Stance-net
on the right, both gated by the swing and stance units. ``step.walknet_step`` runs the boxes
in order once per control step (a pure function of one hexapod; jit and vmap at the rollout).

Boxes of Figs. 4–5 and the modules that implement them:

- ``motivation`` — the motivation-unit network (walk/stand, forward/backward, leg, swing,
  stance, target units; Fig. 4 top, seed Sect. 3.3);
- ``primitives`` — Hector's motor-primitive units and swing starter between the swing/stance
  units and the movements (seed Sect. 3.3, reference notes §1.3);
- ``pep`` — PEP threshold, PEP sensor and the load signal: when a stance ends (Sect. 3.1–3.2);
- ``rules`` — coordination rules 1, 2, 3, 5 and the middle-leg influence as PEP shifts (the
  arrows between leg controllers, Fig. 4; Sect. 3.2);
- ``channels`` — the coordination channels as the rules' edge list, and their units
  (``r1`` in Fig. 4; Sect. 3.2–3.3);
- ``coordination`` — the coordination stage of the step: channel units, PEP shifts, rule-4
  targets (Sect. 3.2);
- ``target_net`` — Target-net_fw / Target-net_bw: AEP and PEP memories and rule 4 (Sect. 3.1);
- ``rule6`` — rule 6, the treading-on-tarsus reflex (Sect. 4.2);
- ``swing_net`` — Swing-nets 1, 2 and 3 toward the AEP (Fig. 5 left, Sect. 3.1);
- ``swing_reflexes`` — searching and the levator reflex, expansions of Swing-net (Sect. 3.1,
  4.2);
- ``stance_net`` — Stance-net and height control (Fig. 5 right, Sect. 3.1);
- ``movement`` — the movement stage of the step: swing targets, Swing-/Stance-net commands
  gated by their units, summed into joint velocities (Sect. 3.1, 3.3);
- ``posture`` — the remaining legs' AEP, PEP and lateral position after amputation (Sect. 4.2);
- ``gates`` — every threshold decision, hard or relaxed to sigmoids (DESIGN §7);
- ``clock`` — the control-step clock: every timer counts int32 control steps (Sect. 3.2);
- ``specialize`` — a ``Config`` specialised to concrete ``Params`` (parts that cannot act are
  left out of the compiled program);
- ``step`` — ``walknet_step``, the pipeline of the stages above, and the controller state.

The names a user calls are re-exported here: ``walknet_step``, ``init_controller``,
``prepare``, ``as_step_counts``, ``early_swing``, ``pep_threshold_of``.
"""

from walknet_jax.controller.step import (
    as_step_counts,
    early_swing,
    init_controller,
    pep_threshold_of,
    prepare,
    walknet_step,
)

__all__ = [
    "as_step_counts",
    "early_swing",
    "init_controller",
    "pep_threshold_of",
    "prepare",
    "walknet_step",
]
