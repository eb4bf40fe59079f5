"""Walk / stand motivation (seed Sect. 3.3): at zero velocity the hexapod stands still."""

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import presets, rollout
from walknet_jax.types import Config


def test_zero_velocity_stands_with_all_feet_fixed():
    params = presets.get_preset("tuned", velocity=0.0)
    rec = rollout.rollout(params, Config(duration=5.0), jax.random.key(0))
    assert float(np.asarray(rec.swinging).max()) == 0.0
    foot_x = np.asarray(rec.foot_x)
    assert np.ptp(foot_x, axis=0).max() < 1e-4  # feet do not move
    assert abs(float(rec.x[-1])) < 1e-6  # body does not move
    assert float(np.asarray(rec.contact).min()) == 1.0


def test_amputated_leg_never_steps_and_others_walk():
    params = presets.get_preset("tuned", velocity=0.3)
    params = params.replace(leg_mask=jnp.array([1.0, 1, 1, 1, 0, 1]))  # R2 removed
    rec = rollout.rollout(params, Config(duration=20.0), jax.random.key(0))
    sw = np.asarray(rec.swinging)
    assert sw[:, 4].max() == 0.0
    assert np.all((np.diff(sw[:, [0, 1, 2, 3, 5]], axis=0) > 0).sum(0) >= 5)
    assert float(np.asarray(rec.load)[:, 4].max()) == 0.0
    assert float(rec.x[-1]) > 0.3 * 20.0 * 0.6
