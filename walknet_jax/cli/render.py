"""``walknet render``: a video (MP4 or GIF) and a filmstrip (PNG) of one walking hexapod.

The run is simulated on the chosen body (default MJX), its posture recorded at every control
step (``hexapod_view.trajectory``) and replayed in MuJoCo's offscreen renderer (``render.py``:
EGL on a GPU machine, OSMesa on a CPU, a tracking camera, the floor, legs coloured by swing and
stance). Without any OpenGL backend the matplotlib stick figure is drawn instead; the command
says which was used.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from walknet_jax import presets
from walknet_jax.cli.common import MJX_PRESET


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``render`` on the ``walknet`` subparsers."""
    p = subparsers.add_parser(
        "render",
        help="MuJoCo-rendered video (MP4/GIF) and filmstrip (PNG) of one walking hexapod",
        description="Simulate one hexapod and render it offscreen with MuJoCo (EGL on a GPU, "
        "OSMesa on a CPU; MUJOCO_GL overrides), or as a matplotlib stick figure when no OpenGL "
        "backend exists. Writes --out (video, by its suffix) and --filmstrip.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--body", default="mjx", choices=("kinematic", "mjx"), help="body model")
    p.add_argument("--velocity", type=float, default=0.3, help="commanded velocity, m/s")
    p.add_argument(
        "--mask", default="", help="amputated legs, e.g. L3 or L2+R3 (default: none, intact)"
    )
    p.add_argument(
        "--preset",
        default=None,
        choices=presets.PRESETS,
        help=f"parameter preset (default {MJX_PRESET!r} with --body mjx, else "
        f"{presets.DEFAULT_PRESET!r})",
    )
    p.add_argument("--duration", type=float, default=6.0, help="simulated seconds")
    p.add_argument("--seed", type=int, default=0, help="start-posture seed (as walknet run)")
    p.add_argument("--fps", type=float, default=25.0, help="frames per simulated second")
    p.add_argument("--width", type=int, default=480, help="image width, px")
    p.add_argument("--height", type=int, default=360, help="image height, px")
    p.add_argument("--frames", type=int, default=5, help="panels of the filmstrip")
    p.add_argument(
        "--backend",
        default="auto",
        choices=("auto", "egl", "osmesa", "stick"),
        help="auto: MUJOCO_GL if set, else EGL first on a GPU and OSMesa first on a CPU; "
        "stick: the matplotlib stick figure",
    )
    p.add_argument("--out", default="walk.mp4", help="video file: .mp4 or .gif")
    p.add_argument(
        "--filmstrip", default=None, help="filmstrip PNG (default: <out stem>_filmstrip.png)"
    )
    p.set_defaults(func=cmd_render)
    return p


def _check(args) -> tuple[Path, Path, np.ndarray]:
    from walknet_jax import legs

    out = Path(args.out)
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise SystemExit(f"error: --out must end in .mp4 or .gif, got {out.name!r}")
    strip = Path(args.filmstrip) if args.filmstrip else out.with_name(f"{out.stem}_filmstrip.png")
    if strip.suffix.lower() != ".png":
        raise SystemExit(f"error: --filmstrip must end in .png, got {strip.name!r}")
    if not (0 < args.duration <= 600):
        raise SystemExit(f"error: --duration must lie in (0, 600] s, got {args.duration}")
    if not (1 <= args.fps <= 100) or min(args.width, args.height) < 16 or args.frames < 1:
        raise SystemExit("error: --fps must lie in [1, 100], --width/--height ≥ 16, --frames ≥ 1")
    try:
        mask = legs.parse_mask(args.mask)
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    return out, strip, mask


def _trajectory(args, mask):
    from walknet_jax import legs, sweep
    from walknet_jax.analysis import hexapod_view
    from walknet_jax.types import Config

    params = presets.get_preset(args.preset, velocity=args.velocity)
    params = params.replace(
        leg_mask=np.asarray(mask, np.float32),
        start_phase=np.asarray(sweep.start_phases(args.seed, np.arange(1))[0]),
    )
    cfg = Config(body=args.body, duration=args.duration)
    traj = hexapod_view.trajectory(params, cfg, seed=args.seed)
    _, reason = hexapod_view.walk_check(traj, args.velocity)
    label = legs.mask_name(mask) or "intact"
    return traj, cfg, f"{label}, {args.preset}, {args.body} body, v = {args.velocity:g} m/s", reason


def cmd_render(args) -> int:
    """Handler of ``walknet render``."""
    from walknet_jax.bodies import render

    out, strip, mask = _check(args)
    if args.preset is None:
        args.preset = MJX_PRESET if args.body == "mjx" else presets.DEFAULT_PRESET
    if args.backend == "stick":
        backend = render.Backend(None, "stick figure (--backend stick)")
    else:  # before anything imports mujoco
        backend = render.select_backend(None if args.backend == "auto" else args.backend)
    traj, cfg, title, reason = _trajectory(args, mask)
    if backend.name is not None:
        images, times = render.frames(traj, mask, args.width, args.height, args.fps, cfg.ctrl_dt)
        used = backend.message
    else:
        from walknet_jax.analysis import hexapod_view

        images, times = hexapod_view.stick_frames(
            traj, mask, args.width, args.height, args.fps, cfg.ctrl_dt
        )
        used = f"matplotlib stick figure: {backend.message}"
    fig = render.filmstrip(images, times, args.frames, title=f"{title}: {reason}")
    strip.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(strip, dpi=100)
    print(f"rendered with {used}")
    try:
        render.write_video(images, out, args.fps)
    except ImportError as err:
        raise SystemExit(
            f"error: writing {out.name} needs imageio and imageio-ffmpeg ({err}); "
            f"pip install imageio imageio-ffmpeg. The filmstrip {strip} was written."
        ) from None
    print(json.dumps({"walk": reason, "frames": len(images), "backend": backend.name or "stick"}))
    print(f"wrote {out}, {strip}")
    return 0
