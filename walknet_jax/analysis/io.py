"""Datasets and provenance: Records → xarray Datasets with units, written to zarr (DESIGN §8)."""

from __future__ import annotations

import dataclasses
import datetime
import json
import platform
import subprocess
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import xarray as xr

import walknet_jax
from walknet_jax import legs
from walknet_jax.types import Config

#: (dims after 'run', units, long name) of every recorded variable.
RECORD_VARIABLES = {
    "swinging": (("time", "leg"), "1", "leg in swing state (1) or stance (0)"),
    "contact": (("time", "leg"), "1", "ground contact"),
    "foot_x": (("time", "leg"), "m", "foot x in the body frame"),
    "foot_z": (("time", "leg"), "m", "foot z in the body frame"),
    "load": (("time", "leg"), "N", "analog leg load (foot normal force)"),
    "pep_threshold": (("time", "leg"), "m", "shifted PEP threshold x, body frame"),
    "x": (("time",), "m", "body x in the world"),
    "y": (("time",), "m", "body y in the world"),
    "yaw": (("time",), "rad", "body yaw in the world"),
    "stability_margin": (("time",), "m", "static stability margin (< 0: unstable)"),
    "fell": (("time",), "1", "fall flagged"),
    "diverged": (("time",), "1", "state became non-finite"),
}
SUMMARY_UNITS = {
    "velocity": "m/s",
    "period_s": "s",
    "swing_s": "s",
    "stance_s": "s",
    "duty": "1",
    "delay31_s": "s",
    "delay32_s": "s",
    "delay21_s": "s",
    "delay31_chain_s": "s",
    "tcs": "1",
    "speed_mps": "m/s",
    "frac_3down": "1",
    "frac_4down": "1",
    "frac_5down": "1",
    "stability_min_m": "m",
    "stability_mean_m": "m",
}


def git_sha() -> str:
    """Git commit of the package source (``'unknown'`` outside a checkout)."""
    try:
        root = Path(walknet_jax.__file__).resolve().parent.parent
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        sha = out.stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--", "walknet_jax"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        return (sha + ("+dirty" if dirty.stdout.strip() else "")) if sha else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(cfg: Config, **extra) -> dict:
    """Attributes every dataset carries: versions, device, config, date, and ``extra``."""
    try:
        import mujoco

        mujoco_version = mujoco.__version__
    except ImportError:  # pragma: no cover - mujoco is a dependency
        mujoco_version = "absent"
    attrs = {
        "walknet_jax_version": walknet_jax.__version__,
        "git_sha": git_sha(),
        "jax_version": jax.__version__,
        "mujoco_version": mujoco_version,
        "python_version": platform.python_version(),
        "device": str(jax.devices()[0].device_kind),
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "config": json.dumps(dataclasses.asdict(cfg)),
    }
    attrs.update(
        {k: v if isinstance(v, (str, int, float)) else json.dumps(v) for k, v in extra.items()}
    )
    return attrs


def records_to_dataset(record, cfg: Config, summary: pd.DataFrame | None = None, **attrs):
    """Batched Record (leading run axis) (+ per-run summary) → xarray Dataset with units.

    Args:
        record: Record whose leaves have shape (n_runs, T, ...).
        cfg: the configuration that produced it (for the time axis and provenance).
        summary: optional per-run table (one row per run) to attach as (run,) variables.
        **attrs: extra provenance (preset, seed, sweep spec, …).
    """
    n_runs, n_t = np.shape(record.swinging)[:2]
    time = (np.arange(n_t) + 1) * cfg.record_stride * cfg.ctrl_dt
    data = {}
    for name, (dims, units, long_name) in RECORD_VARIABLES.items():
        values = np.asarray(getattr(record, name))
        if name in ("swinging", "fell", "diverged"):
            values = values.astype(np.uint8)
        data[name] = (("run",) + dims, values, {"units": units, "long_name": long_name})
    ds = xr.Dataset(
        data,
        coords={
            "run": np.arange(n_runs),
            "time": ("time", time, {"units": "s"}),
            "leg": list(legs.LEG_NAMES),
        },
    )
    if summary is not None:
        for col in summary.columns:
            if col == "run":
                continue
            values = summary[col].to_numpy()
            if values.dtype == object:
                values = values.astype(str)
            ds[col] = (
                "run",
                values,
                {"units": SUMMARY_UNITS.get(col, "1" if values.dtype.kind in "fiub" else "")},
            )
    ds.attrs.update(provenance(cfg, **attrs))
    return ds


def write_dataset(ds: xr.Dataset, path: str | Path) -> Path:
    """Write to ``.zarr`` (default) or ``.nc`` by suffix; overwrites. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".nc":
        ds.to_netcdf(path)
    else:
        # Zarr format 2: fixed-length strings (leg names, masks) have a stable encoding there.
        ds.to_zarr(path, mode="w", consolidated=True, zarr_format=2)
    return path


def write_json(obj: dict, path: str | Path) -> Path:
    """JSON with NaN written as ``null``."""

    def clean(v):
        if isinstance(v, (np.floating, float)):
            return None if not np.isfinite(v) else float(v)
        if isinstance(v, (np.integer,)):
            return int(v)
        if isinstance(v, np.bool_):
            return bool(v)
        return v

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({k: clean(v) for k, v in obj.items()}, indent=2) + "\n")
    return path
