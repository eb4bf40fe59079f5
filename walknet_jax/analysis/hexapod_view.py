"""The walking hexapod of notebook 04: posture trajectories and stick figures.

``trajectory`` records the whole posture (root pose + 18 joint angles) of a closed-loop run at
every control step, for either body; ``draw_hexapod``, ``frame_view``, ``filmstrip`` and
``animation`` draw it as a 3-D stick figure with matplotlib (works without OpenGL), and
``stick_frames`` turns it into video frames; ``render.py`` renders it with MuJoCo's own renderer
where an OpenGL context exists.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from walknet_jax import kinematics, legs
from walknet_jax.bodies import get_body
from walknet_jax.rollout import closed_loop_step, initial_state
from walknet_jax.types import Config, Params


def trajectory(params: Params, cfg: Config, seed: int = 0) -> dict[str, np.ndarray]:
    """Closed-loop run that also records the posture, one sample per control step from t = 0.

    Returns:
        dict of numpy arrays: ``qpos`` (T, 25) = world position (3), orientation quaternion
        w, x, y, z (4) and the 18 joint angles (α, β, γ per leg); ``time`` (T,) s; ``swinging``
        (T, 6); ``fell``, ``diverged`` (T,). Works for both bodies (the kinematic body's pose is
        planar: height = ``body_height``, yaw only).
    """
    return jax.tree_util.tree_map(np.asarray, _trajectory(params, cfg, jax.random.key(seed)))


def _quat_yaw(yaw):
    return jnp.stack([jnp.cos(yaw / 2), 0.0 * yaw, 0.0 * yaw, jnp.sin(yaw / 2)])


def _trajectory_impl(params: Params, cfg: Config, key):
    body = get_body(cfg.body)

    def step(carry, _):
        ctrl, state = carry
        sensors = body.sense(params, cfg, state)
        diag = body.diagnostics(params, cfg, state)
        if cfg.body == "mjx":
            root = state.data.qpos[:7]
        else:
            pos = jnp.stack([diag["x"], diag["y"], params.stance.body_height])
            root = jnp.concatenate([pos, _quat_yaw(diag["yaw"])])
        out = {
            "time": sensors.time,
            "qpos": jnp.concatenate([root, sensors.joint_angles.reshape(-1)]),
            "swinging": ctrl.swinging,
            "fell": diag["fell"],
            "diverged": diag["diverged"],
        }
        return closed_loop_step(params, cfg, body, carry), out

    return jax.lax.scan(step, initial_state(params, cfg, key), None, length=cfg.n_steps)[1]


_trajectory = jax.jit(_trajectory_impl, static_argnames=("cfg",))


def _rotation(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def stick_points(qpos: np.ndarray) -> np.ndarray:
    """(6, 3, 3) world positions of coxa, femur–tibia joint and foot of every leg, m."""
    q = np.asarray(qpos[7:], float).reshape(6, 3)
    chain = np.stack(
        [legs.COXA_POSITIONS, kinematics.knee_positions(q), kinematics.forward_kinematics(q)],
        axis=1,
    )
    return qpos[:3] + chain @ _rotation(qpos[3:7]).T


def draw_hexapod(ax, qpos: np.ndarray, swinging=None, leg_mask=None, title=None) -> None:
    """Draw one stick-figure hexapod on a 3-D axes (swinging legs red, stance legs black)."""
    pts = stick_points(qpos)
    mask = np.ones(6) if leg_mask is None else np.asarray(leg_mask)
    sw = np.zeros(6) if swinging is None else np.asarray(swinging)
    ax.cla()
    outline = pts[[0, 1, 2, 5, 4, 3, 0], 0]  # coxae around the body
    ax.plot(outline[:, 0], outline[:, 1], outline[:, 2], color="tab:blue", lw=3)
    for k in range(6):
        p = pts[k] if mask[k] > 0.5 else pts[k, :2]  # an amputated leg: grey stump
        color = "0.7" if mask[k] < 0.5 else "tab:red" if sw[k] > 0.5 else "k"
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "-o", ms=2, color=color)
    cx, cy = qpos[0], qpos[1]
    ax.set(xlim=(cx - 0.6, cx + 0.6), ylim=(cy - 0.6, cy + 0.6), zlim=(0.0, 0.5))
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.set_box_aspect((1.2, 1.2, 0.5))
    if title:
        ax.set_title(title, fontsize=9)


def walk_check(traj: dict, velocity: float, min_fraction: float = 0.3) -> tuple[bool, str]:
    """Did the hexapod of a :func:`trajectory` walk? (No fall, no divergence, forward progress
    of at least ``min_fraction`` of the commanded distance.) Returns (ok, one-line reason)."""
    t = float(traj["time"][-1])
    dist = float(traj["qpos"][-1, 0] - traj["qpos"][0, 0])
    if np.any(traj["diverged"]):
        return False, "the physics diverged"
    if np.any(traj["fell"]):
        return False, f"it fell (t = {traj['time'][np.argmax(traj['fell'])]:.2f} s)"
    if dist < min_fraction * velocity * t:
        return False, f"it moved {dist:.2f} m of the commanded {velocity * t:.2f} m"
    return True, f"it walked {dist:.2f} m in {t:.1f} s (commanded {velocity * t:.2f} m)"


def frame_view(traj: dict, time_s: float, leg_mask=None) -> Figure:
    """Time-slider callback of notebook 04: the stick-figure hexapod at ``time_s``."""
    fig = Figure(figsize=(5.0, 4.2), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    i = int(np.clip(np.searchsorted(traj["time"], time_s), 0, len(traj["time"]) - 1))
    title = f"t = {traj['time'][i]:.2f} s (red: swing)"
    draw_hexapod(ax, traj["qpos"][i], traj["swinging"][i], leg_mask, title)
    ax.view_init(elev=25, azim=-60)
    return fig


def filmstrip(traj: dict, n: int = 4, leg_mask=None, title: str | None = None) -> Figure:
    """Figure of ``n`` equally spaced stick-figure snapshots of a :func:`trajectory`."""
    fig = Figure(figsize=(3.2 * n, 3.4), layout="constrained")
    idx = np.linspace(0, len(traj["time"]) - 1, n).astype(int)
    for j, i in enumerate(idx):
        ax = fig.add_subplot(1, n, j + 1, projection="3d")
        draw_hexapod(
            ax, traj["qpos"][i], traj["swinging"][i], leg_mask, f"t = {traj['time'][i]:.2f} s"
        )
        ax.view_init(elev=25, azim=-60)
    if title:
        fig.suptitle(title)
    return fig


def animation(traj: dict, n_frames: int, leg_mask=None, title: str = ""):
    """``matplotlib.animation.FuncAnimation`` of a :func:`trajectory` (``.to_jshtml()``,
    ``.save('x.gif', writer='pillow')``)."""
    from matplotlib.animation import FuncAnimation

    fig = Figure(figsize=(5.0, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    idx = np.linspace(0, len(traj["time"]) - 1, n_frames).astype(int)

    def frame(i):
        k = idx[i]
        draw_hexapod(
            ax,
            traj["qpos"][k],
            traj["swinging"][k],
            leg_mask,
            f"{title} t = {traj['time'][k]:.2f} s",
        )
        ax.view_init(elev=25, azim=-60)

    step = float(traj["time"][idx[1]] - traj["time"][idx[0]]) if n_frames > 1 else 0.1
    return FuncAnimation(fig, frame, frames=n_frames, interval=1000 * step)


def stick_frames(
    traj: dict,
    leg_mask=None,
    width: int = 480,
    height: int = 360,
    fps: float = 25.0,
    ctrl_dt: float = 0.01,
) -> tuple[list[np.ndarray], np.ndarray]:
    """Stick-figure frames of a :func:`trajectory` as images, for video without OpenGL.

    The same frame times as ``render.frames`` (``render.frame_indices``).

    Returns:
        (list of (height, width, 3) uint8 images, (n,) their times in s).
    """
    from walknet_jax.bodies.render import frame_indices

    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    idx = frame_indices(len(traj["time"]), ctrl_dt, fps)
    images = []
    for i in idx:
        title = f"t = {traj['time'][i]:.2f} s (red: swing)"
        draw_hexapod(ax, traj["qpos"][i], traj["swinging"][i], leg_mask, title)
        ax.view_init(elev=25, azim=-60)
        canvas.draw()
        images.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    return images, np.asarray(traj["time"])[idx]
