"""The MJX body's static stability margin and the fall analysis of ``mjx_diagnostics`` on
synthetic data (no physics run; fast)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax.bodies import mjx_body, mjx_diagnostics

margin = jax.jit(jax.vmap(mjx_body._support_margin, in_axes=(0, None, 0)))


def test_margin_of_a_square_far_from_the_origin():
    """Inside, outside and on the edge of a 1 m square, at world x ≈ 5 m (float32)."""
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [9, 9], [9, 9]], np.float32)
    present = jnp.array([True, True, True, True, False, False])
    offsets = np.array([[5.0, 0.0], [5.0, 0.0], [5.0, 0.0]], np.float32)
    coms = np.array([[0.5, 0.5], [1.2, 0.5], [0.5, 0.0]], np.float32) + offsets
    got = np.asarray(margin(jnp.asarray(square[None] + offsets[:, None]), present, coms))
    np.testing.assert_allclose(got, [0.5, -0.2, 0.0], atol=1e-6)


def test_two_feet_give_minus_the_distance_to_their_line():
    """Two loaded feet (the support of a trot or of a falling amputee): −|distance to the line|
    for every rotation and position; float32 rounding of collinear points must not matter."""
    rng = np.random.default_rng(0)
    n = 200
    a = rng.uniform(-1, 1, (n, 2)) + rng.uniform(0, 8, (n, 1))
    b = a + rng.uniform(-0.8, 0.8, (n, 2))
    com = 0.5 * (a + b) + rng.normal(0, 0.05, (n, 2))
    pts = np.zeros((n, 6, 2))
    pts[:, 2], pts[:, 3] = a, b
    present = jnp.array([False, False, True, True, False, False])
    d, c = b - a, com - a
    want = -np.abs(d[:, 0] * c[:, 1] - d[:, 1] * c[:, 0]) / np.linalg.norm(d, axis=1)
    got = np.asarray(margin(jnp.asarray(pts, jnp.float32), present, jnp.asarray(com, jnp.float32)))
    np.testing.assert_allclose(got, want, atol=2e-6)


def test_fall_onset_bridges_short_gaps():
    m = np.full(100, 0.1)
    m[40:60] = -0.05
    m[62:80] = -0.2  # a 2-step gap: the same spell
    fell = np.zeros(100)
    fell[80:] = 1
    assert mjx_diagnostics.fall_onset(m, fell) == (40, 80)
    assert mjx_diagnostics.fall_onset(m, np.zeros(100)) is None


def test_roll_and_pitch_signs():
    half = np.deg2rad(10.0) / 2
    roll_left_up = np.array([0, 0, 0.2, np.cos(half), np.sin(half), 0, 0])
    nose_down = np.array([0, 0, 0.2, np.cos(half), 0, np.sin(half), 0])
    roll, pitch = mjx_diagnostics.roll_pitch(np.stack([roll_left_up, nose_down]))
    assert roll[0] == pytest.approx(10.0) and pitch[0] == pytest.approx(0.0, abs=1e-9)
    assert pitch[1] == pytest.approx(10.0) and roll[1] == pytest.approx(0.0, abs=1e-9)
