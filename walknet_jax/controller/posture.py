"""Posture adaptation after leg amputation: the remaining legs' AEP, PEP and lateral foot position
follow from the leg mask (seed Sect. 4.2, "Leg amputation").

Insects that lose legs keep walking (seed Sect. 4.2: Buddenbrock 1921; Wendler 1964; Graham
1977; Grabowska et al. 2012), and the remaining legs change where they step: after the loss of a
hind leg the ipsilateral middle leg steps further back, taking over part of the hind leg's
support (Wendler 1964; Graham 1977). A statically supported walker needs such a change: with the
intact animal's step ranges, the centre of mass of the MJX hexapod without a hind leg lies
outside the support polygon whenever the ipsilateral middle leg swings (then only the front leg
supports that side), and the body tips over the missing corner (``results/mjx_amputation/``).

Model (this package's choice, not from the literature): each missing leg ``m`` shifts every
remaining leg ``k`` by ``amputation_shift_x[m, k]`` (m, along the body axis; AEP and PEP of both
walking directions alike, so the step length is kept) and by ``amputation_shift_y[m, k]`` (m,
away from the body midline); the shifts of several missing legs add up. The direction is toward
the lost leg's place (rearward after a hind-leg loss, as in the insect; forward after a
front-leg loss; into the gap after a middle-leg loss), so that the support polygon covers the
centre of mass again; the sizes of ``tuned_mjx`` were chosen on the MJX body
(``presets.tuned_mjx``). A shifted
position is clipped into the leg's reach at the body height (α limits, leg length) with
``AMPUTATION_REACH_MARGIN`` to spare, so that two-leg losses cannot push a leg out of its
workspace; a position that needs no shift is never moved. With every leg present (or all shifts
0, every preset but ``tuned_mjx``) the Params are returned unchanged, bit for bit.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from walknet_jax import legs
from walknet_jax.types import Params, SwingParams

#: A shifted AEP / PEP stays this far inside the α range of its leg, m.
AMPUTATION_REACH_MARGIN = 0.03


def _alpha_reach(foot_y: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(6,) x range (m, body frame) a foot at lateral position ``foot_y`` can reach within the
    α limits of its leg (every α axis is vertical, ``kinematics``)."""
    coxa = jnp.asarray(legs.COXA_POSITIONS)
    lateral = jnp.maximum(jnp.asarray(legs.SIDE) * (foot_y - coxa[:, 1]), 1e-3)
    limits = jnp.asarray(legs.JOINT_LIMITS[:, 0, :])  # (6, 2) α min, max
    # Leg-plane heading θ = MOUNT_YAW − SIDE·α; the foot at lateral distance d lies at
    # x = coxa_x + d·cot(SIDE·θ), monotonic in α within the limits.
    # In the mirrored angle SIDE·θ ∈ (0, π) the foot is on its own side of the body.
    side = jnp.asarray(legs.SIDE)[:, None]
    heading = side * (jnp.asarray(legs.MOUNT_YAW)[:, None] - side * limits)
    x = coxa[:, 0:1] + lateral[:, None] / jnp.tan(jnp.clip(heading, 0.05, jnp.pi - 0.05))
    return jnp.min(x, axis=1), jnp.max(x, axis=1)


def _radial_reach(foot_y: jnp.ndarray, body_height: jnp.ndarray) -> jnp.ndarray:
    """(6,) largest |x − coxa_x| (m) at which a foot on the ground at ``foot_y`` is in reach."""
    c, f, t = legs.SEGMENT_LENGTHS
    coxa = jnp.asarray(legs.COXA_POSITIONS)
    radial = c + jnp.sqrt(jnp.maximum((f + t - 0.01) ** 2 - body_height**2, 0.0))
    lateral = foot_y - coxa[:, 1]
    return jnp.sqrt(jnp.maximum(radial**2 - lateral**2, 0.0))


def foot_shifts(params: Params) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(6,) x shift (m, > 0 forward) and (6,) outward lateral shift (m) of each present leg."""
    missing = 1.0 - params.leg_mask
    dx = jnp.dot(missing, params.swing.amputation_shift_x) * params.leg_mask
    dy = jnp.dot(missing, params.swing.amputation_shift_y) * params.leg_mask
    return dx, dy


def _shifted(x: jnp.ndarray, dx: jnp.ndarray, lo: jnp.ndarray, hi: jnp.ndarray) -> jnp.ndarray:
    """``x + dx`` clipped to [lo, hi], where ``dx ≠ 0``; ``x`` itself elsewhere."""
    return jnp.where(dx != 0.0, jnp.clip(x + dx, lo, jnp.maximum(hi, lo)), x)


def adapted_swing(params: Params) -> SwingParams:
    """Swing (Target-net) parameters with the remaining legs' step ranges adapted to the mask.

    Returns:
        ``params.swing`` with ``aep_x_fw, pep_x_fw, aep_x_bw, pep_x_bw`` (6,) shifted by
        :func:`foot_shifts`' x and ``foot_y`` (6,) moved outward by its lateral shift, each
        clipped into the leg's reach; unchanged fields (and unchanged legs) bit for bit.
    """
    sw = params.swing
    dx, dy = foot_shifts(params)
    foot_y = sw.foot_y + jnp.asarray(legs.SIDE) * dy
    lo, hi = _alpha_reach(foot_y)
    radial = _radial_reach(foot_y, params.stance.body_height)
    coxa_x = jnp.asarray(legs.COXA_POSITIONS[:, 0])
    lo = jnp.maximum(lo, coxa_x - radial) + AMPUTATION_REACH_MARGIN
    hi = jnp.minimum(hi, coxa_x + radial) - AMPUTATION_REACH_MARGIN
    return sw.replace(
        aep_x_fw=_shifted(sw.aep_x_fw, dx, lo, hi),
        pep_x_fw=_shifted(sw.pep_x_fw, dx, lo, hi),
        aep_x_bw=_shifted(sw.aep_x_bw, dx, lo, hi),
        pep_x_bw=_shifted(sw.pep_x_bw, dx, lo, hi),
        foot_y=jnp.where(dy != 0.0, foot_y, sw.foot_y),
    )


def adapt(params: Params) -> Params:
    """``params`` with :func:`adapted_swing` (the identity for the intact body)."""
    return params.replace(swing=adapted_swing(params))


#: Receiver roles relative to a missing leg, for :func:`role_matrix`.
ROLES = ("ipsi_front", "ipsi_middle", "ipsi_hind", "contra_front", "contra_middle", "contra_hind")


def role_matrix(front: dict | None = None, middle: dict | None = None, hind: dict | None = None):
    """(6, 6) ``[missing, receiver]`` shift matrix from shifts per receiver role, m.

    Args:
        front: for a missing front leg, ``{role: shift}`` with the roles of :data:`ROLES`
            (the receiver's side relative to the missing leg and its segment); missing roles
            shift by 0.
        middle: the same for a missing middle leg.
        hind: the same for a missing hind leg, e.g. ``{"ipsi_middle": -0.15}``.

    Returns:
        The matrix, mirrored for left and right losses; 0 on the diagonal.
    """
    by_segment = (front or {}, middle or {}, hind or {})
    for shifts in by_segment:
        unknown = set(shifts) - set(ROLES)
        if unknown:
            raise ValueError(f"unknown receiver roles {sorted(unknown)}; roles are {ROLES}")
    w = np.zeros((6, 6))
    for m in range(6):
        for k in range(6):
            if k != m:
                side = "ipsi" if legs.SIDE[k] == legs.SIDE[m] else "contra"
                role = f"{side}_{('front', 'middle', 'hind')[legs.SEGMENT[k]]}"
                w[m, k] = by_segment[legs.SEGMENT[m]].get(role, 0.0)
    return w
