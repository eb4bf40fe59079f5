"""MuJoCo-rendered pictures of a walking hexapod: video (MP4, GIF) and filmstrip (PNG).

The recorded posture of a closed-loop run (``hexapod_view.trajectory``: root pose and the 18
joint angles per control step, for either body) is replayed in the MJX model
(``walknet_jax/bodies/models/hexapod.xml``) and drawn by ``mujoco.Renderer`` offscreen, with

* a tracking camera that follows the trunk (``mjCAMERA_TRACKING``) from the front left,
* a chequered floor (so that walking shows against the ground) and a sky box,
* legs coloured by their state: stance dark, swing red, an amputated leg's stump pale grey,
  the trunk blue.

The colours and textures are added to a copy of the model for rendering only (``mujoco.MjSpec``);
the physics model is untouched, so ``qpos`` means the same in both.

OpenGL backend (``MUJOCO_GL``): MuJoCo picks its GL context when it is first imported, so
:func:`select_backend` must run before anything imports ``mujoco``. It keeps a ``MUJOCO_GL``
the user set; otherwise it tries EGL first on a GPU machine and OSMesa first on a CPU, each in
a short subprocess that opens a 16×16 context, and sets ``MUJOCO_GL`` to the first that works.
Without any backend the caller falls back to the matplotlib stick figure
(``hexapod_view.stick_frames``) and says so.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

BACKENDS = ("egl", "osmesa")
#: RGBA of the trunk, a stance leg, a swinging leg and an amputated leg's stump.
BODY_RGBA = (0.15, 0.35, 0.90, 1.0)
STANCE_RGBA = (0.15, 0.15, 0.15, 1.0)
SWING_RGBA = (0.90, 0.15, 0.10, 1.0)
STUMP_RGBA = (0.75, 0.75, 0.75, 0.5)
#: Tracking camera: distance (m), azimuth and elevation (degrees; MuJoCo's convention).
CAMERA = {"distance": 1.9, "azimuth": -125.0, "elevation": -22.0}
_PROBE_XML = '<mujoco><worldbody><geom size="1 1 1" type="plane"/></worldbody></mujoco>'
_PROBE = (
    f"import mujoco; m = mujoco.MjModel.from_xml_string({_PROBE_XML!r}); "
    "r = mujoco.Renderer(m, 16, 16); r.update_scene(mujoco.MjData(m)); r.render(); r.close()"
)


@dataclasses.dataclass(frozen=True)
class Backend:
    """The GL backend chosen for MuJoCo: ``name`` (``'egl'``, ``'osmesa'``, … or ``None`` when
    none works) and a one-line ``message`` saying what was tried."""

    name: str | None
    message: str


def _gpu_present() -> bool:
    """Whether an NVIDIA GPU is visible (without starting JAX: the probes fork afterwards)."""
    if "cpu" in os.environ.get("JAX_PLATFORMS", "").lower().split(","):
        return False
    return Path("/dev/nvidiactl").exists() or shutil.which("nvidia-smi") is not None


def _probe(backend: str, timeout: float = 60.0) -> str | None:
    """None when a ``backend`` context opens in a fresh interpreter, else the reason."""
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)
    with warnings.catch_warnings():
        # JAX warns on any fork once it runs threads; this child execs a new interpreter at once.
        warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
        try:
            res = subprocess.run(
                [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                timeout=timeout, check=False,
            )  # fmt: skip
        except subprocess.TimeoutExpired:
            return "timed out"
    if res.returncode == 0:
        return None
    lines = [line for line in res.stderr.strip().splitlines() if line.strip()]
    return lines[-1][:160] if lines else f"exit status {res.returncode}"


def select_backend(prefer: str | None = None) -> Backend:
    """Choose MuJoCo's offscreen GL backend and set ``MUJOCO_GL`` (before ``mujoco`` is imported).

    Args:
        prefer: ``'egl'``, ``'osmesa'`` or None (EGL first on a GPU machine, OSMesa first on a
            CPU). Ignored when ``MUJOCO_GL`` is already set.

    Returns:
        The chosen :class:`Backend` (``name`` None: no backend opens a context).
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if "mujoco" in sys.modules:  # too late to choose: test what the import picked
        return _current_backend(chosen or "glfw")
    if chosen:
        reason = _probe(chosen)
        if reason is None:
            return Backend(chosen, f"MuJoCo renderer, MUJOCO_GL={chosen} (set by the user)")
        return Backend(None, f"MUJOCO_GL={chosen} (set by the user) does not open: {reason}")
    order = list(BACKENDS) if _gpu_present() else list(reversed(BACKENDS))
    if prefer in BACKENDS:
        order.remove(prefer)
        order.insert(0, prefer)
    failed = []
    for name in order:
        reason = _probe(name)
        if reason is None:
            os.environ["MUJOCO_GL"] = name
            return Backend(name, f"MuJoCo renderer, MUJOCO_GL={name}")
        failed.append(f"{name}: {reason}")
    return Backend(None, "no OpenGL backend for MuJoCo (" + "; ".join(failed) + ")")


def _current_backend(name: str) -> Backend:
    """The backend of an already imported ``mujoco``: does a small context open?"""
    import mujoco

    try:
        model = mujoco.MjModel.from_xml_string(_PROBE_XML)
        renderer = mujoco.Renderer(model, 16, 16)
        renderer.close()
    except Exception as err:  # noqa: BLE001 - any GL failure means: no backend
        return Backend(None, f"no OpenGL context for MuJoCo (MUJOCO_GL={name}): {err}")
    return Backend(name, f"MuJoCo renderer, MUJOCO_GL={name}")


def render_model(width: int, height: int):
    """The hexapod model with a chequered floor, sky box, coloured trunk and a large enough
    offscreen buffer (``mujoco.MjModel``; same ``qpos`` layout as the physics model)."""
    import mujoco

    from walknet_jax.bodies import mjx_body

    spec = mujoco.MjSpec.from_file(str(mjx_body.MODEL_PATH))
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.82, 0.82, 0.80], rgb2=[0.62, 0.64, 0.66], width=256, height=256,
    )  # fmt: skip
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.86, 0.88, 0.90], rgb2=[1, 1, 1],
        width=64, height=64,
    )  # fmt: skip
    grid = spec.add_material(name="grid", texrepeat=[4, 4], reflectance=0.05)
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    for geom in spec.geoms:
        if geom.name == "floor":
            geom.material = "grid"
            geom.size = [0, 0, 0.05]  # infinite plane, grid lines every 0.25 m (texrepeat)
            geom.rgba = [1, 1, 1, 1]
        elif geom.name == "torso":
            geom.rgba = list(BODY_RGBA)
    return spec.compile()


def leg_geoms(model) -> list[np.ndarray]:
    """Geom ids of each leg (coxa, femur, tibia, foot), in leg order L1 … R3."""
    import mujoco

    from walknet_jax import legs

    out = []
    for leg in legs.LEG_NAMES:
        names = [f"{leg}_{part}" for part in ("coxa", "femur", "tibia", "foot")]
        out.append(np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names]))
    return out


def frame_indices(n_steps: int, ctrl_dt: float, fps: float) -> np.ndarray:
    """Control steps shown at ``fps`` frames per second of simulated time (real-time video)."""
    stride = max(1, round(1.0 / (fps * ctrl_dt)))
    return np.arange(0, n_steps, stride)


def frames(
    traj: dict,
    leg_mask=None,
    width: int = 480,
    height: int = 360,
    fps: float = 25.0,
    ctrl_dt: float = 0.01,
    camera: dict | None = None,
) -> tuple[list[np.ndarray], np.ndarray]:
    """Offscreen MuJoCo renders of a :func:`hexapod_view.trajectory` (needs a GL backend).

    Args:
        traj: ``qpos`` (T, 25), ``swinging`` (T, 6), ``time`` (T,) of a recorded run.
        leg_mask: (6,) 1 = present; absent legs are drawn as pale stumps (default all present).
        width: image width, px.
        height: image height, px.
        fps: frames per second of simulated time.
        ctrl_dt: control period of the record, s.
        camera: tracking camera ``distance`` (m), ``azimuth``, ``elevation`` (deg); default
            :data:`CAMERA`.

    Returns:
        (list of (height, width, 3) uint8 images, (n,) their times in s).
    """
    import mujoco

    model = render_model(width, height)
    data = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    for key, value in (camera or CAMERA).items():
        setattr(cam, key, value)
    mask = np.ones(6) if leg_mask is None else np.asarray(leg_mask)
    geoms = leg_geoms(model)
    idx = frame_indices(len(traj["time"]), ctrl_dt, fps)
    renderer = mujoco.Renderer(model, height, width)
    images = []
    try:
        for i in idx:
            for k, ids in enumerate(geoms):
                swinging = traj["swinging"][i][k] > 0.5
                rgba = STUMP_RGBA if mask[k] < 0.5 else SWING_RGBA if swinging else STANCE_RGBA
                model.geom_rgba[ids] = rgba
            data.qpos[:] = traj["qpos"][i]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return images, np.asarray(traj["time"])[idx]


def write_video(images: list[np.ndarray], path: Path, fps: float) -> Path:
    """Write frames as MP4 (H.264 through imageio-ffmpeg) or GIF (by the suffix of ``path``)."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stack = np.stack(images)
    if path.suffix.lower() != ".gif":  # H.264 (yuv420p) needs even sizes
        stack = stack[:, : stack.shape[1] // 2 * 2, : stack.shape[2] // 2 * 2]
    if path.suffix.lower() == ".gif":
        iio.imwrite(path, stack, duration=1000.0 / fps, loop=0)
    elif path.suffix.lower() in (".mp4", ".m4v", ".mov"):
        with warnings.catch_warnings():  # imageio-ffmpeg runs its ffmpeg binary as a subprocess
            warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
            # macro_block_size=1: keep the size as rendered (no upscaling to multiples of 16).
            iio.imwrite(path, stack, fps=fps, codec="libx264", macro_block_size=1, plugin="FFMPEG")
    else:
        raise ValueError(f"video must be .mp4 or .gif, got {path.name!r}")
    return path


def filmstrip(images: list[np.ndarray], times: np.ndarray, n: int = 5, title: str | None = None):
    """Figure of ``n`` equally spaced frames side by side, each labelled with its time."""
    from matplotlib.figure import Figure

    n = max(1, min(n, len(images)))
    pick = np.linspace(0, len(images) - 1, n).round().astype(int)
    h, w = images[0].shape[:2]
    fig = Figure(figsize=(2.6 * n * w / h, 2.6 + (0.35 if title else 0.0)), layout="constrained")
    for j, i in enumerate(pick):
        ax = fig.add_subplot(1, n, j + 1)
        ax.imshow(images[i])
        ax.set_axis_off()
        ax.set_title(f"t = {times[i]:.2f} s", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
