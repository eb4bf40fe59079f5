"""Leg names, neighbour tables and Hector-scale geometry.

Leg order everywhere is ``L1 L2 L3 R1 R2 R3`` (1 front, 2 middle, 3 hind). Every sender→receiver
table is a (6, 6) array indexed ``[sender, receiver]``.

Geometry is the robot Hector (a stick insect scaled ×20; reference notes §1.9): segment lengths
coxa/femur/tibia 0.03/0.26/0.30 m, leg onsets 0.578/0.218/0 m ahead of the hind coxae at
y = ±0.07 m, horizontal mounting angles φ = 80/90/115° (left; mirrored right). Body frame: origin at
the centre of mass (0.22 m ahead of the hind coxae, reference notes §1.9), x forward, y left, z up.

Simplification (documented): the ψ = −30° and χ tilts of Hector's coxa mounting are omitted, so
every α axis is vertical. Both bodies (kinematic and MJX) use this same simplified chain.
"""

from __future__ import annotations

import numpy as np

LEG_NAMES: tuple[str, ...] = ("L1", "L2", "L3", "R1", "R2", "R3")
N_LEGS = 6
JOINT_NAMES: tuple[str, ...] = ("alpha", "beta", "gamma")

SIDE = np.array([1.0, 1.0, 1.0, -1.0, -1.0, -1.0])  # +1 left, −1 right
SEGMENT = np.array([0, 1, 2, 0, 1, 2])  # 0 front, 1 middle, 2 hind

# Hector dimensions (reference notes §1.9), metres and kilograms.
COXA_LENGTH = 0.03
FEMUR_LENGTH = 0.26
TIBIA_LENGTH = 0.30
SEGMENT_LENGTHS = np.array([COXA_LENGTH, FEMUR_LENGTH, TIBIA_LENGTH])
BODY_MASS = 6.4
LEG_SEGMENT_MASSES = np.array([0.4, 0.05, 0.45])
TOTAL_MASS = BODY_MASS + 6 * LEG_SEGMENT_MASSES.sum()
COM_FROM_HIND_COXA = np.array([0.22, 0.0, 0.05])

_ONSET_FROM_HIND = np.array(
    [
        [0.578, 0.07, 0.0],
        [0.218, 0.07, 0.0],
        [0.000, 0.07, 0.0],
        [0.578, -0.07, 0.0],
        [0.218, -0.07, 0.0],
        [0.000, -0.07, 0.0],
    ]
)
#: (6, 3) coxa (α joint) positions in the body frame, m. z is relative to the body origin.
COXA_POSITIONS = _ONSET_FROM_HIND - np.array([COM_FROM_HIND_COXA[0], 0.0, 0.0])
#: (6,) horizontal mounting angle of each leg, rad (angle of the leg plane at α = 0 from body x).
MOUNT_YAW = np.deg2rad(np.array([80.0, 90.0, 115.0, -80.0, -90.0, -115.0]))

#: Joint limits (6, 3, 2) rad in this package's sign convention (α > 0 protracts, β > 0 levates,
#: γ > 0 extends; γ = 0: tibia perpendicular to femur). Hector's limits (reference notes §1.9:
#: front (−0.6, 1.4), middle ±1.0, hind (−1.6, 0.5), β ±1.6, γ ±1.2) with the α ranges of the
#: front and hind legs widened by 0.2–0.4 rad so that the seed's 0.3 m stance fits.
JOINT_LIMITS = np.array(
    [
        [[-0.8, 1.4], [-1.6, 1.6], [-1.2, 1.2]],
        [[-1.0, 1.0], [-1.6, 1.6], [-1.2, 1.2]],
        [[-1.6, 0.9], [-1.6, 1.6], [-1.2, 1.2]],
    ]
)[SEGMENT]


def _table(pairs: list[tuple[str, str]]) -> np.ndarray:
    table = np.zeros((N_LEGS, N_LEGS))
    for sender, receiver in pairs:
        table[LEG_NAMES.index(sender), LEG_NAMES.index(receiver)] = 1.0
    return table


#: Ipsilateral posterior sender → anterior receiver (L2→L1, L3→L2, R2→R1, R3→R2).
IPSI_POST_TO_ANT = _table([("L2", "L1"), ("L3", "L2"), ("R2", "R1"), ("R3", "R2")])
#: Ipsilateral anterior sender → posterior receiver (L1→L2, L2→L3, R1→R2, R2→R3).
IPSI_ANT_TO_POST = IPSI_POST_TO_ANT.T.copy()
#: Contralateral partners of one segment, both ways (L1↔R1, L2↔R2, L3↔R3).
CONTRA = _table(
    [("L1", "R1"), ("L2", "R2"), ("L3", "R3"), ("R1", "L1"), ("R2", "L2"), ("R3", "L3")]
)
#: Ipsilateral hind → front (the middle-leg amputation influence, seed Sect. 4.2).
IPSI_HIND_TO_FRONT = _table([("L3", "L1"), ("R3", "R1")])
#: Any direct neighbour (ipsilateral either way, or contralateral partner).
NEIGHBOURS = np.clip(IPSI_POST_TO_ANT + IPSI_ANT_TO_POST + CONTRA, 0, 1)
#: Ipsilateral anterior neighbour of each leg (−1 for front legs): used by Target-net (rule 4).
ANTERIOR_NEIGHBOUR = np.array([-1, 0, 1, -1, 3, 4])
#: Middle leg between a hind sender and a front receiver of the same side.
MIDDLE_OF_SIDE = np.array([1, 1, 1, 4, 4, 4])
#: Tripod groups (TCS, Wosnitza et al. 2013).
TRIPOD_GROUPS = ((0, 4, 2), (3, 1, 5))  # {L1, R2, L3}, {R1, L2, R3}


def leg_index(name: str) -> int:
    """Index of a leg name (``'L1'``…``'R3'``). Raises ValueError naming the allowed names."""
    try:
        return LEG_NAMES.index(name.strip().upper())
    except ValueError:
        raise ValueError(f"unknown leg {name!r}; legs are {', '.join(LEG_NAMES)}") from None


def parse_mask(spec: str) -> np.ndarray:
    """Amputation spec → presence mask (6,) of 0/1 (1 = leg present).

    ``''`` or ``'none'`` → all legs; ``'L2'``, ``'L2+R3'`` → those legs removed.
    """
    mask = np.ones(N_LEGS)
    spec = spec.strip()
    if spec.lower() in ("", "none", "intact"):
        return mask
    for name in spec.split("+"):
        mask[leg_index(name)] = 0.0
    if mask.sum() < 1:
        raise ValueError(f"amputation {spec!r} removes all legs")
    return mask


def mask_name(mask: np.ndarray) -> str:
    """Presence mask (6,) → amputation spec (``''`` when intact, else ``'L2+R3'``)."""
    return "+".join(n for n, present in zip(LEG_NAMES, np.asarray(mask)) if present < 0.5)


def all_masks(max_removed: int = 2) -> list[np.ndarray]:
    """All presence masks with at most ``max_removed`` legs removed (22 for 2), intact first."""
    from itertools import combinations

    masks = []
    for k in range(max_removed + 1):
        for removed in combinations(range(N_LEGS), k):
            mask = np.ones(N_LEGS)
            mask[list(removed)] = 0.0
            masks.append(mask)
    return masks
