"""Kinematic hexapod body (DESIGN §5): rigid trunk, 3-joint legs, feet fixed while on the ground.

The trunk keeps the commanded height; its planar pose (x, y, yaw) integrates the body velocity
the Stance-net commands while at least one foot is on the ground. Leg joints integrate the
commanded joint velocities (clipped to the joint limits). The ground blocks the feet: a foot
that would sink below z = 0 is put back on the ground by inverse kinematics and is then in
contact. The analog load is a static estimate — the minimum-norm distribution of body weight
over the feet in contact that balances force and moments about the centre of mass (rule 5 on
this body). Static stability is the signed distance of the centre of mass (body origin) to the
edges of the support polygon; a fall is flagged when it stays negative for longer than
``FALL_TIME`` (statically unstable for about a swing duration).

Differentiable: every operation is smooth almost everywhere (contact uses ``gates``).
"""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp

from walknet_jax import kinematics, legs
from walknet_jax.controller import clock, gates, posture
from walknet_jax.struct import PyTreeNode
from walknet_jax.types import Commands, Config, Params, Sensors

GRAVITY = 9.81
CONTACT_TOLERANCE = 0.002  # m above ground still counted as contact
FALL_TIME = 0.5  # s statically unstable before a fall is flagged
#: A foot within this distance outside an edge's line still counts as on its inner side, m.
#: Above float32 rounding of positions of ~0.5 m (≈ 3e-8): collinear feet (left or right feet
#: at one foot_y) and an edge's own end points, whose side is zero up to rounding, must not
#: reject a hull edge at random.
HULL_TOLERANCE = 1e-6


class KinematicState(PyTreeNode):
    """State of the kinematic body.

    Attributes:
        joint_angles: (6, 3) rad.
        joint_velocities: (6, 3) rad/s (last commanded, after limits).
        pose: (3,) world x, y (m) and yaw (rad) of the body origin.
        body_velocity: (3,) forward, lateral (m/s) and yaw rate (rad/s) of the last step.
        unstable_steps: () int32 control steps the centre of mass has been outside the support
            polygon.
        fell: () 1.0 once a fall has been flagged (sticky).
        step: () int32 control steps since the start (``sense`` reports ``step · dt`` s).
    """

    joint_angles: jax.Array
    joint_velocities: jax.Array
    pose: jax.Array
    body_velocity: jax.Array
    unstable_steps: jax.Array
    fell: jax.Array
    step: jax.Array


def start_posture(params: Params) -> jnp.ndarray:
    """(6, 3) joint angles with each foot at ``start_phase`` along its stance, on the ground.

    Missing legs are folded up (foot 0.1 m above the body origin's height plane).
    """
    sw = posture.adapted_swing(params)  # step ranges after amputation
    foot_x = sw.aep_x_fw + params.start_phase * (sw.pep_x_fw - sw.aep_x_fw)
    height = params.stance.body_height
    z = jnp.where(params.leg_mask > 0.5, -height, 0.1)
    feet = jnp.stack([foot_x, sw.foot_y, z * jnp.ones(6)], axis=-1)
    return kinematics.inverse_kinematics(feet)[0]


def init(params: Params, cfg: Config, key: jax.Array | None = None) -> KinematicState:
    """Body standing at the origin in its start posture (``key`` is unused: no noise here)."""
    del cfg, key
    return KinematicState(
        joint_angles=start_posture(params),
        joint_velocities=jnp.zeros((6, 3)),
        pose=jnp.zeros(3),
        body_velocity=jnp.zeros(3),
        unstable_steps=jnp.zeros((), jnp.int32),
        fell=jnp.zeros(()),
        step=jnp.zeros((), jnp.int32),
    )


def _contact(foot_z_world: jnp.ndarray, params: Params, cfg: Config) -> jnp.ndarray:
    return gates.above(CONTACT_TOLERANCE - foot_z_world, cfg, 0.01) * params.leg_mask


def static_load(feet_xy: jnp.ndarray, contact: jnp.ndarray, weight: float) -> jnp.ndarray:
    """Minimum-norm foot normal forces balancing the weight at the origin, (6,) N.

    Solves Σf = W, Σf·x = 0, Σf·y = 0 over the feet in contact (least norm), clips negative
    forces and renormalises to the weight.
    """
    # Rows of A = [1, x, y] · contact, kept as separate (6,) vectors and the 3×3 Gram matrix
    # as sums (batched 3×6 dots are slow on CPU); the solve is by the adjugate.
    c, cx, cy = contact, feet_xy[:, 0] * contact, feet_xy[:, 1] * contact
    s00, s01, s02 = jnp.sum(c * c) + 1e-6, jnp.sum(c * cx), jnp.sum(c * cy)
    s11, s12, s22 = jnp.sum(cx * cx) + 1e-6, jnp.sum(cx * cy), jnp.sum(cy * cy) + 1e-6
    # Gram⁻¹ b with b = (W, 0, 0) is W · (first column of adj(Gram)) / det(Gram).
    adj0, adj1, adj2 = s11 * s22 - s12 * s12, s12 * s02 - s01 * s22, s01 * s12 - s11 * s02
    det = s00 * adj0 + s01 * adj1 + s02 * adj2
    scale = weight / det
    force = jnp.maximum((adj0 * scale) * c + (adj1 * scale) * cx + (adj2 * scale) * cy, 0.0)
    force = force * contact
    return weight * force / jnp.maximum(jnp.sum(force), 1e-9)


def stability_margin(feet_xy: jnp.ndarray, contact: jnp.ndarray) -> jnp.ndarray:
    """Signed distance (m) of the origin to the support polygon of the contacting feet.

    Positive inside, negative outside; −1 with fewer than three feet in contact. A pair (i, j)
    of contacting feet is an edge of the convex hull when every other contacting foot lies on
    one side of its line; the margin is the smallest signed distance of the origin to the
    edges' lines (positive on the side of the other feet).

    All in the 15 cross products c(a, b) = a × b of the feet (``supports_origin``'s): the side
    of foot k to the line i → j is (p_j − p_i) × (p_k − p_i) = c(i, j) + c(j, k) + c(k, i), and
    the origin's distance is c(i, j) / |p_j − p_i| — 60 side tests of (batch,) columns instead
    of a (6, 6, 6) array of normalised distances, about 4× less work per call (it is recorded
    every record sample in sweeps). Equal to that direct form within 4e-6 m
    (``tests/test_kinematics.py``).
    """
    x, y = feet_xy[:, 0], feet_xy[:, 1]
    on = contact > 0.5
    cross = {(i, j): x[i] * y[j] - y[i] * x[j] for i, j in _PAIRS}

    def c(a, b):
        return cross[a, b] if a < b else -cross[b, a]

    margin = jnp.full((), jnp.inf, x.dtype)
    for i, j in _PAIRS:
        ex, ey = x[j] - x[i], y[j] - y[i]
        length = jnp.sqrt(ex * ex + ey * ey) + 1e-9
        tol = HULL_TOLERANCE * length  # HULL_TOLERANCE is a distance; sides are areas
        left = right = on[i] & on[j]  # the others left of i → j (right: of j → i)
        for k in (k for k in range(6) if k not in (i, j)):
            side = c(i, j) + c(j, k) + c(k, i)
            left = left & ((side >= -tol) | ~on[k])
            right = right & ((side <= tol) | ~on[k])
        d = c(i, j) / length  # origin's distance, positive left of i → j
        margin = jnp.minimum(margin, jnp.where(left, d, jnp.inf))
        margin = jnp.minimum(margin, jnp.where(right, -d, jnp.inf))
    enough = jnp.sum(on) >= 3
    return jnp.where(enough & jnp.isfinite(margin), margin, -1.0)


#: The 15 leg pairs i < j and the 20 leg triples i < j < k of ``supports_origin``.
_PAIRS = tuple(itertools.combinations(range(6), 2))
_TRIPLES = tuple(itertools.combinations(range(6), 3))


def supports_origin(foot_x: jnp.ndarray, foot_y: jnp.ndarray, contact: jnp.ndarray):
    """() bool: the origin lies in the closed support polygon of ≥ 3 contacting feet.

    The sign of ``stability_margin`` (≥ 0 here, < 0 not), found without the polygon: in the
    plane a point of the convex hull of the feet lies in a triangle of three of them
    (Carathéodory), and the origin lies in the closed triangle (a, b, c) when the cross products
    a × b, b × c, c × a share a sign. 15 cross products and 20 triangles of (batch,) columns:
    on a CPU batch of 4,096 the margin (then a (6, 6, 6) hull-edge test) in every step cost
    14 % of a kinematic control step, this test ~1 % (``results/benchmarks.md``); the
    margin itself is computed for the records only. The two can disagree only where the origin is
    within float rounding (~1e-7 m) or ``HULL_TOLERANCE`` of the polygon's boundary
    (``tests/test_kinematics.py``).

    Args:
        foot_x: (6,) foot x in the body frame, m.
        foot_y: (6,) foot y in the body frame, m.
        contact: (6,) ground contact, 0..1 (> 0.5 counts).
    """
    on = contact > 0.5
    cross = {(i, j): foot_x[i] * foot_y[j] - foot_y[i] * foot_x[j] for i, j in _PAIRS}
    inside = jnp.zeros((), dtype=bool)
    for i, j, k in _TRIPLES:
        ab, bc, ca = cross[i, j], cross[j, k], -cross[i, k]  # exact antisymmetry: c × a
        left = (ab >= 0) & (bc >= 0) & (ca >= 0)
        right = (ab <= 0) & (bc <= 0) & (ca <= 0)
        inside = inside | (on[i] & on[j] & on[k] & (left | right))
    return inside


def _feet(state: KinematicState, params: Params):
    feet = kinematics.forward_kinematics(state.joint_angles)
    z_world = params.stance.body_height + feet[:, 2]
    return feet, z_world


def sense(params: Params, cfg: Config, state: KinematicState) -> Sensors:
    """Sensors of the kinematic body (load: static estimate over the contacting feet)."""
    feet, z_world = _feet(state, params)
    contact = _contact(z_world, params, cfg)
    weight = legs.TOTAL_MASS * GRAVITY
    return Sensors(
        joint_angles=state.joint_angles,
        joint_velocities=state.joint_velocities,
        foot_positions=feet,
        contact=contact,
        load=static_load(feet[:, :2], contact, weight),
        body_velocity=state.body_velocity,
        body_height=params.stance.body_height,
        time=clock.seconds(state.step, cfg.ctrl_dt),
    )


def advance(params: Params, cfg: Config, state: KinematicState, commands: Commands):
    """Integrate one control step: joints, ground constraint, trunk pose, stability."""
    dt = cfg.ctrl_dt
    limits = jnp.asarray(legs.JOINT_LIMITS)
    qdot = commands.joint_velocities * params.leg_mask[:, None]
    q = jnp.clip(state.joint_angles + dt * qdot, limits[..., 0], limits[..., 1])
    # The ground blocks the feet: lift any foot below z = 0 back onto the ground. (Feet as
    # columns x, y, z, without (6, 3) stacks: those are slow loops on a CPU batch.)
    feet = kinematics.forward_kinematics(q)
    foot_x, foot_y, foot_z = feet[:, 0], feet[:, 1], feet[:, 2]
    ground_z = -params.stance.body_height
    below = (foot_z < ground_z) & (params.leg_mask > 0.5)
    foot_z = jnp.where(below, ground_z, foot_z)
    alpha, beta, gamma, _ = kinematics.joint_coordinates(foot_x, foot_y, foot_z)
    q = jnp.where(below[:, None], jnp.stack([alpha, beta, gamma], axis=-1), q)
    contact = _contact(params.stance.body_height + foot_z, params, cfg)
    supported = jnp.minimum(jnp.sum(contact), 1.0)
    v, yaw_rate = commands.body_velocity[0] * supported, commands.body_velocity[1] * supported
    x, y, yaw = state.pose
    pose = jnp.stack([x + v * dt * jnp.cos(yaw), y + v * dt * jnp.sin(yaw), yaw + yaw_rate * dt])
    # Static stability: the sign of the margin (the value itself is computed for records only).
    stable = supports_origin(foot_x, foot_y, contact)
    unstable_steps = jnp.where(stable, 0, state.unstable_steps + 1)
    # Unstable for longer than FALL_TIME (a multiple of dt): more than steps(FALL_TIME) steps.
    fell_now = unstable_steps > clock.steps(FALL_TIME, dt)
    fell = jnp.maximum(state.fell, fell_now.astype(jnp.float32))
    return KinematicState(
        joint_angles=q,
        joint_velocities=(q - state.joint_angles) / dt,
        pose=pose,
        body_velocity=jnp.stack([v, 0.0, yaw_rate]),
        unstable_steps=unstable_steps,
        fell=fell,
        step=state.step + 1,
    )


def diagnostics(params: Params, cfg: Config, state: KinematicState) -> dict:
    """Per-step scalars recorded by the rollout: pose, stability margin, fall / divergence."""
    feet, z_world = _feet(state, params)
    contact = _contact(z_world, params, cfg)
    finite = jnp.all(jnp.isfinite(state.joint_angles)) & jnp.all(jnp.isfinite(state.pose))
    return {
        "x": state.pose[0],
        "y": state.pose[1],
        "yaw": state.pose[2],
        "stability_margin": stability_margin(feet[:, :2], contact),
        "fell": state.fell,
        "diverged": (~finite).astype(jnp.float32),
    }
