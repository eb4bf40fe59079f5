"""The kinematic body's static stability margin (cross-product form) against the direct
definition: normalised distances to every ordered pair of contacting feet, numpy float64."""

import jax
import numpy as np

from walknet_jax import legs
from walknet_jax.bodies import kinematic


def direct_margin(feet_xy: np.ndarray, contact: np.ndarray) -> float:
    """Signed distance of the origin to the hull of the contacting feet (float64 reference)."""
    on = np.flatnonzero(contact > 0.5)
    if on.size < 3:
        return -1.0
    best = np.inf
    for i in on:
        for j in on:
            if i == j:
                continue
            e = feet_xy[j] - feet_xy[i]
            n = np.array([-e[1], e[0]]) / (np.hypot(*e) + 1e-9)  # left normal of i → j
            origin = -n @ feet_xy[i]
            sides = (feet_xy[on] @ n) + origin
            if np.all(sides >= -kinematic.HULL_TOLERANCE):
                best = min(best, origin)
    return float(best) if np.isfinite(best) else -1.0


def test_margin_equals_the_direct_definition_within_4e6_m():
    rng = np.random.default_rng(7)
    n = 3000
    feet = rng.uniform(-0.4, 0.4, (n, 6, 2)) + rng.uniform(-0.3, 0.3, (n, 1, 2))
    # A third: hexapod-like stances, left and right feet on one line each (collinear edges).
    k = n // 3
    feet[:k, :, 1] = np.where(np.arange(6) < 3, 1.0, -1.0) * rng.uniform(0.2, 0.4, (k, 1))
    feet[:k, :, 0] = legs.COXA_POSITIONS[:, 0] + rng.uniform(-0.15, 0.15, (k, 6))
    feet = feet.astype(np.float32)
    contact = (rng.uniform(size=(n, 6)) < 0.7).astype(np.float32)
    got = np.asarray(jax.jit(jax.vmap(kinematic.stability_margin))(feet, contact))
    want = np.array([direct_margin(f.astype(float), c) for f, c in zip(feet, contact)])
    np.testing.assert_allclose(got, want, atol=4e-6, rtol=0)
    assert (want == -1.0).mean() < 0.2 and (want > 0).mean() > 0.3  # all cases represented
