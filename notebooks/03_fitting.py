# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 03 — Fitting Walknet with optax: a small, honest local demo
#
# **Status.** The project's fitting module (`walknet_jax/fit.py`: rule parameters fitted to
# the fly clip and literature data, DESIGN §7) does not exist yet. This notebook is therefore a
# *local* demonstration written against the public API only: **parameter recovery** of one
# number. We simulate a hexapod at a known velocity, measure its duty factor (the fraction of
# the step a leg spends on the ground), forget the velocity, and fit it back with optax so that
# the simulated duty factor matches the measured one.
#
# Walknet's logic is full of thresholds (PEP crossings, rule windows, ground contact), so its
# outputs are piecewise constant in the parameters. `Config(soft=True)` replaces every
# threshold by a sigmoid of temperature `tau_soft` (DESIGN §7); the loss below uses that smooth
# relaxation. Section 2 checks whether automatic differentiation through the whole closed-loop
# rollout gives a usable gradient — **it does not** over rollouts of many steps (the sensitivity
# of a closed loop with near-discrete switching grows without bound) — so Section 3 optimises
# with a *smoothed* gradient estimate (antithetic Gaussian perturbations, evaluated in one
# vmapped call) fed to `optax.adam`. Set `WALKNET_SMOKE=1` for tiny sizes.

# %%
# %matplotlib inline
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pandas as pd
from IPython.display import display
from matplotlib.figure import Figure

from walknet_jax import notebook_widgets as nw
from walknet_jax import plots, presets, rollout

PRESET = "tuned"
SIZE = nw.sizes()
SOFT = nw.run_config(SIZE).replace(duration=SIZE.fit_duration, soft=True, tau_soft=0.1)
TRANSIENT = SIZE.fit_duration / 3  # s discarded before the duty factor
N0 = round(TRANSIENT / SOFT.ctrl_dt)
V_TRUE, V_START, SIGMA = 0.45, 0.15, 0.05  # m/s
N_PAIRS = 2 if nw.smoke_mode() else 4  # antithetic perturbation pairs per step
BATCH = 2 * N_PAIRS  # velocities per vmapped call (one compiled program for all calls)
base = presets.get_preset(PRESET)
postures = jax.random.uniform(jax.random.key(1), (SIZE.fit_postures, 6))
print(
    f"smoke mode: {nw.smoke_mode()}, {SOFT.duration:.0f} s soft rollouts x {len(postures)} postures"
)

# %% [markdown]
# ## 1. The model output: a soft duty factor
#
# `duty(v)`: mean over the start postures of the soft stance fraction `1 − mean(swinging)` after
# the transient — differentiable in `v` because every gate is a sigmoid. `duty_batch` evaluates
# many velocities in one vmapped, jitted call.


# %%
def duty(velocity, postures):
    """Soft stance fraction at one velocity, averaged over start postures."""

    def one(phase):
        params = base.replace(velocity=velocity, start_phase=phase)
        record = rollout.simulate(params, SOFT, jax.random.key(0))[1]
        return 1.0 - jnp.mean(record.swinging[N0:])

    return jnp.mean(jax.vmap(one)(postures))


duty_batch = jax.jit(jax.vmap(duty, in_axes=(0, None)))


def batch(values):
    """Pad a list of velocities to BATCH entries (float32) so every call reuses one program."""
    v = np.resize(np.asarray(values, np.float32), BATCH)
    return jnp.asarray(v)


t0 = time.perf_counter()
target = float(duty_batch(batch([V_TRUE]), postures)[0])
print(f"'measured' duty factor at the hidden velocity {V_TRUE} m/s: {target:.3f}")
print(f"(compile + run {time.perf_counter() - t0:.1f} s)")

# %% [markdown]
# ## 2. Does autodiff through the rollout give the slope?
#
# Forward-mode autodiff (`jax.jvp`, exact for the simulated program) against a central finite
# difference of the same soft model (step ±0.02 m/s). The duty factor falls with velocity
# (slope around −0.5 per m/s), so a usable derivative is negative and of that size.

# %%
check_v = np.linspace(0.2, 0.6, N_PAIRS)
h = 0.02
values = np.asarray(duty_batch(batch(np.r_[check_v + h, check_v - h]), postures))
finite_diff = (values[:N_PAIRS] - values[N_PAIRS:]) / (2 * h)
jvp = jax.jit(
    jax.vmap(lambda v: jax.jvp(lambda u: duty(u, postures), (v,), (jnp.ones_like(v),))[1])
)
autodiff = np.asarray(jvp(jnp.asarray(check_v, jnp.float32)))
slopes = pd.DataFrame(
    {"velocity": check_v, "finite difference": finite_diff, "autodiff (jvp)": autodiff}
)
display(slopes.round(3))
ratio = np.abs(autodiff / finite_diff)
usable = bool(
    np.all(np.sign(autodiff) == np.sign(finite_diff)) and np.all(np.abs(np.log(ratio)) < 1)
)
print(f"autodiff within a factor e of the finite difference, same sign everywhere: {usable}")

# %% [markdown]
# When we ran this at full size (12 s rollouts, 4 start postures, `tau_soft` 0.1) the autodiff
# slopes were 5·10⁵, 2·10¹⁰, −3 and 4·10⁶ while the finite differences were all negative,
# −0.1…−0.6 (smoke sizes are too short to show it reliably): the relaxation is
# smooth, but its pathwise derivative through ~1000 closed-loop steps explodes. That is why the
# fit below uses a smoothed estimate instead. (Making the pathwise gradient usable — shorter
# horizons, truncated backpropagation, larger `tau_soft` — is the job of `fit.py`.)
#
# ## 3. Fit with optax
#
# Loss `L(v) = (duty(v) − target)²`. Each step draws `N_PAIRS` standard normal `ε` and estimates
# `dL/dv ≈ mean[(L(v + σε) − L(v − σε)) ε] / 2σ` from `2 N_PAIRS` rollouts in one vmapped call
# (the same start postures every time: common random numbers). Adam with a decaying step size;
# the velocity is projected back into the preset's range after each step.

# %%
lo, hi = presets.VELOCITY_RANGE[PRESET]
optimiser = optax.chain(optax.clip(1.0), optax.adam(optax.exponential_decay(0.04, 1, 0.93)))
v = jnp.float32(V_START)
state = optimiser.init(v)
key = jax.random.key(2)
history = []
t0 = time.perf_counter()
for step in range(SIZE.fit_steps):
    key, sub = jax.random.split(key)
    eps = jax.random.normal(sub, (N_PAIRS,))
    d = duty_batch(jnp.concatenate([v + SIGMA * eps, v - SIGMA * eps]), postures)
    loss_plus, loss_minus = (d[:N_PAIRS] - target) ** 2, (d[N_PAIRS:] - target) ** 2
    grad = jnp.mean((loss_plus - loss_minus) * eps) / (2 * SIGMA)
    history.append((step, float(v), float(jnp.mean(0.5 * (loss_plus + loss_minus)))))
    updates, state = optimiser.update(grad, state, v)
    v = jnp.clip(optax.apply_updates(v, updates), lo, hi)
v_fit = float(v)
history = pd.DataFrame(history, columns=["step", "velocity", "loss"])
print(f"{SIZE.fit_steps} steps in {time.perf_counter() - t0:.1f} s")
print(f"start {V_START} m/s -> fitted {v_fit:.3f} m/s (hidden value {V_TRUE} m/s)")

# %% [markdown]
# ## 4. Loss curve and the loss landscape

# %%
grid_v = np.linspace(lo, hi, BATCH)
grid_duty = np.asarray(duty_batch(batch(grid_v), postures))
fig_fit = Figure(figsize=(11.0, 3.6), layout="constrained")
ax_loss, ax_v, ax_land = fig_fit.subplots(1, 3)
ax_loss.semilogy(history["step"], history["loss"], "-o", ms=3)
ax_loss.set(xlabel="optimiser step", ylabel="loss (duty²)", title="loss")
ax_v.plot(history["step"], history["velocity"], "-o", ms=3, label="estimate")
ax_v.axhline(V_TRUE, color="tab:red", ls="--", label="hidden value")
ax_v.set(xlabel="optimiser step", ylabel="velocity (m/s)", title="parameter")
ax_v.legend(fontsize=8)
ax_land.plot(grid_v, grid_duty, "-o", ms=3, label="soft duty(v)")
ax_land.axhline(target, color="tab:red", ls="--", label="target")
ax_land.axvline(v_fit, color="k", ls=":", label="fitted v")
ax_land.set(xlabel="velocity (m/s)", ylabel="duty factor (–)", title="model output")
ax_land.legend(fontsize=8)
nw.save(fig_fit, "03_fit_loss")
display(fig_fit)

# %% [markdown]
# ## 5. Before and after, on the hard controller
#
# The fitted velocity is a parameter of the *hard* controller too: footfall diagrams of the
# start guess, the fit and the hidden truth (`Config(soft=False)`, same start posture).

# %%
hard = nw.run_config(SIZE)
fig_ff = Figure(figsize=(10.0, 8.0), layout="constrained")
axes = fig_ff.subplots(3, 1)
for ax, (name, vel) in zip(axes, (("start", V_START), ("fitted", v_fit), ("hidden", V_TRUE))):
    params = nw.make_params(PRESET, vel)
    record = nw.run(params, hard)
    s = nw.summarize(record, hard, params, SIZE.transient)
    title = f"{name}: v = {vel:.3f} m/s, duty {s['duty']:.2f}, period {s['period_s']:.2f} s"
    plots.footfall_diagram(record.swinging, hard.ctrl_dt, ax=ax, title=title)
nw.save(fig_ff, "03_fit_footfalls")
display(fig_ff)
