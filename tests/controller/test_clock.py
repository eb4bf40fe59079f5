"""The control-step clock (clock.py): hand-computed windows at dt = 0.01 s, for every preset.

Every expected step below is worked out in exact decimal arithmetic (``fractions``): a window
``[t0, t1)`` s holds the steps n with ``t0 ≤ n·dt < t1``. The float32 clock these replace added
0.01 s per step (37 × 0.01 = 0.36999992 < 0.37) and failed ``test_rule2_window_of_every_preset``
in every preset (seed2013 and tuned kept the window open one step too long, hector2021 opened it
one step late).
"""

from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import controller, presets, rollout
from walknet_jax.controller import clock, rules
from walknet_jax.types import Config, Sensors

CFG = Config()
DT = Fraction("0.01")


def _exact(t: float) -> Fraction:
    """The decimal a float32 Param stands for (0.37f → 37/100)."""
    return Fraction(f"{float(t):.6f}")


def _exact_window(t0: float, t1: float) -> list[int]:
    return [n for n in range(200) if _exact(t0) <= n * DT < _exact(t1)]


@pytest.mark.parametrize(
    ("t", "n"), [(0.37, 37), (0.27, 27), (0.32, 32), (0.2, 20), (0.125, 13), (0.0, 0), (1.0, 100)]
)
def test_steps_of_hand_values(t, n):
    assert clock.steps(t, 0.01) == n
    assert int(clock.steps(jnp.float32(t), 0.01)) == n  # float32 Params too
    assert int(clock.steps(jnp.float32(t) + jnp.float32(0.05), 0.01)) == round((t + 0.05) * 100)


def test_window_from_037_opens_at_step_37():
    k = jnp.arange(30, 50)
    on = np.asarray(clock.window(k, jnp.float32(0.37), jnp.float32(0.37) + 0.05, 0.01, CFG))
    np.testing.assert_array_equal(np.nonzero(on)[0] + 30, [37, 38, 39, 40, 41])
    for t0 in (0.27, 0.32):  # 0.27 s and 0.32 s open at steps 27 and 32
        on = np.asarray(clock.window(jnp.arange(20, 40), jnp.float32(t0), 1.0, 0.01, CFG))
        assert int(np.argmax(on)) + 20 == round(t0 * 100)


@pytest.mark.parametrize(("v", "last"), [(0.1, 26), (0.45, 12), (0.6, None)])
def test_delay_1b_windows(seed_params, v, last):
    """seed2013: delay_1b = 0.27 s (v 0.1), 0.125 s (0.45), 0 (0.6) → stance steps 0 … last."""
    k = jnp.arange(0, 40, dtype=jnp.int32)
    act = np.asarray(rules.rule1_activity(jnp.zeros(40), k, jnp.float32(v), seed_params.rules, CFG))
    on = np.nonzero(act > 0)[0]
    if last is None:
        assert on.size == 0
    else:
        np.testing.assert_array_equal(on, np.arange(last + 1))
        assert act[0] == pytest.approx(0.25)  # −0.05 = 0.25 · −0.20


def test_minimum_swing_ignores_contact_in_the_first_20_steps(seed_params):
    """0.2 s minimum swing: contact is ignored in swing steps 1 … 19 (the onset step is 0)."""
    p = seed_params.replace(motivation=seed_params.motivation.replace(min_swing_time=0.2))
    mp = p.motivation
    gates = [
        float(controller.early_swing(jnp.ones(6), jnp.full(6, k - 1), mp, CFG)[0])
        for k in range(1, 23)
    ]
    np.testing.assert_array_equal(np.nonzero(gates)[0] + 1, np.arange(1, 20))


def _static_sensors(params) -> Sensors:
    sw = params.swing
    feet = jnp.stack([sw.aep_x_fw, sw.foot_y, jnp.full(6, -0.2)], axis=-1)
    q = jnp.zeros((6, 3))
    return Sensors(q, q, feet, jnp.ones(6), jnp.full(6, 20.0), jnp.zeros(3), 0.2, 0.0)


@pytest.mark.parametrize("preset", presets.PRESETS)
def test_rule2_window_of_every_preset(preset):
    """The controller's own timer, stepped from a stance onset: rule 2 is on exactly in the
    steps of exact decimal arithmetic, and the minimum-swing gate and rule 1's delay too."""
    params = presets.get_preset(preset)
    r = params.rules
    state = controller.init_controller(params, CFG)
    state = state.replace(time_in_state=jnp.zeros(6, jnp.int32))  # every leg's stance onset
    sensors = _static_sensors(params)  # feet at the AEP: no leg reaches its PEP
    step = jax.jit(lambda s: controller.walknet_step(params, CFG, s, sensors)[0])
    timers = [int(state.time_in_state[0])]
    for _ in range(80):
        state = step(state)
        assert state.time_in_state.dtype == jnp.int32 and not np.any(state.swinging)
        timers.append(int(state.time_in_state[0]))
    np.testing.assert_array_equal(timers, np.arange(81))
    k = jnp.asarray(timers, jnp.int32)
    r2 = np.asarray(rules.rule2_activity(jnp.zeros(81), k, r, CFG))
    expected = _exact_window(r.r2_start, float(r.r2_start) + float(r.r2_duration))
    np.testing.assert_array_equal(np.nonzero(r2)[0], expected)
    assert len(expected) == round(float(r.r2_duration) * 100)  # 0.05 s: 5 steps (tuned_coupled 6)
    r1 = r.replace(r1_stance_ratio=jnp.float32(1.0))  # tuned's is 0: see the window itself
    for v in presets.VELOCITY_RANGE[preset]:
        v_rule = float(r.velocity_scale) * v
        act = np.asarray(rules.rule1_activity(jnp.zeros(81), k, jnp.float32(v_rule), r1, CFG))
        delay = float(rules.delay_1b(jnp.float32(v_rule), r))
        np.testing.assert_array_equal(np.nonzero(act)[0], _exact_window(0.0, delay))


def test_records_time_is_steps_times_dt(tuned_params):
    cfg = Config(duration=0.5)
    rec = rollout.rollout(tuned_params, cfg, jax.random.key(0))
    steps = np.arange(1, 51)
    np.testing.assert_allclose(np.asarray(rec.time), steps / 100, rtol=1.2e-7)  # one rounding
    np.testing.assert_array_equal(np.asarray(clock.step_at(rec.time, cfg.ctrl_dt)), steps)


def test_a_start_state_with_float_step_counts_runs(tuned_params):
    """A start state whose timers were promoted to floats (whole steps) is cast back."""
    cfg = Config(duration=0.2)
    ctrl, body = rollout.initial_state(tuned_params, cfg, jax.random.key(0))
    ctrl = ctrl.replace(time_in_state=jnp.where(jnp.arange(6) < 3, 0.0, ctrl.time_in_state))
    (final, _), _ = jax.jit(rollout.simulate, static_argnums=1)(
        tuned_params, cfg, jax.random.key(0), (ctrl, body)
    )
    assert final.time_in_state.dtype == jnp.int32
