"""Bodies the controller can drive: the kinematic body and MuJoCo MJX physics (DESIGN §5).

Each body module provides three pure functions for one hexapod:

* ``init(params, cfg, key) -> body_state``
* ``sense(params, cfg, body_state) -> Sensors``
* ``advance(params, cfg, body_state, commands) -> body_state``

plus ``diagnostics(params, cfg, body_state) -> dict[str, Array]`` (scalars per step that the
rollout records: pose, stability margin, fall / divergence flags).
"""

from __future__ import annotations

from types import ModuleType


def get_body(name: str) -> ModuleType:
    """The body module for ``Config.body`` (``'kinematic'`` or ``'mjx'``)."""
    if name == "kinematic":
        from walknet_jax.bodies import kinematic

        return kinematic
    if name == "mjx":
        from walknet_jax.bodies import mjx_body

        return mjx_body
    raise ValueError(f"unknown body {name!r}; bodies are 'kinematic' and 'mjx'")
