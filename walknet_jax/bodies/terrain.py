"""Terrain variants of the MJX hexapod model: a hole in the floor, a bar across the path.

A terrain is a static spec ``(kind, *numbers)`` in ``Config.terrain`` (hashable; changing it
recompiles), or a tuple of such features (a course). ``model_xml(spec)`` returns the generated model ``models/hexapod.xml`` (written by
``models/generate_hexapod.py``) with the terrain built in, so robot, servos and solver are
exactly those of the flat-ground model; the default model and its tests are untouched.
``python models/generate_hexapod.py --terrain 'bar:0.9,0.08' --out FILE`` writes the same variant
(``parse`` reads that text form) for viewing.

* ``("hole", x0, x1, y0, y1, depth)``: a rectangular pit ``x0 < x < x1``, ``y0 < y < y1``
  (world frame, m) of the given depth. The walking surface (top at z = 0, where the flat floor
  is) is four boxes around the pit; the pit's bottom is the model's plane floor lowered to
  ``z = −depth``. Only feet touch the ground, as on the flat model.
* ``("bar", x, height, thickness)``: a box bar across the whole path at world ``x`` (its near
  face at ``x − thickness/2``), ``height`` m high, on the flat floor. Feet **and shanks**
  (tibiae) collide with it (contact bit 2 for the tibiae, which still pass through the floor).

Contacts of a foot with a terrain box count as foot load (``mjx_body.foot_normal_forces``).
"""

from __future__ import annotations

import re
from pathlib import Path

#: The flat-ground MJX model (written by ``models/generate_hexapod.py``); every terrain is built
#: into a copy of it.
MODEL_PATH = Path(__file__).resolve().parent / "models" / "hexapod.xml"
#: Half extent (m) of the terrain in y, and its x range behind / ahead of the robot's start.
HALF_WIDTH = 2.0
X_RANGE = (-2.0, 12.0)
#: Contact time constant (s) and damping ratio of a bar (its geom has priority over the foot):
#: 2 physics steps, the stiffest stable contact. With the default 0.02 s a foot swinging at
#: 1 m/s sinks 1.5 cm into a bar and may pass through a thin one.
BAR_SOLREF = (0.004, 1.0)
_FLOOR = re.compile(r'<geom name="floor" type="plane"[^>]*/>')
_GROUND = 'contype="0" conaffinity="1" condim="3" friction="1.0 0.005 0.0001"'


def _box(name: str, lo, hi, rgba: str, attrs: str = _GROUND) -> str:
    """A box geom spanning ``lo`` to ``hi`` (x, y, z corners, m)."""
    pos = " ".join(f"{(a + b) / 2:.6g}" for a, b in zip(lo, hi))
    size = " ".join(f"{(b - a) / 2:.6g}" for a, b in zip(lo, hi))
    return f'<geom name="{name}" type="box" pos="{pos}" size="{size}" {attrs} rgba="{rgba}"/>'


def hole(x0: float, x1: float, y0: float, y1: float, depth: float) -> tuple:
    """Spec of a pit ``x0..x1 × y0..y1`` (world, m), ``depth`` m deep."""
    if not (x0 < x1 and y0 < y1 and depth > 0):
        raise ValueError(f"hole needs x0 < x1, y0 < y1, depth > 0; got {(x0, x1, y0, y1, depth)}")
    return ("hole", float(x0), float(x1), float(y0), float(y1), float(depth))


def bar(x: float, height: float, thickness: float = 0.03) -> tuple:
    """Spec of a bar across the path at world ``x`` (m), ``height`` m high."""
    if not (height > 0 and thickness > 0):
        raise ValueError(f"bar needs height > 0 and thickness > 0; got {(height, thickness)}")
    return ("bar", float(x), float(height), float(thickness))


def _hole_geoms(x0, x1, y0, y1, depth) -> str:
    a, b = X_RANGE
    w, z = HALF_WIDTH, (-depth, 0.0)
    grey = "0.8 0.8 0.8 1"
    boxes = [
        _box("ground_back", (a, -w, z[0]), (x0, w, z[1]), grey),
        _box("ground_front", (x1, -w, z[0]), (b, w, z[1]), grey),
        _box("ground_left", (x0, y1, z[0]), (x1, w, z[1]), grey),
        _box("ground_right", (x0, -w, z[0]), (x1, y0, z[1]), grey),
    ]
    floor = (
        f'<geom name="floor" type="plane" pos="0 0 {-depth:.6g}" size="0 0 0.05" '
        f'{_GROUND} rgba="0.5 0.4 0.4 1"/>'
    )
    return "\n    ".join([floor, *boxes])


def _bar_geoms(x, height, thickness, name: str = "bar") -> str:
    attrs = (
        'contype="0" conaffinity="3" condim="3" friction="1.0 0.005 0.0001" priority="1" '
        f'solref="{BAR_SOLREF[0]:g} {BAR_SOLREF[1]:g}"'
    )
    lo = (x - thickness / 2, -HALF_WIDTH, 0.0)
    hi = (x + thickness / 2, HALF_WIDTH, height)
    return _box(name, lo, hi, "0.7 0.3 0.2 1", attrs)


def features(spec: tuple) -> list[tuple]:
    """The features of a terrain spec: one ``(kind, *numbers)`` or a tuple of them."""
    if not spec:
        return []
    return [spec] if isinstance(spec[0], str) else list(spec)


def model_xml(spec: tuple) -> str:
    """MJCF text of the hexapod model ``models/hexapod.xml`` with terrain ``spec`` built in.

    Args:
        spec: a feature ``("hole", x0, x1, y0, y1, depth)`` or ``("bar", x, height, thickness)``,
            or a tuple of features (at most one hole; bars stand on the walking surface).
    """
    return with_terrain(MODEL_PATH.read_text(), spec)


def parse(text: str) -> tuple:
    """Terrain spec from text such as ``"hole:0.7,0.9,-0.4,-0.2,0.08;bar:1.8,0.08"``."""
    feats = []
    for part in filter(None, text.split(";")):
        kind, _, numbers = part.partition(":")
        args = [float(v) for v in numbers.split(",") if v]
        feats.append({"hole": hole, "bar": bar}[kind.strip()](*args))
    return feats[0] if len(feats) == 1 else tuple(feats)


def with_terrain(xml: str, spec: tuple) -> str:
    """``xml`` (the generated hexapod MJCF, with its plane floor) with terrain ``spec`` built in."""
    floor = _FLOOR.search(xml)
    if floor is None:
        raise RuntimeError("no plane floor geom in the model")
    ground, extra, bars = floor.group(0), [], 0
    for kind, *numbers in features(spec):
        if kind == "hole":
            if ground != floor.group(0):
                raise ValueError("a terrain has at most one hole")
            ground = _hole_geoms(*numbers)
        elif kind == "bar":
            extra.append(_bar_geoms(*numbers, name=f"bar{bars}"))
            bars += 1
        else:
            raise ValueError(f"unknown terrain kind {kind!r}; kinds are 'hole' and 'bar'")
    xml = xml[: floor.start()] + "\n    ".join([ground, *extra]) + xml[floor.end() :]
    if bars:
        # Shanks collide with bars (bit 2), not with the ground (conaffinity 1).
        xml = re.sub(r'(<geom name="\w\d_tibia" class="segment")', r'\1 contype="2"', xml)
    return xml
