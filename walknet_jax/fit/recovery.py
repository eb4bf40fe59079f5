"""Parameter recovery of rule parameters (DESIGN §7): trajectory data, short windows.

Gait statistics (period, phases, durations) are piecewise constant and chaotic in the rule
parameters: ±2 % of a rule gain switches the relaxed gait to another phase pattern and moves
the statistics loss by 10¹–10³ (``results/fit/rule_scan/scan.txt``). The recovery problem here
observes the same simulation more richly and over horizons where it stays smooth:

- **data**: the foot x (body frame, m) and the soft swing indicator (0..1) of all six legs, every
  control step, over ``n_shots`` short windows (``window`` = 0.6 s) — a multiple-shooting
  design. Each window starts from its own known initial condition: every leg on the ground at a
  random position along its stance (``sweep.start_phases``, 0 = AEP … 1 = PEP) and a random
  time since its last touchdown in [0, ``timer_max``) (0.4 s, so that rule 2's window, 0.25–0.30
  s after a touchdown in ``tuned``, falls inside the 0.6 s window). The data are simulated with
  the relaxed controller (``relax.relaxed_step``, kinematic body) at the true parameters.
- **loss**: mean squared difference to the data, foot x in units of ``x_scale`` (1 cm), swing
  indicator in units of ``s_scale`` (0.1).
- **free rule parameters** (one per rule, seed Sect. 3.2): rule-1 gain (the posterior leg's swing
  delays the anterior leg's lift-off), the start of rule 2's window after the sender's
  touchdown (s), rule-3 gain (the sender's stance position triggers the receiver's lift-off).

The relaxation temperature matters (``results/fit/rule_scan/trajectory_scan.txt``): at
``tau_soft`` = 0.3 and 0.6 a 1-D scan of this loss around the truth has steps of order 1–10
within ±1 % (rule-1 gain −1 % at τ 0.3: 0 → 0.98; rule-2 window start −1 % at τ 0.6: 0 → 11.1)
— a swing starts or does not (the swing/stance units are bistable and rules 2 and 3 act as
short pulses) — and Adam with autodiff gradients stalls on them; at ``tau_soft`` = 1.0 the
loss rises monotonically from 0 on both sides of the truth for all six rule parameters
scanned (at the scan's offsets within ±20 %; steep, 0.9 → 7.7, for the rule-2 window start
between +2 and +5 %), and Adam finds the truth from about half of the random starts. At τ = 1.0 the relaxed controller still walks like the hard one in
period, swing, duty and speed (0.5 m/s: 0.92 s / 0.24 s / 0.74 / 0.467 m/s vs hard 0.94 s /
0.25 s / 0.74 / 0.464 m/s; the swing indicator is between 0.1 and 0.9 in 3 % of the steps),
but its ipsilateral phases differ (L2 0.68 vs 0.44): the recovered parameters are those of the
relaxed model that made the data, which is what a recovery test checks.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import controller, kinematics, presets, sweep
from walknet_jax.fit import optimize, relax
from walknet_jax.fit.optimize import ParamSpec, apply_specs
from walknet_jax.fit.targets import Problem
from walknet_jax.types import Config, Params


@dataclasses.dataclass(frozen=True)
class Shots:
    """The recorded windows (static).

    Attributes:
        tau_soft: relaxation temperature of the controller (``Config.tau_soft``).
        window: length of each window, s.
        n_shots: number of windows K, each from its own initial condition.
        timer_max: initial time since each leg's last touchdown ~ U(0, timer_max), s.
        seed: seed of the initial conditions.
        x_scale: foot-x error unit of the loss, m.
        s_scale: swing-indicator error unit of the loss.
    """

    tau_soft: float = 1.0
    window: float = 0.6
    n_shots: int = 16
    timer_max: float = 0.4
    seed: int = 0
    x_scale: float = 0.01
    s_scale: float = 0.1

    @property
    def cfg(self) -> Config:
        return Config(soft=True, tau_soft=self.tau_soft)

    def initial_conditions(self) -> tuple[jax.Array, jax.Array]:
        """(K, 6) start postures (0 = AEP … 1 = PEP) and (K, 6) times since touchdown, s."""
        phases = sweep.start_phases(self.seed, np.arange(self.n_shots))
        key = jax.random.fold_in(jax.random.key(self.seed), 1_000_003)
        return phases, self.timer_max * jax.random.uniform(key, (self.n_shots, 6))


def trajectories(params: Params, shots: Shots) -> tuple[jax.Array, jax.Array]:
    """The relaxed windows of one parameter set (pure JAX, differentiable in ``params``).

    Args:
        params: one hexapod's parameters (``start_phase`` is replaced per window).
        shots: windows and initial conditions.

    Returns:
        foot x (K, T, 6), m, body frame; soft swing indicator (K, T, 6); T = window / ctrl_dt.
    """
    cfg = shots.cfg
    n_steps = round(shots.window / cfg.ctrl_dt)

    def one(phase, timer):
        p = params.replace(start_phase=phase)
        carry = relax.init_carry(p, cfg)
        steps = timer / cfg.ctrl_dt  # the relaxed timer counts control steps (clock.py)
        carry = carry.replace(timer=steps, ctrl=carry.ctrl.replace(time_in_state=steps))
        prepared = controller.prepare(p, cfg)  # loop-invariant: once, outside the scan

        def step(c, _):
            c = relax.relaxed_step(p, cfg, c, prepared)
            foot_x = kinematics.forward_kinematics(c.body.joint_angles)[:, 0]
            return c, (foot_x, c.ctrl.swinging)

        return jax.lax.scan(step, carry, None, length=n_steps)[1]

    return jax.vmap(one)(*shots.initial_conditions())


def trajectory_loss(obs, data, shots: Shots) -> jax.Array:
    """Mean squared scaled difference of (foot x, swing) ``obs`` to ``data`` (scalar)."""
    (fx, sw), (dx, ds) = obs, data
    err_x = jnp.mean(((fx - dx) / shots.x_scale) ** 2)
    return err_x + jnp.mean(((sw - ds) / shots.s_scale) ** 2)


def summary(obs) -> dict:
    """Scalars of a set of windows (``fit.json``'s target / fitted soft statistics).

    Returns:
        swing_fraction: mean swing indicator; lift_offs: soft lift-off count (sum of the
        indicator's rises) per window; foot_x_mean_m: mean foot x, m.
    """
    fx, sw = obs
    rises = jnp.sum(jax.nn.relu(jnp.diff(sw, axis=1)), axis=(1, 2))
    return {
        "swing_fraction": jnp.mean(sw),
        "lift_offs": jnp.mean(rises),
        "foot_x_mean_m": jnp.mean(fx),
    }


#: Free rule parameters (one per rule) and their bounds.
RECOVERY_SPECS = (
    ParamSpec("rule1_gain", "rules.gain", 0.5, 1.5, "1 (× rule-1 shifts)", "set", 0),
    ParamSpec("r2_start", "rules.r2_start", 0.15, 0.35, "s (rule-2 window after touchdown)"),
    ParamSpec("rule3_gain", "rules.gain", 0.5, 1.5, "1 (× rule-3 shifts)", "set", 2),
)
#: True values the data are simulated with (tuned: 1.0, 0.25 s, 1.0).
RECOVERY_TRUTH = (0.85, 0.28, 0.9)
#: Commanded velocity of the recorded windows, m/s.
RECOVERY_VELOCITY = 0.5
#: Adam with autodiff gradients through the 0.6 s windows (``optimize.fit``).
RECOVERY_FIT = optimize.FitConfig(steps=120, lr=0.1, lr_final=0.01, grad="ad", patience=30)


def recovery_problem(shots: Shots = Shots(), truth=RECOVERY_TRUTH) -> Problem:
    """The ``synthetic`` target of ``walknet fit``: rule parameters from simulated trajectories.

    Args:
        shots: windows, initial conditions and loss scales.
        truth: (3,) true values of ``RECOVERY_SPECS``.

    Returns:
        Problem with ``truth``; ``targets`` are :func:`summary` of the data; no hard stage.
    """
    base = presets.get_preset("tuned", RECOVERY_VELOCITY)
    observe = lambda th: trajectories(apply_specs(base, RECOVERY_SPECS, th), shots)
    data = jax.jit(observe)(jnp.asarray(truth, jnp.float32))
    targets = {k: float(v) for k, v in summary(data).items()}
    return Problem(
        name="synthetic",
        base=base,
        specs=RECOVERY_SPECS,
        loss=lambda th: trajectory_loss(observe(th), data, shots),
        stats=lambda th: summary(observe(th)),
        targets=targets,
        truth=tuple(float(t) for t in truth),
        settings=RECOVERY_FIT,
    )
