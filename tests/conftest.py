"""Shared fixtures: presets are built once per session (CPU, float32)."""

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
