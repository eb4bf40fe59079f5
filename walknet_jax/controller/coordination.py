"""Coordination stage of ``walknet_step``: channel units, PEP shifts and rule-4 targets.

Rules 1–3 and 5 and the middle-leg influence shift the receiving leg's PEP threshold; rule 4
sets its swing target (seed Sect. 3.2). Each influence reaches its receiver through a
coordination-channel unit (seed Sect. 3.3, Fig. 4), driven by the forward or backward unit and
both legs' leg units, and gated by the rule's gain. The channels are carried in one of two
forms with the same shifts:

- **dense**: one unit per (rule, sender, receiver), ``(N_RULES, 6, 6)`` (``channel_inputs``,
  the rules' full tables ``rules.all_shifts``);
- **sparse**: only the edges of ``Config.rule_edges``, ``(E,)`` (``channels.py``; set from the
  Params by ``specialize.py`` at the rollout boundary).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from walknet_jax import types as T
from walknet_jax.controller import channels, motivation, pep, rules, target_net
from walknet_jax.types import Config, ControllerState, Params

#: (N_RULES, 1, 1) masks of the rule-4 and middle-leg rows of the channel arrays.
_RULE4_ROW = (np.asarray(T.RULE_NAMES) == "rule4")[:, None, None]
_MIDDLE_LEG_ROW = (np.asarray(T.RULE_NAMES) == "middle_leg")[:, None, None]


class Coordination(NamedTuple):
    """What the coordination stage hands on (one hexapod).

    Attributes:
        channel: channel-unit activations, (N_RULES, 6, 6) dense or (E,) sparse.
        pep_shift: (6,) PEP shift of each receiver for the next step, m (along the walking
            direction: > 0 moves the threshold towards the AEP).
        aep_target: (6,) rule-4 swing target x, body frame, m (kept during a swing).
    """

    channel: jnp.ndarray
    pep_shift: jnp.ndarray
    aep_target: jnp.ndarray


def init_channels(params: Params, cfg: Config | None, direction) -> jnp.ndarray:
    """Channel activations of a walking hexapod: its direction's edges open (float32).

    Args:
        params: one hexapod's parameters.
        cfg: static configuration (``rule_edges`` picks the sparse form); None: dense.
        direction: () +1 forward, −1 backward.

    Returns:
        (N_RULES, 6, 6) dense, or (E,) for ``cfg.rule_edges``: 1 − the rule's inhibition on
        the direction's edges, 0 elsewhere.
    """
    if cfg is not None and cfg.rule_edges:  # sparse channels (channels.py)
        channel = channels.init_channels(params.rules, direction, cfg.rule_edges)
    else:
        masks = rules.edge_masks(rules.rules_for_direction(params.rules, direction))
        channel = masks * (1.0 - params.rules.channel_inhibition[:, None, None])
    return channel.astype(jnp.float32)


def _channel_drive(masks, o_direction, o_target, both, missing_middle) -> jnp.ndarray:
    """(N_RULES, 6, 6) drive of one walking direction's channels (its edges ``masks``)."""
    drive = o_direction * both
    # Channel order: rules 1, 2, 3, 4, 5, middle-leg influence (types.RULE_NAMES). Rows chosen
    # by constant masks, not stacked: a stack in this (batch, 6, 6, 6) fusion is slow on CPU.
    base = jnp.where(_RULE4_ROW, o_target[None, :] * both, drive)
    base = jnp.where(_MIDDLE_LEG_ROW, drive * missing_middle[None, :], base)
    return masks * base


def channel_inputs(o_forward, o_backward, o_leg, o_target_fw, o_target_bw, params: Params):
    """Inputs of the coordination-channel units, (N_RULES, 6, 6).

    The channels of the forward rules' edges are driven by the forward unit, those of the
    backward rules' edges (front↔hind mirrored, ``rules.backward_rules``) by the backward unit
    (seed Sect. 3.3, Fig. 4: the fw/bw units select the coordination influences). A channel
    requires both legs' leg units; rule 4 channels are driven by the receiver's target_fw
    (target_bw) unit; the middle-leg channel opens only when the middle leg of that side is
    missing. ``rules.channel_inhibition`` is an inhibitory input per rule (curve walking
    silences rule 4 this way, seed Sect. 4). In forward walking the backward terms are exactly
    0, so the inputs equal those of the forward-only network.
    """
    both = o_leg[:, None] * o_leg[None, :]
    missing_middle = pep.middle_leg_missing(params.leg_mask)
    masks_fw = rules.edge_masks(params.rules)
    masks_bw = rules.edge_masks(rules.backward_rules(params.rules))
    fw = _channel_drive(masks_fw, o_forward, o_target_fw, both, missing_middle)
    bw = _channel_drive(masks_bw, o_backward, o_target_bw, both, missing_middle)
    return fw + bw - params.rules.channel_inhibition[:, None, None]


def coordinate(
    params: Params,
    cfg: Config,
    state: ControllerState,
    units: motivation.Units,
    leg_state: tuple,
    targets: tuple,
    load: jnp.ndarray,
    prepared: dict,
) -> Coordination:
    """Channel update, PEP shifts and rule-4 targets of one step (seed Sect. 3.2–3.3).

    Args:
        params: one hexapod's parameters (step ranges adapted, ``posture.adapted_swing``).
        cfg: static configuration (``rule_edges`` picks the sparse form).
        state: controller state of the previous step (its ``channel``, ``aep_target``).
        units: this step's updated motivation-unit outputs (``motivation.read_units``).
        leg_state: ``(swinging, time_in_state)``, (6,) new swing state 0/1 and (6,) int32
            control steps in that state.
        targets: ``(foot_x, pep_x, aep_x, direction)``: (6,) foot x, (6,) Target-net PEP and
            AEP memories, body frame, m; () walking direction ±1 of the previous step's units.
        load: (6,) analog foot load, N (rule 5).
        prepared: ``controller.prepare`` (the edge tables of the sparse form).

    Returns:
        ``Coordination``.
    """
    swinging = leg_state[0]
    # Coordination channels, seed Sect. 3.3: low-pass (or instantaneous) units as the others.
    mp = params.motivation
    rate = motivation.rate(cfg.ctrl_dt, mp.channel_tau, mp.unit_dynamics)
    rel_load = pep.relative_load(load, params.leg_mask)
    # Channel inputs: forward, backward, leg, target_fw and target_bw unit outputs.
    leg = units.leg
    o = (units.o[T.FORWARD], units.o[T.BACKWARD], leg[T.LEG], leg[T.TARGET_FW], leg[T.TARGET_BW])
    shifts = _sparse_shifts if cfg.rule_edges else _dense_shifts
    channel, pep_shift, new_target = shifts(
        params, cfg, state.channel, o, leg_state, targets, rel_load, rate, prepared
    )
    # Rule 4, seed Sect. 3.2: the swing target is set while the leg is in stance and kept
    # during its swing.
    aep_target = jnp.where(swinging > 0.5, state.aep_target, new_target)
    return Coordination(channel=channel, pep_shift=pep_shift, aep_target=aep_target)


def _sparse_shifts(params, cfg, channel, o, leg_state, targets, rel_load, rate, prepared):
    """(channel (E,), PEP shifts (6,) m, rule-4 targets (6,) m) on the edges of
    ``cfg.rule_edges`` (``channels.py``); arguments as :func:`coordinate`'s, ``channel``: the
    previous step's, ``o``: the (), (), (6,), (6,), (6,) outputs of the forward, backward,
    leg, target_fw and target_bw units, ``rel_load``: ``pep.relative_load``, ``rate``: the
    channels' update rate."""
    (swinging, time_in_state), (foot_x, pep_x, aep_x, direction) = leg_state, targets
    edges, tables = cfg.rule_edges, prepared["edges"]
    drive = channels.channel_inputs(*o, tables, edges)
    channel = motivation.step(channel, drive, rate)
    gated = motivation.outputs(channel) * tables["gain"]
    coact = channels.coactivation(tables, direction)
    load_signal = pep.load_signal(rel_load, params.rules.replace(r5_coactivation=coact))
    # Rules 1–3, 5 and the middle-leg influence, seed Sect. 3.2: per-sender activities.
    activity = rules.activities(
        swinging, time_in_state, foot_x, pep_x, aep_x, direction, params.velocity,
        load_signal, params.rules, cfg,
    )  # fmt: skip
    edge_shifts = channels.shifts(activity, tables, direction, edges)
    pep_shift = channels.pep_shift(edge_shifts, gated, edges)
    new_target = channels.rule4_target(
        foot_x, aep_x, pep_x, gated, tables, params.rules, direction, edges
    )
    return channel, pep_shift, new_target


def _dense_shifts(params, cfg, channel, o, leg_state, targets, rel_load, rate, prepared):
    """(channel (N_RULES, 6, 6), PEP shifts (6,) m, rule-4 targets (6,) m) with every channel;
    arguments as :func:`_sparse_shifts` (``prepared`` unused)."""
    (swinging, time_in_state), (foot_x, pep_x, aep_x, direction) = leg_state, targets
    drive = channel_inputs(*o, params)
    channel = motivation.step(channel, drive, rate)
    gated = motivation.outputs(channel) * params.rules.gain[:, None, None]
    # Backward walking: the rules with front↔hind mirrored edges (rules.backward_rules).
    rule_params = rules.rules_for_direction(params.rules, direction)
    load_signal = pep.load_signal(rel_load, rule_params)
    # Rules 1–3, 5 and the middle-leg influence, seed Sect. 3.2: full (6, 6) tables.
    shifts = rules.all_shifts(
        swinging, time_in_state, foot_x, pep_x, aep_x, direction, params.velocity,
        load_signal, rule_params, cfg,
    )  # fmt: skip
    pep_shift = jnp.sum(shifts * gated, axis=(0, 1))
    new_target = target_net.rule4_target(foot_x, aep_x, pep_x, gated[3], rule_params)
    return channel, pep_shift, new_target
