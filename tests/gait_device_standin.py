"""Stand-in for ``walknet_jax.gait_device`` while it is not in the package: same interface,
computed by the numpy reference ``gait.summarize`` through ``jax.pure_callback``.

``install()`` registers it as ``walknet_jax.gait_device`` only where the real module is absent,
so tests run against the real on-device metrics as soon as they exist.
"""

from __future__ import annotations

import importlib.util
import sys
import types

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from walknet_jax import gait

GAIT_CLASSES = ("undefined", "standing", "irregular", "wave", "tetrapod", "tripod")
_PROBE = gait.summarize(np.zeros((4, 6)), 0.01, body_x=np.zeros(4), transient=0.0)
SUMMARY_COLUMNS = tuple(_PROBE)
_CODES = ("gait_class", "gait_class_delay")
_DTYPES = {
    k: np.int32 if k in _CODES or isinstance(v, int) and not isinstance(v, bool) else
    np.bool_ if isinstance(v, bool) else np.float32
    for k, v in _PROBE.items()
}  # fmt: skip


def _host(sw, mask, body_x, margin, fell, diverged, *, dt, transient):
    row = gait.summarize(
        np.asarray(sw),
        dt,
        leg_mask=np.asarray(mask),
        body_x=np.asarray(body_x),
        stability_margin=np.asarray(margin),
        fell=bool(fell),
        diverged=bool(diverged),
        transient=transient,
    )
    row |= {k: GAIT_CLASSES.index(row[k]) for k in _CODES}
    return tuple(np.asarray(row[k], _DTYPES[k]) for k in SUMMARY_COLUMNS)


def summarize(swinging, dt, *, leg_mask, body_x, stability_margin, fell, diverged, transient):
    """One run's summary row as 0-d arrays (the numpy reference, on the host)."""
    shapes = tuple(jax.ShapeDtypeStruct((), _DTYPES[k]) for k in SUMMARY_COLUMNS)
    out = jax.pure_callback(
        lambda *a: _host(*a, dt=dt, transient=transient),
        shapes,
        swinging,
        leg_mask,
        body_x,
        stability_margin,
        jnp.asarray(fell),
        jnp.asarray(diverged),
        vmap_method="sequential",
    )
    return dict(zip(SUMMARY_COLUMNS, out))


def to_frame(rows) -> pd.DataFrame:
    """Batched rows (column → (B,) array) → DataFrame with gait.summarize's columns and dtypes."""
    df = pd.DataFrame({k: np.asarray(rows[k]) for k in SUMMARY_COLUMNS})
    for k in _CODES:
        df[k] = np.asarray(GAIT_CLASSES, object)[df[k].to_numpy()]
    floats = [k for k, v in _DTYPES.items() if v == np.float32]
    return df.astype({k: np.float64 for k in floats} | {"n_steps": np.int64})


def install() -> None:
    """Register this module as ``walknet_jax.gait_device`` unless the real one exists."""
    if importlib.util.find_spec("walknet_jax.gait_device") is not None:
        return
    module = types.ModuleType("walknet_jax.gait_device")
    for name in ("GAIT_CLASSES", "SUMMARY_COLUMNS", "summarize", "to_frame"):
        setattr(module, name, globals()[name])
    sys.modules["walknet_jax.gait_device"] = module
    import walknet_jax

    walknet_jax.gait_device = module
