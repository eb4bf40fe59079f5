"""The vectorisable atan2 / arccos of the kinematics hot path against jnp (float32)."""

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import fastmath


def test_atan2_matches_float64_reference():
    keys = jax.random.split(jax.random.key(0), 4)
    scale = lambda k: jnp.exp(3.0 * jax.random.normal(k, (200_000,)))
    y = jax.random.normal(keys[0], (200_000,)) * scale(keys[1])
    x = jax.random.normal(keys[2], (200_000,)) * scale(keys[3])
    ref = np.arctan2(np.float64(y), np.float64(x))
    assert np.abs(np.float64(fastmath.atan2(y, x)) - ref).max() < 3e-7
    special = fastmath.atan2(jnp.array([0.0, 0.0, 1.0, -1.0, 0.0]), jnp.array([0.0, -1.0, 0, 0, 1]))
    np.testing.assert_allclose(special, [0.0, np.pi, np.pi / 2, -np.pi / 2, 0.0], atol=1e-7)
    assert np.isnan(fastmath.atan2(jnp.nan, 1.0))


def test_arccos_matches_float64_reference():
    c = jnp.concatenate(
        [
            jax.random.uniform(jax.random.key(1), (200_000,), minval=-1, maxval=1),
            jnp.array([-1.0, 1.0]),
        ]
    )
    assert np.abs(np.float64(fastmath.arccos(c)) - np.arccos(np.float64(c))).max() < 3e-7


def test_atan2_gradient_matches_jnp():
    y, x = jnp.array([1.0, 0.3, -2.0]), jnp.array([0.5, -2.0, -0.1])
    grad = jax.grad(lambda y, x: fastmath.atan2(y, x).sum(), argnums=(0, 1))
    ref = jax.grad(lambda y, x: jnp.arctan2(y, x).sum(), argnums=(0, 1))
    np.testing.assert_allclose(grad(y, x), ref(y, x), rtol=1e-5)
