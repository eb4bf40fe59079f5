"""The fly Spotlight clip (``data/spotlight_behavior_clip.npz``): swing/stance extraction, its gait
statistics, and the fly-scaled preset with its time and length scaling.

Data: 2.0 s of a freely walking *Drosophila* at 330 fps (Spotlight motion capture, trial
20250613-fly1b-012), from flygym 2.1.1 (NeLy-EPFL; Wang-Chen et al. 2024, Nat Methods
21:2353–2362), Apache-2.0 (``data/LICENSE.flygym``; provenance in ``data/README.md``).

Extraction: the tarsus-tip (``tarsus5``) x coordinate of each leg in the fly's ego frame
(x anterior), Gaussian-smoothed (σ = 1 frame ≈ 3 ms), differentiated; a leg swings while its
tip moves anteriorly (``v_x > 0``), and stands while it moves back with the ground; runs shorter
than 4 frames (12 ms) are merged into their neighbours. Statistics use ``t ≥ 0.75 s`` (the fly
settles into a steady tripod then). Leg order of the clip ``lf lm lh rf rm rh`` is the project's
``L1 L2 L3 R1 R2 R3``.

Scaling to the Hector-scale model (documented choices, not fitted):

- **time**: ``t_fly = TIME_SCALE · t_model`` with ``TIME_SCALE = 1/8``: the tuned preset's
  fastest regular tripod (period ≈ 0.70 s at 0.75 m/s) maps onto the fly's ≈ 11 Hz. Phases and
  duty factors are dimensionless and unaffected; periods and durations of the model are
  compared after multiplying by ``TIME_SCALE``.
- **length**: ``x_fly = length_scale() · x_model``, the ratio of the fly's mean femur + tibia
  length in the clip (keypoints assumed in mm, converted to m) to Hector's 0.56 m (≈ 1/500);
  speeds scale by ``length_scale() / TIME_SCALE``.
"""

from __future__ import annotations

import itertools
from importlib import resources
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d

from walknet_jax import legs, presets
from walknet_jax.analysis import gait
from walknet_jax.types import Params

CLIP_FILE = "spotlight_behavior_clip.npz"
TIME_SCALE = 1.0 / 8.0
#: Settled part of the clip used for statistics, s.
TRANSIENT = 0.75
SMOOTH_FRAMES = 1.0
#: Velocity of the fly-scaled preset (Hector scale, m/s): the tuned preset's regular tripod.
FLY_VELOCITY = 0.7
#: Published values the clip is checked against (data README; Isakov et al. 2016 phases).
EXPECTED = {
    "period_s": (0.088, 0.092),
    "swing_s": (0.030, 0.039),
    "duty": (0.59, 0.67),
    "phase_L2": 0.58,
    "phase_L3": 0.13,
    "phase_R1": 0.49,
    "phase_R2": 0.08,
    "phase_R3": 0.66,
}


def clip_path() -> Path:
    """Path of the packaged clip."""
    return Path(str(resources.files("walknet_jax") / "data" / CLIP_FILE))


def load_clip(path: str | Path | None = None) -> dict:
    """Arrays of the clip: ``egoxyz`` (T, 30, 3) forward-kinematics keypoints, ``fps``, ``legs``."""
    with np.load(path or clip_path(), allow_pickle=True) as z:
        return {
            "egoxyz": np.asarray(z["fwdkin_egoxyz"], float),
            "fps": float(z["data_fps"]),
            "legs": [str(x) for x in z["legs"]],
            "trial": str(z["experiment_trial"]),
        }


def tarsus_tips(egoxyz: np.ndarray) -> np.ndarray:
    """(T, 6, 3) tarsus-tip positions (the 5th keypoint of each leg's five)."""
    return np.asarray(egoxyz)[:, 4::5, :]


def extract_swing(
    tip_x: np.ndarray, fps: float, smooth_frames: float = SMOOTH_FRAMES, min_frames: int = 4
) -> np.ndarray:
    """Swing (1) / stance (0) record from tarsus-tip x positions.

    Args:
        tip_x: (T, 6) tip x in the ego frame (x anterior), any length unit.
        fps: frame rate, Hz.
        smooth_frames: Gaussian smoothing σ of the positions, frames.
        min_frames: swing or stance runs shorter than this are merged into their neighbours.

    Returns:
        (T, 6) float 0/1 record (1 = tip moving anteriorly = swing).
    """
    xs = gaussian_filter1d(np.asarray(tip_x, float), smooth_frames, axis=0)
    vx = np.gradient(xs, 1.0 / fps, axis=0)
    sw = vx > 0
    for k in range(sw.shape[1]):
        col = sw[:, k]
        for _ in range(2):  # remove short blips of either state
            d = np.diff(np.concatenate([[~col[0]], col, [~col[-1]]]).astype(np.int8))
            starts = np.flatnonzero(d != 0)
            for a, b in itertools.pairwise(starts):
                if b - a < min_frames and a > 0 and b < col.size:
                    col[a:b] = ~col[a]
        sw[:, k] = col
    return sw.astype(float)


def clip_record(path=None) -> tuple[np.ndarray, float]:
    """(T, 6) swing record of the clip and its sample interval (s)."""
    clip = load_clip(path)
    return extract_swing(tarsus_tips(clip["egoxyz"])[..., 0], clip["fps"]), 1.0 / clip["fps"]


def clip_stats(path=None) -> dict:
    """DESIGN §6.1 statistics of the clip (``gait.summarize`` after ``TRANSIENT``), fly time."""
    sw, dt = clip_record(path)
    return gait.summarize(sw, dt, transient=TRANSIENT)


def stance_speed(path=None) -> float:
    """Median backward tip speed during stance, in clip length units per s (≈ body speed)."""
    clip = load_clip(path)
    x = gaussian_filter1d(tarsus_tips(clip["egoxyz"])[..., 0], SMOOTH_FRAMES, axis=0)
    vx = np.gradient(x, 1.0 / clip["fps"], axis=0)
    sw, _ = clip_record(path)
    t0 = int(TRANSIENT * clip["fps"])
    return float(np.median(-vx[t0:][sw[t0:] < 0.5]))


def leg_length(path=None) -> float:
    """Mean femur + tibia length of the fly's legs in the clip (clip units, assumed mm)."""
    kp = load_clip(path)["egoxyz"]
    seg = np.linalg.norm(np.diff(kp.reshape(kp.shape[0], 6, 5, 3), axis=2), axis=-1)
    return float(np.mean(seg[:, :, 1] + seg[:, :, 2]))


def length_scale(path=None) -> float:
    """Fly length per model length (dimensionless): fly femur+tibia (mm → m) / Hector's 0.56 m."""
    return leg_length(path) * 1e-3 / float(legs.FEMUR_LENGTH + legs.TIBIA_LENGTH)


def model_targets(path=None) -> dict:
    """The clip's statistics in model units: durations divided by ``TIME_SCALE``."""
    s = clip_stats(path)
    out = {k: s[k] for k in ("duty", "phase_L2", "phase_L3", "phase_R1", "phase_R2", "phase_R3")}
    for k in ("period_s", "swing_s", "stance_s"):
        out[k] = s[k] / TIME_SCALE
    return out


def fly_preset(velocity: float = FLY_VELOCITY) -> Params:
    """The fly-scaled starting point: the tuned preset at its regular-tripod velocity.

    Geometry stays Hector scale (lengths map by :func:`length_scale`, times by ``TIME_SCALE``);
    the fit then moves velocity, swing speed and coordination parameters (``fit.targets``).
    """
    return presets.get_preset("tuned", velocity)
