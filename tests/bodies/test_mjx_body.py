"""MJX body: model, sensing, load, amputation as data, divergence guard (CPU, small).

One batch of configurations is compiled once per module and serves most tests: the 22 masks with
≤ 2 amputated legs, one configuration poisoned with a NaN force, one with an extra downward
force on the L2 coxa. All stand with zero commanded joint velocity (position hold).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from walknet_jax import kinematics, legs, presets
from walknet_jax.bodies import mjx_body, mjx_stance
from walknet_jax.types import Commands, Config, Sensors

pytestmark = pytest.mark.slow  # MJX compiles (about 2 min on 2 cores)

CFG = Config(body="mjx", duration=1.0)
N_HOLD = 60  # control steps of standing (0.6 s)
MASKS = np.array(legs.all_masks(2))  # (22, 6), intact first
POISON, LOADED = len(MASKS), len(MASKS) + 1
EXTRA_FORCE = 40.0  # N, downward on the L2 coxa


def _hold_commands() -> Commands:
    return Commands(
        joint_velocities=jnp.zeros((6, 3)),
        swing=jnp.zeros(6),
        stance=jnp.ones(6),
        body_velocity=jnp.zeros(2),
    )


def _hold(params, state):
    """Stand N_HOLD control steps; return final state and mean loads over the last 0.2 s."""

    def step(s, _):
        s = mjx_body.advance(params, CFG, s, _hold_commands())
        return s, mjx_body.sense(params, CFG, s).load

    state, loads = jax.lax.scan(step, state, None, length=N_HOLD)
    return state, loads[-20:].mean(axis=0)


def _stack(tree, n):
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), tree)


@pytest.fixture(scope="module")
def batch():
    base = presets.get_preset("seed2013")
    masks = np.concatenate([MASKS, np.ones((2, 6))])
    params = _stack(base, len(masks)).replace(leg_mask=jnp.asarray(masks, jnp.float32))
    init = jax.jit(jax.vmap(lambda p: mjx_body.init(p, CFG, None)))
    states = init(params)
    info = mjx_body.model_info(CFG)
    coxa = mujoco.mj_name2id(info.mj_model, mujoco.mjtObj.mjOBJ_BODY, "L2_coxa")
    xfrc = states.data.xfrc_applied
    xfrc = xfrc.at[LOADED, coxa, 2].set(-EXTRA_FORCE).at[POISON, info.torso, 0].set(jnp.nan)
    poisoned = states.replace(data=states.data.replace(xfrc_applied=xfrc))
    hold = jax.jit(jax.vmap(_hold))
    final, loads = hold(params, poisoned)
    clean = states.replace(data=states.data.replace(xfrc_applied=xfrc.at[POISON].set(0.0)))
    final_clean, loads_clean = hold(params, clean)
    return {
        "base": base,
        "params": params,
        "init_states": poisoned,
        "final": final,
        "loads": np.asarray(loads),
        "final_clean": final_clean,
        "loads_clean": np.asarray(loads_clean),
        "hold": hold,
        "init": init,
        "info": info,
    }


def test_model_masses_and_contacts():
    info = mjx_body.load_model()
    m = info.mj_model
    assert m.nu == 18 and m.njnt == 19
    np.testing.assert_allclose(info.total_mass, legs.TOTAL_MASS, rtol=1e-9)
    np.testing.assert_allclose(m.opt.timestep, CFG.ctrl_dt / CFG.n_substeps)
    # Only foot–floor pairs can collide.
    colliding = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in colliding}
    assert names == {"floor"} | {f"{n}_foot" for n in legs.LEG_NAMES}
    np.testing.assert_allclose(m.jnt_range[1:].reshape(6, 3, 2), legs.JOINT_LIMITS)


def test_fk_equals_mjx_foot_sites():
    """The MJX chain is the chain of kinematics.py: sites in the body frame equal FK."""
    info = mjx_body.load_model()
    rng = np.random.default_rng(0)
    q = rng.uniform(legs.JOINT_LIMITS[..., 0], legs.JOINT_LIMITS[..., 1], size=(4, 6, 3))
    yaw = rng.uniform(-np.pi, np.pi, 4)
    root = np.zeros((4, 7))
    root[:, :3] = rng.normal(size=(4, 3))
    root[:, 3], root[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
    qpos = jnp.asarray(np.concatenate([root, q.reshape(4, 18)], axis=1), jnp.float32)

    def sites(qp):
        d = mjx.kinematics(info.model, mjx.make_data(info.model).replace(qpos=qp))
        rot = d.xmat[info.torso]
        return (d.site_xpos[info.foot_sites] - d.xpos[info.torso]) @ rot

    got = jax.jit(jax.vmap(sites))(qpos)
    want = jax.vmap(kinematics.forward_kinematics)(jnp.asarray(q, jnp.float32))
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_standing_loads_equal_weight(batch):
    weight = batch["info"].total_mass * 9.81
    assert abs(batch["loads"][0].sum() - weight) / weight < 0.05
    assert np.all(batch["loads"][0] > 5.0)  # every leg carries part of the weight
    height = float(batch["final"].data.qpos[0, 2])
    assert abs(height - float(batch["base"].stance.body_height)) < 0.02


def test_sensed_feet_are_fk_of_sensed_angles(batch):
    """Sensed feet = FK of the sensed angles (in the levelled frame when ``LEVEL_FEET``)."""
    state = jax.tree_util.tree_map(lambda x: x[0], batch["final"])
    sensors = mjx_body.sense(batch["base"], CFG, state)
    fk = kinematics.forward_kinematics(sensors.joint_angles)
    tilt = mjx_body.tilt(mjx_body._rotation(state.data.qpos))
    want = fk @ tilt.T if mjx_body.LEVEL_FEET else fk
    np.testing.assert_allclose(sensors.foot_positions, want, atol=1e-6)
    np.testing.assert_allclose(sensors.foot_positions, fk, atol=3e-3)  # standing: nearly level
    # … and the standing feet are on the floor: the FK foot point is the sole, so body height −
    # foot depth ≈ 0 (within r·(1 − cos tibia tilt) ≤ 3 mm and the contact penetration).
    z_world = sensors.body_height + sensors.foot_positions[:, 2]
    np.testing.assert_allclose(z_world, 0.0, atol=5e-3)
    assert np.all(np.asarray(sensors.contact) == 1.0)


def test_amputated_legs_carry_zero_force_in_one_batch(batch):
    assert batch["hold"]._cache_size() == 1  # the whole batch, all 22 masks: one compilation
    loads = batch["loads"][: len(MASKS)]
    assert np.all(loads[MASKS == 0] == 0.0)
    assert np.all(loads[MASKS == 1] >= 0.0)
    diag = jax.vmap(lambda p, s: mjx_body.diagnostics(p, CFG, s))(batch["params"], batch["final"])
    assert not np.any(np.asarray(diag["diverged"])[: len(MASKS)])
    # With one leg removed the hexapod still stands (static stability with 5 legs).
    one_removed = MASKS.sum(axis=1) == 5
    assert not np.any(np.asarray(diag["fell"])[: len(MASKS)][one_removed])
    weight = batch["info"].total_mass * 9.81
    np.testing.assert_allclose(loads[one_removed].sum(axis=1), weight, rtol=0.05)


def test_divergence_guard_freezes_only_the_poisoned_configuration(batch):
    final, clean = batch["final"], batch["final_clean"]
    assert bool(final.diverged[POISON]) and not np.any(
        np.delete(np.asarray(final.diverged), POISON)
    )
    # Frozen at the last finite state (here: its initial state), still finite.
    np.testing.assert_array_equal(final.data.qpos[POISON], batch["init_states"].data.qpos[POISON])
    assert np.all(np.isfinite(np.asarray(final.data.qpos[POISON])))
    others = np.arange(len(final.diverged)) != POISON
    np.testing.assert_allclose(final.data.qpos[others], clean.data.qpos[others], atol=1e-6)


def test_loading_one_leg_raises_its_load(batch):
    leg = legs.leg_index("L2")
    loaded, intact = batch["loads"][LOADED], batch["loads"][0]
    gain = loaded - intact
    assert gain[leg] > 0.2 * EXTRA_FORCE
    assert gain[leg] > gain[legs.leg_index("R2")]  # more than its contralateral partner
    assert gain[:3].sum() > gain[3:].sum()  # the loaded side carries the extra force
    weight = batch["info"].total_mass * 9.81
    assert abs(loaded.sum() - (weight + EXTRA_FORCE)) / weight < 0.05


def test_mj_step_and_mjx_step_agree(batch):
    """C MuJoCo and MJX on the same model and start state, servos holding, 0.1 s."""
    info = batch["info"]
    state0 = jax.tree_util.tree_map(lambda x: x[0], batch["init_states"])
    m = info.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(state0.data.qpos)
    d.ctrl[:] = np.asarray(state0.data.ctrl)
    dx = mjx.put_data(m, d)
    step = jax.jit(lambda d: jax.lax.fori_loop(0, 10, lambda _, x: mjx.step(info.model, x), d))
    for _ in range(5):
        mujoco.mj_step(m, d, nstep=10)
        dx = step(dx)
        np.testing.assert_allclose(np.asarray(dx.qpos), d.qpos, atol=2e-4)
        np.testing.assert_allclose(np.asarray(dx.qvel), d.qvel, atol=2e-2)


def test_stance_jacobian_matches_autodiff():
    q = jnp.asarray(np.random.default_rng(1).uniform(-0.8, 0.8, (6, 3)), jnp.float32)
    full = jax.jacfwd(kinematics.forward_kinematics)(q)
    per_leg = jnp.stack([full[k, :, k, :] for k in range(6)])
    np.testing.assert_allclose(mjx_stance.leg_jacobian(q), per_leg, atol=1e-5)


def test_stance_net_realises_the_commanded_foot_velocity():
    """J·q̇_prop = (propulsion, height control) exactly: γ's vertical side effect is compensated."""
    base = presets.get_preset("tuned_mjx", velocity=0.75).replace(yaw_rate=jnp.float32(0.3))
    rng = np.random.default_rng(2)
    for phase in rng.uniform(0.0, 1.0, (3, 6)):
        q = mjx_body.initial_joint_angles(base.replace(start_phase=jnp.asarray(phase, jnp.float32)))
        q = q + jnp.asarray(rng.normal(0.0, 0.03, (6, 3)), jnp.float32)  # off the set height
        p = kinematics.forward_kinematics(q)
        sensors = Sensors(
            joint_angles=q,
            joint_velocities=jnp.zeros((6, 3)),
            foot_positions=p,
            contact=jnp.ones(6),
            load=jnp.full(6, 20.0),  # equal loads: no spring term
            body_velocity=jnp.zeros(3),
            body_height=jnp.float32(0.2),
            time=jnp.float32(0.0),
        )
        qdot = mjx_stance.propulsive_velocities(base, sensors)
        foot_v = jnp.einsum("kij,kj->ki", mjx_stance.leg_jacobian(q), qdot)
        v, w = 0.75, 0.3
        want_xy = jnp.stack([-v + w * p[:, 1], -w * p[:, 0]], axis=-1)
        want_z = base.stance.height_gain * (-p[:, 2] - base.stance.body_height)
        np.testing.assert_allclose(foot_v[:, :2], want_xy, atol=1e-4)
        np.testing.assert_allclose(foot_v[:, 2], want_z, atol=1e-4)


def test_leg_spring_shares_load_without_tilting():
    """Only the non-planar part of the load excess drives the springs (no tilt toward load)."""
    feet = kinematics.forward_kinematics(
        mjx_body.initial_joint_angles(presets.get_preset("tuned_mjx"))
    )
    x, y = feet[:, 0], feet[:, 1]
    on = jnp.ones(6)
    planar = 19.0 + 30.0 * x - 12.0 * y  # a least-norm-like static distribution
    np.testing.assert_allclose(mjx_stance.leg_spring(planar, on, feet), 0.0, atol=1e-3)
    bumped = planar.at[1].add(10.0)  # L2 carries 10 N more than its share
    spring = mjx_stance.leg_spring(bumped, on, feet)
    assert float(spring[1]) > 5.0  # … so it shortens, and the others take the load back
    np.testing.assert_allclose(float(jnp.sum(spring)), 0.0, atol=1e-3)
    # Three legs in contact: statically determined, no spring term; the others search.
    tripod = jnp.array([1.0, 0.0, 1.0, 0.0, 1.0, 0.0])
    spring3 = mjx_stance.leg_spring(bumped * tripod, tripod, feet)
    np.testing.assert_allclose(spring3[tripod > 0.5], 0.0, atol=1e-6)
    mean = float(jnp.sum(bumped * tripod) / 3.0)
    floor = mjx_stance.SEARCH_DEPTH * mjx_stance.LEG_SPRING_STIFFNESS
    np.testing.assert_allclose(spring3[tripod < 0.5], -max(mean, floor), rtol=1e-6)


def test_warp_impl_gives_a_clear_error():
    import importlib.util

    if importlib.util.find_spec("warp") is not None:
        pytest.skip("warp is installed")
    with pytest.raises(RuntimeError, match="warp"):
        mjx_body.load_model("warp", 0.002)


@pytest.fixture(scope="module")
def walking():
    """Closed loop (controller + MJX body) at 0.2 m/s for 6 s: free, and with 120 N extra on L2."""
    from walknet_jax import rollout

    cfg = Config(body="mjx", duration=6.0)
    base = presets.get_preset("seed2013").replace(velocity=jnp.float32(0.2))

    def one(p, force):
        key = jax.random.key(0)
        ctrl, body = rollout.initial_state(p, cfg, key)
        body = mjx_body.press_down(cfg, body, "L2_coxa", force)
        return rollout.simulate(p, cfg, key, carry=(ctrl, body))[1]

    rec = jax.jit(jax.vmap(one))(rollout.batch_params(base, 2), jnp.array([0.0, 120.0]))
    return jax.tree_util.tree_map(np.asarray, rec), cfg


def test_closed_loop_walks_at_the_commanded_speed(walking):
    rec, _ = walking
    assert not rec.fell.any() and not rec.diverged.any()
    half = len(rec.x[0]) // 2
    speed = (rec.x[:, -1] - rec.x[:, half]) / (rec.time[:, -1] - rec.time[:, half])
    np.testing.assert_allclose(speed, 0.2, rtol=0.15)
    onsets = (np.diff(rec.swinging[0], axis=0) > 0.5).sum(axis=0)
    assert np.all(onsets >= 2)  # every leg steps
    assert rec.load[0][rec.swinging[0] < 0.5].mean() > 5.0  # stance legs carry load


def test_closed_loop_load_signal_follows_extra_force(walking):
    rec, _ = walking
    leg = legs.leg_index("L2")
    stance = rec.swinging[:, 100:, leg] < 0.5
    free = rec.load[0, 100:, leg][stance[0]].mean()
    loaded = rec.load[1, 100:, leg][stance[1]].mean()
    assert loaded > free + 0.2 * 120.0
