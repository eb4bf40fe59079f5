"""MuJoCo MJX physics body behind the body interface of DESIGN §5.

Model: ``walknet_jax/bodies/models/hexapod.xml`` (generated from ``legs.py`` by
``models/generate_hexapod.py``; chain identical to ``kinematics.py``).

Actuation (documented choice). Each joint has a MuJoCo position servo
``τ = kp·(ctrl − q) − kv·q̇`` (integrated implicitly by ``implicitfast``). The body keeps a joint
*target* ``q*`` (6, 3) in its state that integrates the commanded joint velocities
``commands.joint_velocities`` (the summed Swing-net and Stance-net outputs, seed Sect. 3.1)
linearly over the ``cfg.n_substeps`` physics steps of a control step, and sends
``ctrl = q* + (kv/kp)·q̇_cmd``, so that ``τ = kp·(q* − q) + kv·(q̇_cmd − q̇)``: a velocity servo
with position hold (zero command = stand still). ``q*`` is clipped to the joint ranges and to
``q ± MAX_LAG`` (anti-windup: a blocked leg does not wind its target up; a landing foot presses
with at most ``kp·MAX_LAG``). The servos are stiff (kp 900/1200/1200 N·m/rad): a leg carrying
60 N sags ~4 mm instead of ~12 mm, so load transfers at lift-off and touchdown hardly tilt the
body.

Sensing (proprioceptive, as Walknet): joint angles and velocities from ``qpos``/``qvel``; foot
positions in the body frame by ``kinematics.forward_kinematics`` of the sensed angles (the model's
foot sites equal it, see tests; the FK point is the sole of the foot, so the floor lies at FK
z = −body height as on the kinematic body). ``LEVEL_FEET`` would turn them into the levelled
frame (heading kept, pitch and roll removed): a pitching trunk moves body-frame foot x by
~h·Δpitch, 3.5 mm per degree, but with the trunk held level this no longer matters. Analog load =
the normal force (N) of each foot–floor contact, decoded from the constraint forces after every
physics step and averaged over the control step (a 10 ms mean: single 2 ms steps of a bouncing
foot read 0 or 2× the mean). Contact = load > 1 N in this or the previous control step
(``CONTACT_HOLD``): a landing foot that bounces off for one step after touching would otherwise
leave the leg's swing and stance units both at 0 — the motivation network is neutrally stable
there — and the leg hangs in the air until it touches again (TCS at 0.75 m/s 0.65–0.75 without
the hold, 0.73–0.76 with it).

Amputation is data (DESIGN §5): ``params.leg_mask[k] = 0`` (i) makes the leg's servo hold a folded
stump posture, ignoring the controller's command, and (ii) disables its foot contact by setting
the foot geom's ``geom_margin`` to −1 km in a per-configuration copy of the model built inside
``advance`` (``model.replace``), so an amputated leg carries exactly zero ground force and every
mask runs in one compiled program.

Divergence guard: if after a control step any ``qpos``/``qvel`` is non-finite or
a velocity exceeds ``DIVERGED_VELOCITY``, the configuration is frozen at its last finite state and
``diverged`` is set (sticky); other configurations of a batch are unaffected.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

# MJX prints "Failed to import warp" to stdout when the optional warp backend is absent; send it
# to stderr so that stdout stays machine-readable (``walknet bench --json``).
with contextlib.redirect_stdout(sys.stderr):
    from mujoco import mjx

from walknet_jax import kinematics, legs
from walknet_jax.bodies import terrain as terrain_mod
from walknet_jax.bodies.terrain import MODEL_PATH
from walknet_jax.controller import clock, posture
from walknet_jax.struct import PyTreeNode
from walknet_jax.types import Config, Params, Sensors

Array = jax.Array

#: Foot sphere radius, m (must match the generator). The FK foot point is the sole: the sphere's
#: lowest point when the tibia is vertical (its centre lies one radius up the tibia).
FOOT_RADIUS = 0.02
#: Folded stump posture (α, β, γ) of an amputated leg, rad.
STUMP_POSTURE = np.array([0.0, 1.4, -1.2])
#: Largest distance between servo target and actual joint angle (anti-windup), rad.
MAX_LAG = 0.02
#: Saturation of the commanded joint velocity, rad/s.
MAX_JOINT_SPEED = 10.0
#: Report foot positions in the levelled body frame (heading kept, pitch and roll removed) instead
#: of the body frame. Off: with the trunk held level (pitch s.d. < 1° at 0.75 m/s) it changes
#: nothing measurable (TCS at 0.75 m/s 0.74/0.66/0.65/0.75 levelled vs 0.76/0.70/0.67/0.66).
LEVEL_FEET = False
#: A foot is in contact when its normal force exceeds this, N.
CONTACT_THRESHOLD = 1.0
#: Contact lasts at least two control steps (its release is delayed by one step, 10 ms).
CONTACT_HOLD = True
#: geom_margin of a disabled (amputated) foot, m: the contact never becomes active.
DISABLED_MARGIN = -1000.0
#: |qvel| above this (m/s or rad/s) counts as divergence.
DIVERGED_VELOCITY = 1000.0
#: The body has fallen when its height is below this fraction of the desired height, or when its
#: up axis tilts more than 60° (z component of body z < 0.5).
FALL_HEIGHT_FRACTION = 0.4
FALL_UP_Z = 0.5


class MjxBodyState(PyTreeNode):
    """Scan carry of the MJX body (one hexapod).

    Attributes:
        data: ``mjx.Data`` of the physics state (qpos (25,), qvel (24,), contacts, forces …).
        q_target: (6, 3) servo targets, rad.
        load: (6,) foot normal forces averaged over the last control step's physics steps, N.
        contact: (6,) ground contact 0/1 (``load`` above ``CONTACT_THRESHOLD`` in this or, when
            ``CONTACT_HOLD``, the previous control step).
        diverged: () bool, sticky: the state went non-finite and is frozen.
        step: () int32 control steps since the start (``sense`` reports ``step · ctrl_dt`` s;
            the physics' own ``data.time`` adds float32 substeps and is not used).
    """

    data: mjx.Data
    q_target: Array
    load: Array
    contact: Array
    diverged: Array
    step: Array


class _ModelInfo:
    """Static model facts (numpy): ids, limits, servo gains; built once per (impl, timestep)."""

    def __init__(self, mj_model: mujoco.MjModel, model: mjx.Model):
        self.mj_model = mj_model
        self.model = model
        name = lambda obj, n: mujoco.mj_name2id(mj_model, obj, n)
        self.foot_geoms = np.array(
            [name(mujoco.mjtObj.mjOBJ_GEOM, f"{n}_foot") for n in legs.LEG_NAMES]
        )
        self.foot_sites = np.array(
            [name(mujoco.mjtObj.mjOBJ_SITE, f"{n}_foot") for n in legs.LEG_NAMES]
        )
        self.torso = name(mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.kp = mj_model.actuator_gainprm[:, 0].reshape(6, 3).copy()
        self.kv = -mj_model.actuator_biasprm[:, 2].reshape(6, 3).copy()
        self.limits = mj_model.jnt_range[1:].reshape(6, 3, 2).copy()
        self.total_mass = float(mj_model.body_mass.sum())


def _check_impl(impl: str) -> None:
    if impl == "jax":
        return
    if impl == "warp":
        if (
            importlib.util.find_spec("warp") is None
            or importlib.util.find_spec("mujoco_warp") is None
        ):
            raise RuntimeError(
                "Config.impl='warp' needs the 'warp-lang' and 'mujoco-warp' packages, which are "
                "not installed; use Config.impl='jax' (default)."
            )
        return
    raise ValueError(f"Config.impl must be 'jax' or 'warp', got {impl!r}")


@functools.lru_cache(maxsize=8)
def load_model(impl: str = "jax", timestep: float = 0.002, terrain: tuple = ()) -> _ModelInfo:
    """The hexapod as ``mujoco.MjModel`` + ``mjx.Model`` with the given physics step (cached).

    Args:
        impl: MJX implementation, ``'jax'`` or ``'warp'`` (clear error if warp is absent).
        timestep: physics step, s (``cfg.ctrl_dt / cfg.n_substeps``).
        terrain: ``()`` for the flat floor of ``hexapod.xml``, else a ``walknet_jax.bodies.terrain``
            spec (``Config.terrain``) built into a variant of the same model.
    """
    _check_impl(impl)
    if terrain:
        mj_model = mujoco.MjModel.from_xml_string(terrain_mod.model_xml(terrain))
    else:
        mj_model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    mj_model.opt.timestep = timestep
    with jax.ensure_compile_time_eval():  # concrete arrays even when first called under jit
        return _ModelInfo(mj_model, mjx.put_model(mj_model, impl=impl))


def model_info(cfg: Config) -> _ModelInfo:
    """Cached model for a Config (its physics step is ``ctrl_dt / n_substeps``)."""
    return load_model(cfg.impl, round(cfg.ctrl_dt / cfg.n_substeps, 9), cfg.terrain)


def config_model(params: Params, cfg: Config) -> mjx.Model:
    """Per-configuration model: amputated feet get a contact margin that never activates.

    Vmappable: under ``vmap`` over params only ``geom_margin`` becomes batched.
    """
    info = model_info(cfg)
    present = params.leg_mask > 0.5
    margin = info.model.geom_margin.at[info.foot_geoms].set(
        jnp.where(present, 0.0, DISABLED_MARGIN)
    )
    return info.model.replace(geom_margin=margin)


def initial_joint_angles(params: Params) -> Array:
    """(6, 3) start posture: foot x = aep + start_phase·(pep − aep), y = foot_y.

    The FK foot point (the sole) lies ``body_height`` below the body origin, so the body stands at
    ``params.stance.body_height`` with the feet on the floor (as on the kinematic body).
    Amputated legs take the folded stump posture. Angles are clipped to the joint ranges.
    """
    sw = posture.adapted_swing(params)  # step ranges after amputation
    x = sw.aep_x_fw + params.start_phase * (sw.pep_x_fw - sw.aep_x_fw)
    q = kinematics.default_stance_posture(x, sw.foot_y, params.stance.body_height)
    q = jnp.clip(q, legs.JOINT_LIMITS[..., 0], legs.JOINT_LIMITS[..., 1])
    return jnp.where(params.leg_mask[:, None] > 0.5, q, jnp.asarray(STUMP_POSTURE))


def init(params: Params, cfg: Config, key: Array | None = None) -> MjxBodyState:
    """Initial state: default posture, body placed so the feet just touch the floor, at rest.

    No physics is run here (an ``mjx.forward`` would double the compiled program): contact forces
    are zero until the first ``advance``, so the very first ``sense`` reports zero load and no
    contact. The key is unused (the start is deterministic; vary ``params.start_phase`` instead).
    """
    del key
    info = model_info(cfg)
    q = initial_joint_angles(params)
    root = jnp.zeros(7, q.dtype).at[2].set(params.stance.body_height).at[3].set(1.0)
    data = mjx.make_data(info.model)
    data = data.replace(qpos=jnp.concatenate([root, q.reshape(-1)]), ctrl=q.reshape(-1))
    return MjxBodyState(
        data=data,
        q_target=q,
        load=jnp.zeros(6, q.dtype),
        contact=jnp.zeros(6, q.dtype),
        diverged=jnp.zeros((), bool),
        step=jnp.zeros((), jnp.int32),
    )


def press_down(cfg: Config, state: MjxBodyState, body: str, force) -> MjxBodyState:
    """The body state with a constant extra downward force on one model body (e.g. ``"L2_coxa"``).

    The force stays in ``data.xfrc_applied`` for the rest of the rollout (every physics step
    applies it): the "load one leg" experiment of rule 5 (seed Sect. 3.1–3.2).

    Args:
        cfg: configuration (selects the model).
        state: body state of one hexapod.
        body: MJCF body name.
        force: () downward force, N (≥ 0 presses down).
    """
    body_id = mujoco.mj_name2id(model_info(cfg).mj_model, mujoco.mjtObj.mjOBJ_BODY, body)
    if body_id < 0:
        raise ValueError(f"no body {body!r} in the MJX model")
    xfrc = state.data.xfrc_applied.at[body_id, 2].set(-force)
    return state.replace(data=state.data.replace(xfrc_applied=xfrc))


def _rotation(qpos: Array) -> Array:
    """(3, 3) body-to-world rotation from the freejoint quaternion (w, x, y, z)."""
    w, x, y, z = qpos[3], qpos[4], qpos[5], qpos[6]
    n = jnp.sqrt(w * w + x * x + y * y + z * z) + 1e-12
    w, x, y, z = w / n, x / n, y / n, z / n
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def tilt(rot: Array) -> Array:
    """(3, 3) pitch-and-roll part of a body-to-world rotation: body frame → levelled body frame
    (z vertical, x the horizontal heading), i.e. ``R_z(−yaw) · rot``."""
    heading = jnp.arctan2(rot[1, 0], rot[0, 0])
    c, s = jnp.cos(heading), jnp.sin(heading)
    unyaw = jnp.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]], rot.dtype)
    return unyaw @ rot


def foot_normal_forces(cfg: Config, data: mjx.Data) -> Array:
    """(6,) normal force of each foot–floor contact, N (0 when the contact is inactive).

    A foot may be either geom of a contact: MJX orders a pair by geom type, so the plane floor
    comes first but a box (terrain, ``walknet_jax.bodies.terrain``) comes after the sphere foot.
    """
    from mujoco.mjx._src import support  # private, but the only contact-force decoder in MJX

    info = model_info(cfg)
    force, idx = support.contact_force_dim(info.model, data, 3)
    geom = data._impl.contact.geom[idx]
    feet = jnp.asarray(info.foot_geoms)[None, :]
    onehot = ((geom[:, 1:2] == feet) | (geom[:, 0:1] == feet)).astype(force.dtype)
    return jnp.maximum(force[:, 0], 0.0) @ onehot


def sense(params: Params, cfg: Config, state: MjxBodyState) -> Sensors:
    """Sensors of one hexapod from its physics state (DESIGN §4.1)."""
    del params
    d = state.data
    q = d.qpos[7:].reshape(6, 3)
    rot = _rotation(d.qpos)
    v_body = rot.T @ d.qvel[:3]  # freejoint linear velocity is in the world frame
    yaw_rate = (rot @ d.qvel[3:6])[2]  # angular velocity is in the body frame
    load = state.load
    feet = kinematics.forward_kinematics(q)
    if LEVEL_FEET:
        feet = feet @ tilt(rot).T
    return Sensors(
        joint_angles=q,
        joint_velocities=d.qvel[6:].reshape(6, 3),
        foot_positions=feet,
        contact=state.contact,
        load=load,
        body_velocity=jnp.stack([v_body[0], v_body[1], yaw_rate]),
        body_height=d.qpos[2],
        time=clock.seconds(state.step, cfg.ctrl_dt),
    )


def _is_bad(data: mjx.Data) -> Array:
    finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
    return ~finite | (jnp.max(jnp.abs(jnp.nan_to_num(data.qvel, nan=0.0))) > DIVERGED_VELOCITY)


def advance(params: Params, cfg: Config, state: MjxBodyState, commands) -> MjxBodyState:
    """One control step: integrate the servo targets and run ``cfg.n_substeps`` physics steps.

    Args:
        params: ``leg_mask`` (amputation), read per configuration.
        cfg: ``ctrl_dt``, ``n_substeps``, ``impl``.
        state: current body state.
        commands: ``commands.joint_velocities`` (6, 3) desired joint velocities, rad/s.
    """
    info = model_info(cfg)
    model = config_model(params, cfg)
    present = params.leg_mask[:, None] > 0.5
    qd = jnp.clip(commands.joint_velocities, -MAX_JOINT_SPEED, MAX_JOINT_SPEED)
    qd = jnp.where(present, qd, 0.0)
    lo, hi = jnp.asarray(info.limits[..., 0]), jnp.asarray(info.limits[..., 1])
    stump = jnp.broadcast_to(jnp.asarray(STUMP_POSTURE), (6, 3))
    feedforward = jnp.asarray(info.kv / info.kp) * qd
    sim_dt = cfg.ctrl_dt / cfg.n_substeps
    q0 = state.q_target

    def substep(data, s):
        target = jnp.clip(q0 + (s + 1.0) * sim_dt * qd, lo, hi)
        ctrl = jnp.where(present, target + feedforward, stump)
        data = mjx.step(model, data.replace(ctrl=ctrl.reshape(-1)))
        return data, foot_normal_forces(cfg, data)

    data, loads = jax.lax.scan(substep, state.data, jnp.arange(cfg.n_substeps, dtype=q0.dtype))
    load = jnp.mean(loads, axis=0)
    touching = load > CONTACT_THRESHOLD
    if CONTACT_HOLD:
        touching = touching | (state.load > CONTACT_THRESHOLD)
    q = data.qpos[7:].reshape(6, 3)
    target = jnp.clip(q0 + cfg.ctrl_dt * qd, lo, hi)
    target = jnp.where(present, jnp.clip(target, q - MAX_LAG, q + MAX_LAG), stump)
    # Divergence guard: freeze at the last finite state (sticky flag).
    frozen = state.diverged | _is_bad(data)
    keep = lambda old, new: jnp.where(frozen, old, new)
    return MjxBodyState(
        data=jax.tree_util.tree_map(keep, state.data, data),
        q_target=keep(state.q_target, target),
        load=keep(state.load, load),
        contact=keep(state.contact, touching.astype(q0.dtype)),
        diverged=frozen,
        step=state.step + 1,
    )


#: A foot within this distance (m²-scaled cross product) outside an edge's line still counts as on
#: its inner side (as ``kinematic.HULL_TOLERANCE``): the two end points of a two-foot support and
#: collinear feet, whose side is zero up to float32 rounding, must not reject a hull edge.
HULL_TOLERANCE = 1e-6


def _support_margin(points: Array, present: Array, com: Array) -> Array:
    """Signed distance (m) of ``com`` (2,) to the convex hull of ``points[present]`` (6, 2).

    > 0 inside. An edge i→j is a hull edge when every other present point lies to its left; the
    margin is the smallest signed distance to such edges (exact inside; outside a lower bound in
    magnitude). Two points give minus the distance to their line; one gives minus the distance
    to it. Computed relative to ``com``: world coordinates grow as the body walks, and their
    float32 rounding would otherwise decide the side of collinear points.
    """
    p = points - com[None, :]
    d = p[None, :, :] - p[:, None, :]  # [i, j] = p_j − p_i
    cross = d[:, :, None, 0] * d[:, None, :, 1] - d[:, :, None, 1] * d[:, None, :, 0]
    other = present[None, None, :] & (jnp.arange(6)[None, None, :] != jnp.arange(6)[:, None, None])
    left = jnp.all(jnp.where(other, cross >= -HULL_TOLERANCE, True), axis=-1)
    length = jnp.sqrt(jnp.sum(d**2, axis=-1)) + 1e-9
    c = -p[:, None, :]  # com − p_i
    dist = (d[..., 0] * c[..., 1] - d[..., 1] * c[..., 0]) / length
    valid = left & present[:, None] & present[None, :] & ~jnp.eye(6, dtype=bool)
    point_dist = -jnp.min(jnp.where(present, jnp.linalg.norm(p, axis=-1), 1e3))
    return jnp.where(jnp.any(valid), jnp.min(jnp.where(valid, dist, 1e3)), point_dist)


def diagnostics(params: Params, cfg: Config, state: MjxBodyState) -> dict[str, Array]:
    """Per-step scalars: world pose ``x, y, z, yaw``, forward speed ``vx`` (m/s, body frame),
    ``stability_margin`` (m, CoM to the support polygon of contacting feet), ``fell``,
    ``diverged``."""
    d = state.data
    rot = _rotation(d.qpos)
    feet_world = d.qpos[:3] + kinematics.forward_kinematics(d.qpos[7:].reshape(6, 3)) @ rot.T
    info = model_info(cfg)
    loaded = state.load > CONTACT_THRESHOLD
    com = d.subtree_com[info.torso][:2]
    margin = _support_margin(feet_world[:, :2], loaded, com)
    fell = (d.qpos[2] < FALL_HEIGHT_FRACTION * params.stance.body_height) | (rot[2, 2] < FALL_UP_Z)
    return {
        "x": d.qpos[0],
        "y": d.qpos[1],
        "z": d.qpos[2],
        "yaw": jnp.arctan2(rot[1, 0], rot[0, 0]),
        "vx": (rot.T @ d.qvel[:3])[0],
        "stability_margin": margin,
        "fell": fell,
        "diverged": state.diverged,
    }
