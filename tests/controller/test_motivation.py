"""Motivation units (seed Sect. 3.3): low-pass dynamics, WTA, and the controller driven open-loop."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import controller
from walknet_jax import types as T
from walknet_jax.controller import motivation
from walknet_jax.types import Config, Sensors


@pytest.mark.parametrize("tau", [0.05, 0.1, 0.3])
def test_step_response_reaches_63_percent_after_tau(tau):
    dt = 0.01
    n = T.N_UNITS
    w, bias = jnp.zeros((n, n)), jnp.zeros(n)
    taus = jnp.full(n, tau)
    a = jnp.zeros(n)
    step_input = jnp.full(n, 1.0)
    trace = []
    for _ in range(int(3 * tau / dt)):
        a = motivation.update(a, w, bias, taus, step_input, dt)
        trace.append(float(a[0]))
    crossing = int(np.argmax(np.asarray(trace) >= 1 - np.exp(-1))) + 1  # steps until ≥ 63 %
    assert abs(crossing - tau / dt) <= 1


def test_output_is_clipped_piecewise_linear():
    a = jnp.array([-1.0, 0.0, 0.3, 1.0, 2.5])
    np.testing.assert_allclose(motivation.outputs(a), [0.0, 0.0, 0.3, 1.0, 1.0])


def _run_network(inputs_fn, steps, a0=None):
    w, bias, tau = (jnp.asarray(x, jnp.float32) for x in motivation.default_network())
    a = jnp.asarray(motivation.initial_activation() if a0 is None else a0, jnp.float32)
    trace = []
    for i in range(steps):
        a = motivation.update(a, w, bias, tau, inputs_fn(i), 0.01)
        trace.append(np.asarray(a))
    return np.asarray(trace)


def test_swing_stance_wta_is_bistable_and_switches_on_sensors():
    cmd = motivation.command_inputs(jnp.float32(0.3), jnp.ones(6))
    sw, st = T.leg_unit(T.SWING, 0), T.leg_unit(T.STANCE, 0)
    pep = jnp.zeros(6).at[0].set(1.0)

    # PEP sensor for 5 steps, then nothing: the leg switches to swing and stays there.
    def inputs(i):
        sens = motivation.sensor_inputs(pep if i < 5 else jnp.zeros(6), jnp.ones(6) * (i < 5), 2.0)
        return cmd + sens

    trace = _run_network(inputs, 40)
    o = np.clip(trace, 0, 1)
    assert o[-1, sw] == pytest.approx(1.0) and o[-1, st] == pytest.approx(0.0)
    # Never both above 0.5 for more than a few control steps.
    both = (o[:, sw] > 0.5) & (o[:, st] > 0.5)
    assert both.sum() <= 3
    # Touchdown then switches it back to stance, which persists.
    a_swing = trace[-1]
    td = jnp.zeros(6).at[0].set(1.0)
    back = np.clip(
        _run_network(lambda i: cmd + motivation.sensor_inputs(jnp.zeros(6), td, 2.0), 40, a_swing),
        0,
        1,
    )
    assert back[-1, st] == pytest.approx(1.0) and back[-1, sw] == pytest.approx(0.0)


def test_walk_stand_and_forward_backward_wta():
    stand_cmd = motivation.command_inputs(jnp.float32(0.0), jnp.ones(6))
    o = np.clip(_run_network(lambda i: stand_cmd, 60)[-1], 0, 1)
    assert o[T.STAND] == pytest.approx(1.0) and o[T.WALK] == pytest.approx(0.0)
    back_cmd = motivation.command_inputs(jnp.float32(-0.2), jnp.ones(6))
    o = np.clip(_run_network(lambda i: back_cmd, 60)[-1], 0, 1)
    assert o[T.BACKWARD] == pytest.approx(1.0) and o[T.FORWARD] == pytest.approx(0.0)
    assert o[T.leg_unit(T.TARGET_BW, 2)] > 0.5 > o[T.leg_unit(T.TARGET_FW, 2)]
    # An amputated leg's leg unit goes off.
    cmd = motivation.command_inputs(jnp.float32(0.2), jnp.ones(6).at[1].set(0.0))
    o = np.clip(_run_network(lambda i: cmd, 30)[-1], 0, 1)
    assert o[T.leg_unit(T.LEG, 1)] == 0.0 and o[T.leg_unit(T.LEG, 0)] == 1.0


def test_controller_open_loop_lifts_leg_at_pep(seed_params):
    """Scripted sensors: L1's foot moves back at 0.2 m/s; its swing starts at the PEP."""
    cfg = Config()
    params = seed_params.replace(velocity=jnp.float32(0.2))
    # Silence coordination so that the default PEP alone decides.
    params = params.replace(rules=params.rules.replace(gain=jnp.zeros(T.N_RULES)))
    state = controller.init_controller(params, cfg)
    aep, pep = np.asarray(params.swing.aep_x_fw), np.asarray(params.swing.pep_x_fw)
    q0 = jnp.zeros((6, 3))
    lift_time = None
    step = jax.jit(lambda s, sen: controller.walknet_step(params, cfg, s, sen))
    for i in range(200):
        t = i * cfg.ctrl_dt
        x = aep - 0.2 * t * np.array([1, 0, 0, 0, 0, 0])  # only L1 moves; others stay at AEP
        feet = jnp.stack([jnp.asarray(x), params.swing.foot_y, jnp.full(6, -0.2)], axis=-1)
        sensors = Sensors(
            joint_angles=q0,
            joint_velocities=q0,
            foot_positions=feet,
            contact=jnp.ones(6),
            load=jnp.full(6, 20.0),
            body_velocity=jnp.zeros(3),
            body_height=jnp.float32(0.2),
            time=jnp.float32(t),
        )
        state, _ = step(state, sensors)
        if lift_time is None and float(state.swinging[0]) > 0.5:
            lift_time = t
    expected = (aep[0] - pep[0]) / 0.2  # time to reach the PEP
    assert lift_time is not None
    assert lift_time == pytest.approx(expected, abs=0.04)  # sensor lag + WTA switch: ≤ 4 steps
    assert np.all(np.asarray(state.swinging[1:]) == 0)
