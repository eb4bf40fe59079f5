"""Hector's leg network in ``hector2021`` (primitives.py): latencies re-derived by hand.

The public Hector Walknet's units have no memory: each step a unit's activation is its bias
plus the weighted outputs of the last step plus this step's sensors, clipped to [0, 1]
(reference notes §1.3). Driven open-loop (rules silenced, so L1's PEP stays put; L1's foot
passes its PEP at step K and stays behind it for three steps, as it does while the stance
primitive still runs; ground contact on throughout unless a test lifts it), the weights give,
step by step (sw swing, st stance, sF/sB swing_to_front/back, tB/tF stance_to_back/front, S the
swing starter; every other value of the last step is 0 or 1 as written):

* K: sw = 0.6·0 − 0.75·1 + 0.25 + 6.75 = 6.25 → 1; st = 0.25 + 0.25 + 0.8·1 + 2.25 − 6.75 → 0:
  the leg swings in the step its foot passes the PEP.
* K+1: sF = 0.45·1 = 0.45, sB = 0.45 − 0.15 = 0.30, tB = 0.6 + 0.45·0 = 0.60, S = 1 (its
  input sw = 1 > 0.25 for the first step).
* K+2: sF = 0.6·0.45 + 0.45 − 0.6·0.30 = 0.54 ≥ 0.5 (Swing-net starts), sB = 0.18 + 0.45 −
  0.27 − 0.15 = 0.21, tB = 0.36 (Stance-net stops).
* S is on in steps K+1 … K+20 and reaches swing / stance one step later (±6.75), so with ground
  contact all along the stance unit wins only at K+22 (st = 0.25·0 − 0.75 + 0.25 + 2.25 = 1.75
  → 1 ties sw = 0.6 + 0.25 + 0.8 → 1, and a tie is not swinging): the swing covers 22 steps.
* After a touchdown at J: tB = 0.45 at J+1 and 0.6·0.45 + 0.45 − 0.6·0.30 = 0.54 at J+2, while
  sF, fed by the swing unit decaying from 1 (0.9, 0.84, 0.804 …), stays above 0.5 for 11 steps,
  J … J+10 (0.598 at J+10, 0.493 at J+11): Swing-net and Stance-net both run at J+2 … J+10.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import controller, presets
from walknet_jax import types as T
from walknet_jax.controller import motivation, pep, primitives, rules, specialize
from walknet_jax.types import Config, Sensors

CFG = Config()
K = 10  # the step at which L1's foot passes its PEP


@pytest.fixture(scope="module")
def hector():
    p = presets.get_preset("hector2021", 0.2)
    return p.replace(rules=p.rules.replace(gain=jnp.zeros(T.N_RULES)))  # PEPs stay put


def _run(params, contact_of, n_steps=60, behind_steps=3):
    """Open loop: L1 at its PEP − 1 mm in steps K … K+behind_steps−1, else 5 cm ahead of it."""
    sw = params.swing
    step = jax.jit(lambda s, sen: controller.walknet_step(params, CFG, s, sen))
    state = controller.init_controller(params, CFG)
    q = jnp.zeros((6, 3))
    out = []
    for i in range(n_steps):
        behind = K <= i < K + behind_steps
        x = sw.aep_x_fw.at[0].set(sw.pep_x_fw[0] + (-0.001 if behind else 0.05))
        feet = jnp.stack([x, sw.foot_y, jnp.full(6, -0.2)], axis=-1)
        contact = jnp.ones(6).at[0].set(contact_of(i))
        sensors = Sensors(q, q, feet, contact, jnp.full(6, 20.0), jnp.zeros(3), 0.2, 0.0)
        state, _ = step(state, sensors)
        leg_o = np.asarray(motivation.leg_outputs(state.activation))[:, 0]
        gates = primitives.movement_gates(
            motivation.leg_outputs(state.activation), params.motivation.primitive_gating, CFG
        )
        out.append((float(state.swinging[0]), leg_o, float(gates[0][0]), float(gates[1][0])))
    swinging = np.array([o[0] for o in out])
    units = np.array([o[1] for o in out])  # (steps, 10 kinds) of L1
    return swinging, units, np.array([o[2] for o in out]), np.array([o[3] for o in out])


def _steps(mask):
    return np.nonzero(mask)[0]


def test_swing_in_the_step_the_foot_passes_the_pep(hector):
    swinging, units, _, _ = _run(hector, lambda i: 1.0)
    assert swinging[K - 1] == 0.0 and swinging[K] == 1.0
    assert units[K, T.SWING] == 1.0 and units[K, T.STANCE] == 0.0


def test_primitives_follow_two_steps_later(hector):
    _, u, run_swing, run_stance = _run(hector, lambda i: 1.0)
    np.testing.assert_allclose(u[K + 1, [T.SWING_TO_FRONT, T.SWING_TO_BACK]], [0.45, 0.30], 1e-6)
    np.testing.assert_allclose(u[K + 2, [T.SWING_TO_FRONT, T.SWING_TO_BACK]], [0.54, 0.21], 1e-6)
    np.testing.assert_allclose(u[K + 1 : K + 3, T.STANCE_TO_BACK], [0.60, 0.36], atol=1e-6)
    assert _steps(run_swing)[0] == K + 2  # Swing-net from the third swing step
    assert run_stance[K + 1] == 1.0 and run_stance[K + 2] == 0.0  # Stance-net until the second


def test_starter_holds_the_swing_22_steps_against_ground_contact(hector):
    swinging, u, _, _ = _run(hector, lambda i: 1.0)
    np.testing.assert_array_equal(_steps(u[:, T.SWING_STARTER] > 0.5), np.arange(K + 1, K + 21))
    np.testing.assert_array_equal(_steps(swinging[: K + 40]), np.arange(K, K + 22))


def test_touchdown_after_the_starter_ends_the_swing_at_once(hector):
    """Foot in the air from K+3, down again at K+30: stance in that very step."""
    swinging, _, _, _ = _run(hector, lambda i: 0.0 if K + 3 <= i < K + 30 else 1.0)
    np.testing.assert_array_equal(_steps(swinging[: K + 40]), np.arange(K, K + 30))
    early, _, _, _ = _run(hector, lambda i: 0.0 if K + 3 <= i < K + 10 else 1.0)
    np.testing.assert_array_equal(_steps(early[: K + 40]), np.arange(K, K + 22))  # starter


def test_swing_and_stance_movements_overlap_after_touchdown(hector):
    """Touchdown at J = K+30: Stance-net from J+2 (stance_to_back 0.54), Swing-net until J+10."""
    j = K + 30
    _, u, run_swing, run_stance = _run(hector, lambda i: 0.0 if K + 3 <= i < j else 1.0)
    np.testing.assert_allclose(u[j + 1 : j + 3, T.STANCE_TO_BACK], [0.45, 0.54], atol=1e-6)
    np.testing.assert_allclose(u[j + 10 : j + 12, T.SWING_TO_FRONT], [0.598, 0.493], atol=2e-3)
    np.testing.assert_array_equal(_steps(run_swing), np.arange(K + 2, j + 11))
    np.testing.assert_array_equal(_steps(run_stance[K:]) + K, np.r_[K, K + 1, j + 2 : 60])
    assert np.sum((run_swing > 0) & (run_stance > 0)) == 9  # both run in J+2 … J+10


def test_low_pass_units_lift_off_one_step_later(tuned_params):
    """The seed network (rate dt/τ = 0.5, bias −0.5, sensor gain 2): at K the swing unit goes
    from −3 to −3 + 0.5·(1 + 3) = −1 and the stance unit from 1 to 0 (a tie at 0: not swinging);
    at K+1 swing −1 + 0.5·(2 + 1) = 0.5 > stance −1: the swing starts one step after the PEP."""
    p = tuned_params.replace(rules=tuned_params.rules.replace(gain=jnp.zeros(T.N_RULES)))
    swinging, _, _, _ = _run(p, lambda i: 1.0, n_steps=K + 6, behind_steps=6)
    assert _steps(swinging)[0] == K + 1


def test_instantaneous_units_are_low_pass_with_rate_one():
    w, bias, tau = (jnp.asarray(x, jnp.float32) for x in primitives.hector_network())
    a = jnp.asarray(motivation.initial_activation(), jnp.float32)
    x = jnp.linspace(-1.0, 2.0, T.N_UNITS)
    inst = motivation.update(a, w, bias, tau, x, 0.01, dynamics=1.0)
    drive = bias + w @ motivation.outputs(a) + x
    np.testing.assert_allclose(inst, drive, rtol=1e-6, atol=1e-7)  # no memory: the drive
    fast = motivation.update(a, w, bias, jnp.full_like(tau, 0.01), x, 0.01)  # τ = dt
    np.testing.assert_array_equal(fast, inst)
    low = motivation.update(a, w, bias, tau, x, 0.01)
    half = motivation.update(a, w, bias, tau, x, 0.01, dynamics=0.5)
    r = 0.5 + 0.5 * np.minimum(0.01 / np.asarray(tau), 1.0)
    np.testing.assert_allclose(half, a + r * (drive - a), rtol=1e-5, atol=1e-6)
    assert not np.allclose(low, inst)


def test_rule3_slow_branch_and_no_lower_pep_clip():
    r = presets.get_preset("hector2021").rules
    length = jnp.full(6, 0.16)
    for v, factor in ((0.005, 0.079 + 4 * 0.005), (0.01, 0.119), (0.02, 0.276), (0.1, 0.436)):
        ipsi, _ = rules.rule3_thresholds(jnp.float32(v), length, r)
        assert float(ipsi[0]) == pytest.approx(0.16 * factor, rel=1e-5)
    assert float(rules.rule3_thresholds(jnp.float32(0.02), length, r)[0][0]) == pytest.approx(
        0.044, abs=2e-4
    )  # reference notes: T = 0.276 × 0.16 m at v = 0.02
    sw = presets.get_preset("hector2021").swing
    far_back = pep.pep_threshold(sw.pep_x_fw, sw.aep_x_fw, jnp.full(6, -0.5), 1.0, r)
    np.testing.assert_allclose(far_back, sw.pep_x_fw - 0.5, atol=1e-6)


def test_only_hector2021_carries_the_primitive_units():
    for name in presets.PRESETS:
        p = presets.get_preset(name)
        cfg = specialize.specialize(p, CFG)
        n = T.n_units(cfg)
        assert n == (T.N_UNITS if name == "hector2021" else T.N_BASE_UNITS), name
        assert controller.init_controller(p, cfg).activation.shape == (n,)
    with pytest.raises(ValueError, match="primitive_units=False"):
        specialize.check(presets.get_preset("hector2021"), CFG.replace(primitive_units=False))
