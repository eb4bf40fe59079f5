"""Shared fixtures: presets are built once per session (CPU, float32).

The test folders mirror the package (``tests/controller/`` tests ``walknet_jax/controller/``,
and so on for ``bodies``, ``analysis``, ``sweep``, ``fit``, ``cli`` and ``scenarios``); the files
directly in ``tests/`` check the whole package: its shape, public API, documentation,
notebooks, the top-level modules and the records of the closed loop.
"""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import matplotlib

matplotlib.use("Agg")

import pytest

from walknet_jax import presets


@pytest.fixture(scope="session")
def seed_params():
    return presets.get_preset("seed2013")


@pytest.fixture(scope="session")
def tuned_params():
    return presets.get_preset("tuned")
