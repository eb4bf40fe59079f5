"""MJX amputees walk with the posture adaptation and fall without it; the intact hexapod is the
same bit for bit with and without it (seed Sect. 4.2; ``posture.py``, ``tuned_mjx``).

One compiled batch of five 15 s runs (CPU): an L3 amputee at 0.25 m/s with and without the
adaptation (a start posture from which the unadapted body falls), a two-leg amputee, and the
intact hexapod with and without it. The full matrix (22 masks × 0.1–0.4 m/s × 32 postures) is
``sweeps/mjx_amputation.py`` on the GPU (``results/mjx_amputation/``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import legs, presets, rollout, sweep
from walknet_jax.analysis import gait
from walknet_jax.controller import posture
from walknet_jax.types import Config

pytestmark = pytest.mark.slow  # one MJX compile + 5 × 15 s of physics on the CPU (~2–3 min)

DURATION, TRANSIENT = 15.0, 5.0
#: (mask, velocity m/s, start-posture index of sweep.start_phases(0, ·), adapted)
RUNS = (
    ("L3", 0.25, 1, True),
    ("L3", 0.25, 1, False),
    ("L1+R1", 0.2, 0, True),
    ("", 0.25, 0, True),
    ("", 0.25, 0, False),
)


@pytest.fixture(scope="module")
def runs():
    base = presets.get_preset("tuned_mjx")
    n = len(RUNS)
    p = rollout.batch_params(base, n)
    on = jnp.asarray([r[3] for r in RUNS], jnp.float32)[:, None, None]
    p = p.replace(
        leg_mask=jnp.asarray(np.stack([legs.parse_mask(r[0]) for r in RUNS]), jnp.float32),
        velocity=jnp.asarray([r[1] for r in RUNS], jnp.float32),
        start_phase=sweep.start_phases(0, np.array([r[2] for r in RUNS])),
        swing=p.swing.replace(
            amputation_shift_x=p.swing.amputation_shift_x * on,
            amputation_shift_y=p.swing.amputation_shift_y * on,
        ),
    )
    cfg = Config(body="mjx", duration=DURATION)
    keys = jax.random.split(jax.random.key(0), n)
    rec = jax.tree_util.tree_map(np.asarray, rollout.rollout_batch(p, cfg, keys))
    return rec, cfg, base


def _walks(rec, i, velocity, dt):
    speed = gait.body_speed(rec.x[i], dt, transient=TRANSIENT)
    return (not rec.fell[i].any()) and (not rec.diverged[i].any()) and speed >= 0.5 * velocity


def test_hind_leg_amputee_walks_with_the_adaptation_and_falls_without(runs):
    rec, cfg, _ = runs
    assert _walks(rec, 0, 0.25, cfg.ctrl_dt)
    speed = gait.body_speed(rec.x[0], cfg.ctrl_dt, transient=TRANSIENT)
    np.testing.assert_allclose(speed, 0.25, rtol=0.15)
    assert rec.fell[1].any(), "the unadapted L3 amputee is expected to fall from this start"


def test_ipsilateral_middle_leg_steps_further_back(runs):
    """L3 lost: L2's stance feet lie ≈ 15 cm further back than the intact step range's middle."""
    rec, cfg, base = runs
    i0 = round(TRANSIENT / cfg.ctrl_dt)
    stance = rec.swinging[0, i0:, 1] < 0.5
    mean_x = float(rec.foot_x[0, i0:, 1][stance].mean())
    centre = 0.5 * float(base.swing.aep_x_fw[1] + base.swing.pep_x_fw[1])
    shift = float(
        posture.foot_shifts(base.replace(leg_mask=jnp.asarray(legs.parse_mask("L3"))))[0][1]
    )
    assert shift == pytest.approx(-0.15, abs=1e-6)
    assert mean_x - centre < 0.6 * shift, (mean_x, centre)


def test_two_leg_amputee_walks(runs):
    rec, cfg, _ = runs
    assert _walks(rec, 2, 0.2, cfg.ctrl_dt)


def test_intact_records_are_bit_identical_with_and_without(runs):
    rec, _, _ = runs
    for field in ("swinging", "contact", "foot_x", "foot_z", "load", "pep_threshold", "x", "y"):
        np.testing.assert_array_equal(getattr(rec, field)[3], getattr(rec, field)[4], field)
    assert not rec.fell[3].any()
