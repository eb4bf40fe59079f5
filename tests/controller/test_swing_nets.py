"""Swing-nets 1–3 (seed Sect. 3.1): each lifts the foot, lands it, and keeps swing duration
roughly independent of walking velocity."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import presets, rollout
from walknet_jax.analysis import gait
from walknet_jax.types import Config


@pytest.fixture(scope="module", params=[1, 2, 3])
def net_runs(request):
    params = presets.get_preset("tuned")
    velocities = jnp.array([0.1, 0.3, 0.5], jnp.float32)
    batched = rollout.batch_params(params, 3).replace(velocity=velocities)
    cfg = Config(duration=25.0, swing_net=request.param)
    rec = jax.device_get(
        rollout.rollout_batch(batched, cfg, jax.random.split(jax.random.key(0), 3))
    )
    return request.param, params, rec


def test_swing_lifts_foot_and_lands(net_runs):
    net, params, rec = net_runs
    height = float(params.stance.body_height)
    for i in range(3):
        sw = np.asarray(rec.swinging[i]) > 0.5
        clearance = np.asarray(rec.foot_z[i])[sw] + height
        assert clearance.max() > 0.05, f"Swing-net {net}: foot lifted only {clearance.max():.3f} m"
        # Stance feet are on the ground (height control).
        stance_z = np.asarray(rec.foot_z[i])[~sw] + height
        assert np.percentile(np.abs(stance_z), 95) < 0.01


def test_swing_duration_independent_of_velocity(net_runs):
    net, _, rec = net_runs
    swings = [
        gait.summarize(np.asarray(rec.swinging[i]), 0.01, transient=5.0)["swing_s"]
        for i in range(3)
    ]
    swings = np.asarray(swings)
    assert np.all(np.isfinite(swings))
    assert swings.std() / swings.mean() < 0.15, (net, swings)
    assert np.all((swings > 0.15) & (swings < 0.6)), (net, swings)
    assert not np.asarray(rec.fell).any()
