"""Coordination stage of ``walknet_step``: channel units, PEP shifts and rule-4 targets.

Rules 1–3 and 5 and the middle-leg influence shift the receiving leg's PEP threshold; rule 4
sets its swing target (seed Sect. 3.2). Each influence reaches its receiver through a
coordination-channel unit (seed Sect. 3.3, Fig. 4), driven by the forward or backward unit and
both legs' leg units, and gated by the rule's gain. The channels are one vector ``(E,)`` over
the Config's edge list (``channels.edges_of``: every (rule, sender, receiver), or the sub-list
``Config.rule_edges`` that ``specialize.py`` sets from the Params); one code path serves both.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from walknet_jax import types as T
from walknet_jax.controller import channels, motivation, pep, rules, target_net
from walknet_jax.types import Config, ControllerState, Params


class Coordination(NamedTuple):
    """What the coordination stage hands on (one hexapod).

    Attributes:
        channel: (E,) channel-unit activations on the Config's edge list (``channels.py``).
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
        cfg: static configuration (its edge list, ``channels.edges_of``); None: every edge.
        direction: () +1 forward, −1 backward.

    Returns:
        (E,): 1 − the rule's inhibition on the direction's edges, 0 elsewhere.
    """
    return channels.init_channels(params.rules, direction, channels.edges_of(cfg))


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
        cfg: static configuration (its edge list, ``channels.edges_of``).
        state: controller state of the previous step (its ``channel``, ``aep_target``).
        units: this step's updated motivation-unit outputs (``motivation.read_units``).
        leg_state: ``(swinging, time_in_state)``, (6,) new swing state 0/1 and (6,) int32
            control steps in that state.
        targets: ``(foot_x, pep_x, aep_x, direction)``: (6,) foot x, (6,) Target-net PEP and
            AEP memories, body frame, m; () walking direction ±1 of the previous step's units.
        load: (6,) analog foot load, N (rule 5).
        prepared: ``controller.prepare`` (its ``"edges"``: ``channels.edge_tables``).

    Returns:
        ``Coordination``.
    """
    swinging = leg_state[0]
    foot_x, pep_x, aep_x, direction = targets
    edges, tables = channels.edges_of(cfg), prepared["edges"]
    # Coordination channels, seed Sect. 3.3: low-pass (or instantaneous) units as the others,
    # driven by the forward, backward, leg, target_fw and target_bw unit outputs.
    mp, leg = params.motivation, units.leg
    rate = motivation.rate(cfg.ctrl_dt, mp.channel_tau, mp.unit_dynamics)
    drive = channels.channel_inputs(
        units.o[T.FORWARD], units.o[T.BACKWARD], leg[T.LEG], leg[T.TARGET_FW], leg[T.TARGET_BW],
        tables, edges,
    )  # fmt: skip
    channel = motivation.step(state.channel, drive, rate)
    gated = channels.gated(channel, tables)
    # Rules 1–3, 5 and the middle-leg influence, seed Sect. 3.2: each edge's shift times its
    # gated channel, summed per receiver.
    rel_load = pep.relative_load(load, params.leg_mask)
    edge_shifts = rule_shifts(params, cfg, leg_state, targets, rel_load, tables)
    pep_shift = channels.pep_shift(edge_shifts, gated, edges)
    # Rule 4, seed Sect. 3.2: the swing target is set while the leg is in stance and kept
    # during its swing.
    new_target = target_net.rule4_target(
        foot_x, aep_x, pep_x, gated, tables, params.rules, direction, edges
    )
    aep_target = jnp.where(swinging > 0.5, state.aep_target, new_target)
    return Coordination(channel=channel, pep_shift=pep_shift, aep_target=aep_target)


def rule_shifts(
    params: Params, cfg: Config, leg_state: tuple, targets: tuple, rel_load, tables: dict
) -> jnp.ndarray:
    """(E,) PEP shift of every edge of the Config's list before channel gating, m.

    Args:
        params: one hexapod's parameters.
        cfg: static configuration (its edge list, ``channels.edges_of``).
        leg_state: ``(swinging, time_in_state)`` as :func:`coordinate`'s.
        targets: ``(foot_x, pep_x, aep_x, direction)`` as :func:`coordinate`'s.
        rel_load: (6,) relative foot load (``pep.relative_load``).
        tables: ``channels.edge_tables(params, edges)``.
    """
    (swinging, time_in_state), (foot_x, pep_x, aep_x, direction) = leg_state, targets
    # Backward walking: the rules with front↔hind mirrored edges (rules.backward_rules).
    coact = channels.coactivation(tables, direction)
    load_signal = pep.load_signal(rel_load, params.rules.replace(r5_coactivation=coact))
    activity = rules.activities(
        swinging, time_in_state, foot_x, pep_x, aep_x, direction, params.velocity,
        load_signal, params.rules, cfg,
    )  # fmt: skip
    return channels.shifts(activity, tables, direction, channels.edges_of(cfg))


def shift_table(
    params: Params, cfg: Config, leg_state: tuple, targets: tuple, rel_load
) -> jnp.ndarray:
    """(N_RULES, 6, 6) PEP shift of every rule and (sender, receiver) before channel gating, m.

    :func:`rule_shifts` on every edge (``channels.ALL_EDGES``), as a table
    ``[rule, sender, receiver]`` (rule 4's row is 0: it moves the AEP); arguments as
    :func:`rule_shifts`'s (``cfg.rule_edges`` is ignored).
    """
    cfg = cfg.replace(rule_edges=None)
    tables = channels.edge_tables(params, channels.ALL_EDGES)
    shifts = rule_shifts(params, cfg, leg_state, targets, rel_load, tables)
    return channels.as_table(shifts, channels.ALL_EDGES)
