"""Rule 6, the treading-on-tarsus reflex (seed Sect. 4.2): geometry, gating, and the scenario.

Unit tests drive the pure functions of ``walknet_jax/controller/rule6.py`` with hand-computed
cases; the closed-loop tests run the ``rule6`` scenario (quick: 5 s, one compiled batch of 3 + 3
forward trials and 2 backward runs).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import controller, kinematics, legs, presets, scenarios
from walknet_jax import types as T
from walknet_jax.bodies import kinematic
from walknet_jax.controller import rule6
from walknet_jax.scenarios import rule6 as scen
from walknet_jax.types import Config, Rule6Params, Sensors

pytestmark = pytest.mark.slow  # rule 6's provocation rollouts

CFG = Config()


@pytest.fixture(scope="module")
def r6() -> Rule6Params:
    return T.as_array_tree(Rule6Params(**rule6.default_params(gain=1.0)))


def _feet(dx_l2: float, dy_l2: float = 0.0) -> jnp.ndarray:
    """(6, 3) feet: L1 at (0.25, 0.31), L2 displaced from L1 by (dx, dy), others far away."""
    feet = np.zeros((6, 3))
    feet[:, 0] = [0.25, 0.25 + dx_l2, -0.4, 0.25, -0.1, -0.4]
    feet[:, 1] = legs.SIDE * 0.31
    feet[1, 1] += dy_l2
    feet[:, 2] = -0.2
    return jnp.asarray(feet, jnp.float32)


def test_presets_have_rule6_off():
    for name in presets.PRESETS:
        assert float(presets.get_preset(name).rule6.gain) == 0.0


@pytest.mark.parametrize(
    ("dx", "dy", "expected"),
    [(0.03, 0.0, 1.0), (-0.035, 0.0, 1.0), (0.05, 0.0, 0.0), (0.0245, 0.033, 0.0)],
)
def test_stimulus_is_a_touch_within_the_radius(r6, dx, dy, expected):
    """Horizontal distance 0.03 / 0.035 m < 0.04 m: touch; 0.05 m and hypot(0.0245, 0.033) =
    0.0411 m > 0.04 m: none."""
    s = rule6.tarsus_stimulus(_feet(dx, dy), jnp.ones(6), jnp.float32(1.0), r6, CFG)
    assert float(s[0, 1]) == expected  # [sender L1, receiver L2]


def test_stimulus_needs_the_sender_on_the_ground_or_the_brush(r6):
    feet = _feet(0.01)
    swinging_l1 = jnp.ones(6).at[0].set(0.0)
    assert float(rule6.tarsus_stimulus(feet, swinging_l1, 1.0, r6, CFG)[0, 1]) == 0.0
    brush = r6.replace(stimulus=jnp.zeros(6).at[0].set(1.0), stimulus_window=jnp.array([2.0, 3.0]))
    far = _feet(0.5)
    inside = rule6.tarsus_stimulus(far, jnp.ones(6), jnp.float32(2.5), brush, CFG)
    before = rule6.tarsus_stimulus(far, jnp.ones(6), jnp.float32(1.9), brush, CFG)
    assert float(inside[0, 1]) == 1.0 and float(before[0, 1]) == 0.0
    assert float(inside[3, 4]) == 0.0  # R1's tarsus was not touched


def test_channel_open_in_both_directions_on_anterior_to_posterior_edges(r6):
    """Seed 4.2: TOT is active in backward walking too, and only from the anterior tarsus."""
    ones = jnp.ones(6)
    fw = rule6.channel_inputs(1.0, 0.0, ones, r6)
    bw = rule6.channel_inputs(0.0, 1.0, ones, r6)
    np.testing.assert_array_equal(np.asarray(fw), legs.IPSI_ANT_TO_POST)
    np.testing.assert_array_equal(np.asarray(bw), legs.IPSI_ANT_TO_POST)
    assert float(jnp.sum(rule6.channel_inputs(0.0, 0.0, ones, r6))) == 0.0
    no_l1 = rule6.channel_inputs(1.0, 0.0, ones.at[0].set(0.0), r6)
    assert float(no_l1[0, 1]) == 0.0 and float(no_l1[1, 2]) == 1.0


def _update(r6, state, *, was, now, stim, tfw=1.0, tbw=0.0, speed=0.3):
    foot_x = jnp.asarray([0.25, 0.26, -0.4, 0.25, -0.1, -0.4], jnp.float32)
    return rule6.update(
        state,
        r6,
        was,
        now,
        stim,
        r6.edges,
        jnp.float32(0.5),  # channel rate: τ 0.02 s at dt 0.01 s
        foot_x,
        jnp.float32(speed),
        jnp.full(6, tfw),
        jnp.full(6, tbw),
        CFG,
    )


def test_trigger_at_the_end_of_a_swing_steps_against_the_walking_direction(r6):
    state = rule6.init_state(r6, jnp.ones(6), CFG.ctrl_dt)
    stim = jnp.zeros((6, 6)).at[0, 1].set(1.0)
    was, now = jnp.zeros(6).at[1].set(1.0), jnp.zeros(6)
    new, trig = _update(r6, state, was=was, now=now, stim=stim)
    np.testing.assert_array_equal(np.asarray(trig), [0, 1, 0, 0, 0, 0])
    assert float(new.target[1]) == pytest.approx(0.26 - 0.10, abs=1e-6)  # back step, forward
    assert float(new.active[1]) == 1.0 and float(new.timer[1]) == 0.0
    bw, _ = _update(r6, state, was=was, now=now, stim=stim, tfw=0.0, tbw=1.0)
    assert float(bw.target[1]) == pytest.approx(0.26 + 0.10, abs=1e-6)  # backward: forward step
    # The target is a ground point: next step it has moved back by v·dt in the body frame.
    nxt, trig2 = _update(r6, new, was=now, now=now, stim=stim)
    assert float(trig2[1]) == 0.0
    assert float(nxt.target[1]) == pytest.approx(0.16 - 0.3 * CFG.ctrl_dt, abs=1e-6)
    assert float(nxt.active[1]) == 1.0  # still within the pulse


def test_no_trigger_without_swing_end_gain_or_after_a_tot_step(r6):
    state = rule6.init_state(r6, jnp.ones(6), CFG.ctrl_dt)
    stim = jnp.zeros((6, 6)).at[0, 1].set(1.0)
    ended = {"was": jnp.zeros(6).at[1].set(1.0), "now": jnp.zeros(6)}
    assert float(_update(r6, state, was=jnp.zeros(6), now=jnp.zeros(6), stim=stim)[1][1]) == 0
    assert float(_update(r6, state, stim=jnp.zeros((6, 6)), **ended)[1][1]) == 0  # no touch
    assert float(_update(r6.replace(gain=jnp.float32(0.0)), state, stim=stim, **ended)[1][1]) == 0
    running = state.replace(active=jnp.zeros(6).at[1].set(1.0), timer=jnp.full(6, 20))
    new, trig = _update(r6, running, stim=stim, **ended)  # the TOT step itself ends here
    assert float(trig[1]) == 0.0 and float(new.active[1]) == 0.0
    # A TOT step still in the air after max_duration (0.5 s = 50 steps) gives up.
    stuck = state.replace(active=jnp.zeros(6).at[1].set(1.0), timer=jnp.full(6, 60))
    swing = jnp.zeros(6).at[1].set(1.0)
    assert float(_update(r6, stuck, was=swing, now=swing, stim=stim)[0].active[1]) == 0.0
    # L3 on L2's tarsus is an edge too; L1 "on" L2's tarsus (posterior sender) is not.
    assert float(r6.edges[1, 2]) == 1.0 and float(r6.edges[1, 0]) == 0.0


def test_pulse_drives_swing_and_inhibits_stance_for_its_duration(r6):
    state = rule6.init_state(r6, jnp.ones(6), CFG.ctrl_dt)
    state = state.replace(active=jnp.zeros(6).at[1].set(1.0), timer=jnp.zeros(6, jnp.int32))
    inp = np.asarray(rule6.motivation_inputs(state, r6, CFG.ctrl_dt))
    assert inp[T.leg_unit(T.SWING, 1)] == pytest.approx(5.0)
    assert inp[T.leg_unit(T.STANCE, 1)] == pytest.approx(-5.0)
    assert np.count_nonzero(inp) == 2
    # 0.05 s = 5 steps: the pulse is on at timer 0 … 4, off from 5 (clock.py).
    last = state.replace(timer=jnp.full(6, 4, jnp.int32))
    assert np.count_nonzero(np.asarray(rule6.motivation_inputs(last, r6, CFG.ctrl_dt))) == 2
    late = state.replace(timer=jnp.full(6, 5, jnp.int32))
    assert np.count_nonzero(np.asarray(rule6.motivation_inputs(late, r6, CFG.ctrl_dt))) == 0


def test_fresh_lift_restarts_the_filters_of_the_triggered_leg(r6):
    lift = jnp.full((6, 2), 0.9)
    out = np.asarray(rule6.fresh_lift(lift, jnp.zeros(6).at[1].set(1.0), r6))
    np.testing.assert_allclose(out[1], [0.7, 0.7], atol=1e-6)  # 1 − lift_scale (0.3)
    np.testing.assert_allclose(np.delete(out, 1, axis=0), 0.9)


_STEP = jax.jit(controller.walknet_step, static_argnums=1)


def _open_loop(velocity: float, n_steps: int = 30):
    """Scripted sensors into ``walknet_step``: L2 ends a swing (all feet on the ground, posture
    fixed) while L1's tarsus is brushed. Returns per step L2's swing state, TOT state and α
    command (rad/s)."""
    cfg = Config(swing_net=2)
    p = presets.get_preset("tuned", velocity)
    brush = p.rule6.replace(
        gain=jnp.float32(1.0),
        stimulus=jnp.zeros(6).at[0].set(1.0),
        stimulus_window=jnp.array([0.0, 100.0]),
    )
    p = p.replace(rule6=brush)
    q = kinematic.start_posture(p)
    state = controller.init_controller(p, cfg)
    act = state.activation.at[T.leg_unit(T.SWING, 1)].set(1.0)
    state = state.replace(
        activation=act.at[T.leg_unit(T.STANCE, 1)].set(0.0),
        swinging=state.swinging.at[1].set(1.0),
        time_in_state=jnp.full(6, 50, jnp.int32),  # 0.5 s into the swing
    )
    out = []
    for i in range(n_steps):
        sensors = Sensors(
            joint_angles=q,
            joint_velocities=jnp.zeros((6, 3)),
            foot_positions=kinematics.forward_kinematics(q),
            contact=jnp.ones(6),
            load=jnp.full(6, 20.0),
            body_velocity=jnp.array([velocity, 0.0, 0.0]),
            body_height=jnp.float32(0.2),
            time=jnp.float32(i * cfg.ctrl_dt),
        )
        state, cmd = _STEP(p, cfg, state, sensors)
        out.append(
            (
                float(state.swinging[1]),
                float(state.rule6.active[1]),
                float(cmd.joint_velocities[1, 0]),
            )
        )
    return np.array(out)


@pytest.mark.parametrize(("velocity", "sign"), [(0.3, -1.0), (-0.3, 1.0)])
def test_open_loop_tot_swing_addresses_the_opposite_motoneuron_pool(velocity, sign):
    """Seed 4.2 (Schmitz and Hassfeld 1989): forward, the front-tarsus stimulus at the end of
    the middle leg's swing activates the retractor (α̇ < 0, a back step); backward, the
    protractor (α̇ > 0) — always against the leg's normal swing (α̇ > 0 forward, < 0 backward)."""
    rec = _open_loop(velocity)
    swing, active, alpha_dot = rec.T
    assert swing[0] == 0.0 and active[0] == 1.0  # the swing ended on the stimulus: elicited
    tot = (swing > 0.5) & (active > 0.5)
    assert 5 <= tot.sum() <= 20  # a brief swing: min. swing time 0.1 s, then ground contact
    assert np.all(sign * alpha_dot[tot] > 0)
    assert active[-1] == 0.0 and swing[-1] == 0.0  # over, and not elicited again


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return scenarios.run("rule6", tmp_path_factory.mktemp("rule6"), quick=True)


def test_forward_touchdown_on_front_tarsus_gives_a_short_back_step(result):
    m = result.metrics
    assert m["fw_L2_touchdowns_on_L1_tarsus"] >= 1
    assert m["fw_back_steps"] == m["fw_L2_touchdowns_on_L1_tarsus"]
    lo, hi = scen.STEP_RANGE
    assert all(lo <= r <= hi for r in m["fw_back_step_ratio"])  # rearward, about step_length
    assert all(dx < 0 for dx in m["fw_back_step_dx_m"])
    assert all(d > m["radius_m"] for d in m["fw_after_step_dist_m"])  # off the tarsus
    assert all(t < 0.35 for t in m["fw_back_step_duration_s"])  # brief (a swing is ≈ 0.45 s)
    assert m["fw_unprovoked_tot_steps"] == 0 and m["fw_touchdowns_on_tarsus_without_tot"] == 0
    # All receivers (hind legs land on the middle tarsi unprovoked in `tuned`): same reaction.
    assert len(m["fw_all_tot_step_ratio"]) > m["fw_back_steps"]
    assert all(lo <= r <= hi for r in m["fw_all_tot_step_ratio"])
    assert all(d > m["radius_m"] for d in m["fw_all_after_step_dist_m"])


def test_forward_control_without_rule6_stays_on_the_tarsus(result):
    m = result.metrics
    assert m["fw_off_tot_steps"] == 0 and m["fw_off_touchdowns_on_tarsus"] >= 1
    assert min(m["fw_off_time_on_tarsus_s"]) > 0.0  # it stays there (until L1 lifts off)


def test_backward_front_tarsus_gives_the_unreasonable_forward_step(result):
    m = result.metrics
    assert m["bw_stimulated_touchdowns"] >= 1
    assert m["bw_forward_steps"] == m["bw_stimulated_touchdowns"]
    lo, hi = scen.STEP_RANGE
    assert all(lo <= r <= hi for r in m["bw_forward_step_ratio"])
    assert m["bw_tot_steps_before_stimulus"] == 0
    assert m["bw_hind_stimulus_tot_steps"] == 0  # hind tarsus elicits nothing (seed 4.2)
    assert m["bw_L2_L1_touchdown_dist_min_m"] > 5 * m["radius_m"]  # "far away from the front leg"
    assert result.passed
    assert all(f.exists() and f.stat().st_size < 300_000 for f in result.figures)
