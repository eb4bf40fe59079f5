"""``walknet render``: MuJoCo offscreen frames through OSMesa, checked pixel by pixel, and the
stick-figure fallback.

The render runs the CLI in a fresh interpreter with ``MUJOCO_GL=osmesa`` (MuJoCo picks its GL
backend when first imported, so this test process, which has imported it already, cannot
switch). The kinematic body keeps the compile short; the frames are the same MuJoCo model
replayed from the recorded posture as for the MJX body (notebook 04 renders an MJX walk).
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from walknet_jax import cli
from walknet_jax.bodies import render

DURATION, FPS, W, H = 1.2, 10, 160, 120


def _body_pixels(frame: np.ndarray) -> np.ndarray:
    """Boolean image of trunk-coloured (saturated blue, ``render.BODY_RGBA``) pixels."""
    rgb = frame.astype(int)
    return (rgb[..., 2] - rgb[..., 0] > 90) & (rgb[..., 2] - rgb[..., 1] > 50)


@pytest.fixture(scope="module")
def osmesa_render(tmp_path_factory):
    out = tmp_path_factory.mktemp("render") / "walk.mp4"
    env = dict(os.environ, MUJOCO_GL="osmesa", JAX_PLATFORMS="cpu", MPLBACKEND="Agg")
    env.pop("PYOPENGL_PLATFORM", None)
    args = ["render", "--body", "kinematic", "--velocity", "0.4", "--duration", str(DURATION)]
    args += ["--fps", str(FPS), "--width", str(W), "--height", str(H), "--frames", "3"]
    res = subprocess.run(
        [sys.executable, "-m", "walknet_jax.cli", *args, "--out", str(out)],
        env=env, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    return out, res.stdout


def test_render_uses_osmesa_and_writes_video_and_filmstrip(osmesa_render):
    out, stdout = osmesa_render
    assert "rendered with MuJoCo renderer, MUJOCO_GL=osmesa" in stdout, stdout
    strip = out.with_name("walk_filmstrip.png")
    assert strip.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and strip.stat().st_size > 10_000
    frames = iio.imread(out)
    assert frames.shape == (round(DURATION * FPS), H, W, 3)


def test_frames_show_the_hexapod_and_move(osmesa_render):
    out, _ = osmesa_render
    frames = iio.imread(out)
    for f in frames:
        assert f.std() > 10.0  # not blank: floor, sky and robot
        body = _body_pixels(f)
        centre = body[H // 4 : 3 * H // 4, W // 4 : 3 * W // 4]
        # The tracking camera keeps the trunk in view, near the image centre.
        assert centre.sum() > 30, centre.sum()
        assert centre.sum() > 0.6 * body.sum()
        # … and its legs: dark in stance, red in swing (render.STANCE_RGBA, SWING_RGBA).
        rgb = f.astype(int)
        legs_ = (rgb.max(axis=-1) < 70) | (rgb[..., 0] - rgb[..., 2] > 80)
        assert legs_.sum() > 20, legs_.sum()
    # Consecutive frames differ (legs move, the chequered floor passes under the camera).
    diffs = [np.abs(a.astype(int) - b).mean() for a, b in itertools.pairwise(frames)]
    assert min(diffs) > 0.5, diffs


def test_stick_figure_fallback(tmp_path, capsys):
    out = tmp_path / "walk.gif"
    args = ["render", "--body", "kinematic", "--duration", "0.4", "--fps", "10", "--width", "120"]
    args += ["--height", "96", "--backend", "stick", "--out", str(out)]
    assert cli.main(args) == 0
    text = capsys.readouterr().out
    assert "rendered with matplotlib stick figure" in text
    frames = iio.imread(out)
    assert frames.shape[0] == 4 and frames.shape[1:3] == (96, 120)
    assert np.abs(frames[0].astype(int) - frames[-1]).mean() > 0.1


def test_bad_arguments_give_one_line_errors():
    with pytest.raises(SystemExit, match="--out must end in .mp4 or .gif"):
        cli.main(["render", "--out", "walk.avi"])
    with pytest.raises(SystemExit, match="unknown leg"):
        cli.main(["render", "--mask", "L4", "--out", "walk.mp4"])


def test_frame_indices_are_real_time():
    idx = render.frame_indices(300, 0.01, 25.0)
    np.testing.assert_array_equal(idx[:3], [0, 4, 8])
    assert len(idx) == 75
