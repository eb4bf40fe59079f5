"""Rule 5 on the MJX body: loading one leg prolongs its stance (seed Sect. 3.1–3.2).

"Increased load shifts the PEP to the rear" (Schilling et al. 2007, seed Sect. 3.1): an extra
downward force of 120 N on the L2 coxa (``xfrc_applied``; body weight 116 N) while the hexapod
walks at 0.1 m/s (``tuned_mjx``, 14 s, first 4 s discarded). Three runs in one compiled batch:
free, loaded, and loaded with rule 5 switched off (its gain 0) as the control.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import legs, presets, rollout
from walknet_jax.bodies import mjx_body
from walknet_jax.controller import pep
from walknet_jax.types import Config

pytestmark = pytest.mark.slow  # one MJX compile + 3 × 14 s of physics on the CPU (~1 min)

VELOCITY, DURATION, TRANSIENT, FORCE = 0.1, 14.0, 4.0, 120.0
LEG = legs.leg_index("L2")


@pytest.fixture(scope="module")
def runs():
    cfg = Config(body="mjx", duration=DURATION)
    base = presets.get_preset("tuned_mjx").replace(velocity=jnp.float32(VELOCITY))
    params = rollout.batch_params(base, 3)
    gain = params.rules.gain.at[2, 4].set(0.0)  # run 2: rule 5 off
    params = params.replace(rules=params.rules.replace(gain=gain))
    forces = jnp.array([0.0, FORCE, FORCE])

    def one(p, force):
        key = jax.random.key(0)
        ctrl, body = rollout.initial_state(p, cfg, key)
        body = mjx_body.press_down(cfg, body, "L2_coxa", force)
        return rollout.simulate(p, cfg, key, carry=(ctrl, body))[1]

    rec = jax.tree_util.tree_map(np.asarray, jax.jit(jax.vmap(one))(params, forces))
    return rec, cfg, float(base.rules.r5_pep_gain)


def _steps(rec, i, dt):
    """(lift-off foot x, stance durations) of L2 in run i after the transient."""
    sw = rec.swinging[i, :, LEG] > 0.5
    onsets = np.flatnonzero(~sw[:-1] & sw[1:]) + 1
    ends = np.flatnonzero(sw[:-1] & ~sw[1:]) + 1
    onsets = onsets[onsets > TRANSIENT / dt]
    stance = [(t - ends[ends < t][-1]) * dt for t in onsets if np.any(ends < t)]
    return rec.foot_x[i, onsets - 1, LEG], np.array(stance)


def test_extra_force_raises_the_load_signal(runs):
    rec, cfg, _ = runs
    first = int(TRANSIENT / cfg.ctrl_dt)
    stance = rec.swinging[:, first:, LEG] < 0.5
    free, loaded = (rec.load[i, first:, LEG][stance[i]].mean() for i in (0, 1))
    assert loaded > free + 0.2 * FORCE, (free, loaded)
    assert not rec.fell.any() and not rec.diverged.any()


def test_loaded_leg_lifts_off_further_back_and_stands_longer(runs):
    rec, cfg, gain = runs
    dt = cfg.ctrl_dt
    (lift_free, stance_free), (lift_loaded, stance_loaded) = (_steps(rec, i, dt) for i in (0, 1))
    assert lift_free.size >= 2 and lift_loaded.size >= 2
    # Expected rear shift: gain × the rise of L2's relative load during stance (coactivation of
    # the neighbours' signals can add to it, hence the upper bound of 3×).
    first = int(TRANSIENT / dt)
    rel = [pep.relative_load(jnp.asarray(rec.load[i, first:]), jnp.ones(6))[:, LEG] for i in (0, 1)]
    st = [rec.swinging[i, first:, LEG] < 0.5 for i in (0, 1)]
    rise = float(np.asarray(rel[1])[st[1]].mean() - np.asarray(rel[0])[st[0]].mean())
    expected = abs(gain) * min(rise, 2.0)
    shift = float(np.median(lift_free) - np.median(lift_loaded))  # > 0: further back
    assert rise > 0.5, rise
    assert 0.5 * expected <= shift <= 3.0 * expected, (shift, expected)
    # A later lift-off at the same speed is a longer stance: ≈ shift / v.
    longer = float(np.median(stance_loaded) - np.median(stance_free))
    assert longer >= 0.5 * shift / VELOCITY, (longer, shift / VELOCITY)


def test_without_rule5_the_extra_load_does_not_move_lift_off(runs):
    rec, cfg, gain = runs
    lift_free, _ = _steps(rec, 0, cfg.ctrl_dt)
    lift_control, _ = _steps(rec, 2, cfg.ctrl_dt)
    loaded_shift = abs(gain) * 1.0  # the effect rule 5 produces for a unit rise
    assert abs(float(np.median(lift_free) - np.median(lift_control))) < 0.5 * loaded_shift
