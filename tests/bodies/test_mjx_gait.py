"""The gait continuum on the MJX physics body (small CPU version).

Preset ``tuned_mjx`` (``tuned`` without the kinematic body model's speed coupling), slowest and
fastest velocity of its range (0.05 and 0.75 m/s) × 4 start postures (``sweep.start_phases``,
seed 0) × 30 s, first 10 s discarded: a wave gait at the slowest velocity, a tripod at the
fastest, no falls or divergence, measured speed within 15 % of the command. One batch, compiled
once for the module.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from walknet_jax import presets, sweep
from walknet_jax.types import Config

pytestmark = pytest.mark.slow  # MJX continuum runs

PRESET = "tuned_mjx"
N_POSTURES, DURATION, TRANSIENT = 4, 30.0, 10.0


@pytest.fixture(scope="module")
def continuum():
    base = presets.get_preset(PRESET)
    lo, hi = presets.VELOCITY_RANGE[PRESET]
    # The same 4 start postures at both velocities.
    parts = [sweep.grid(base, [v], N_POSTURES, seed=0) for v in (lo, hi)]
    batched = jax.tree_util.tree_map(lambda *x: jnp.concatenate(x), *[p for p, _ in parts])
    table = pd.concat([t for _, t in parts], ignore_index=True)
    table["run"] = np.arange(len(table))
    cfg = Config(body="mjx", duration=DURATION, record_stride=1)
    record = sweep.run_batched(batched, cfg, chunk_size=len(table), progress=False)
    summary = sweep.summarize_record(record, cfg, table, PRESET, TRANSIENT)
    return summary, (lo, hi)


def _at(summary, v):
    return summary[np.isclose(summary["velocity"], v)]


def test_wave_gait_at_slowest_velocity(continuum):
    summary, (lo, _) = continuum
    slow = _at(summary, lo)
    assert len(slow) == N_POSTURES
    assert slow["frac_5down"].min() >= 0.7, slow["frac_5down"].tolist()


def test_tripod_at_fastest_velocity(continuum):
    summary, (_, hi) = continuum
    fast = _at(summary, hi)
    assert len(fast) == N_POSTURES
    assert fast["tcs"].min() >= 0.6, fast["tcs"].tolist()


def test_no_falls_no_divergence(continuum):
    summary, _ = continuum
    assert not summary["fell"].any(), summary["fell"].tolist()
    assert not summary["diverged"].any(), summary["diverged"].tolist()


def test_speed_follows_the_command(continuum):
    summary, _ = continuum
    error = (summary["speed_mps"] - summary["velocity"]).abs() / summary["velocity"]
    assert error.max() <= 0.15, summary[["velocity", "speed_mps"]].to_dict("records")


def test_period_falls_and_swing_stays_put(continuum):
    summary, (lo, hi) = continuum
    slow, fast = _at(summary, lo), _at(summary, hi)
    assert slow["period_s"].min() > 3 * fast["period_s"].max()
    assert np.all(np.abs(fast["swing_s"].to_numpy() - slow["swing_s"].median()) < 0.08)


def test_tuned_mjx_differences_are_the_documented_ones():
    """``tuned_mjx`` = the first tuned preset without speed coupling and with the posture
    adaptation after amputation (the identity for the intact body,
    ``tests/controller/test_posture.py``); ``tuned`` = the same plus its rule-2 change (all
    documented in ``presets``)."""
    mjx_p, kin_p = presets.get_preset("tuned_mjx"), presets.get_preset("tuned")
    first = presets._tuned_2013()

    def differing(a, b):
        flat_b = dict(jax.tree_util.tree_leaves_with_path(b))
        return sorted(
            jax.tree_util.keystr(path)
            for path, leaf in jax.tree_util.tree_leaves_with_path(a)
            if not np.array_equal(np.asarray(leaf), np.asarray(flat_b[path]))
        )

    assert differing(mjx_p, first) == [
        ".stance.leg_speed_coupling",
        ".swing.amputation_shift_x",
        ".swing.amputation_shift_y",
    ]
    assert float(mjx_p.stance.leg_speed_coupling) == 0.0
    assert differing(kin_p, first) == [
        ".rules.r1_stance_ratio",
        ".rules.r2_shift",
        ".rules.r2_start",
    ]
    assert presets.VELOCITY_RANGE["tuned_mjx"] == presets.VELOCITY_RANGE["tuned"]
