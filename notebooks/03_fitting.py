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
# # 03 — Fitting Walknet's parameters to data, live
#
# Which parameter values make Walknet walk like a given animal? Fitting answers that with
# gradient-based optimisation (optax), using the project's fitting modules (DESIGN §7;
# `walknet fit` on the command line does the same at larger sizes):
#
# * `relax` — the controller's thresholds (PEP crossings, rule windows, ground contact) are
#   hard steps, so its outputs are piecewise constant in the parameters. `Config(soft=True)`
#   replaces every step by a sigmoid of temperature `tau_soft`; `relax.simulate_window` runs a
#   warm-up (cut from the gradient) and then a *truncated window* the loss looks at.
# * `fit.soft_gait` — differentiable gait statistics of that window (period, swing, duty, phases).
# * `fit.targets` — fit problems: free parameters with bounds (`fit.ParamSpec`), targets, loss.
# * `fit.fit` — Adam with gradient clipping on bounded parameters, several random starts at
#   once (vmapped), early stopping. Its default gradient is a **smoothed (evolution-strategies)
#   estimate**: automatic derivatives through a closed loop of switching units explode beyond
#   about a second of simulated time (`tests/fit/test_fit.py` compares them with finite
#   differences), so `grad="ad"` is only exact on short windows.
#
# Two fits, each short enough to watch:
#
# 1. **parameter recovery** — simulate a hexapod with known velocity, swing speed and PEP
#    shift, then recover those three numbers from its gait statistics alone;
# 2. **the fly** — fit velocity, swing speed and coordination parameters to the step pattern of
#    a real walking *Drosophila* (the NeuroMechFly "Spotlight" clip, `walknet_jax/data/`).
#
# Every fitted value is then checked on the *hard* controller (`gait.summarize`), which is
# what the relaxed model approximates. Set `WALKNET_SMOKE=1` for tiny sizes.

# %%
# %matplotlib inline
import time

import numpy as np
import pandas as pd
from IPython.display import display
from matplotlib.figure import Figure

from walknet_jax import fit
from walknet_jax.analysis import notebook_widgets as nw
from walknet_jax.fit import fly
from walknet_jax.fit import targets as fit_targets

SIZE = nw.sizes()
WINDOW = fit_targets.Window(tau_soft=0.1, warmup=SIZE.fit_warmup, window=SIZE.fit_window)
SETTINGS = fit.FitConfig(steps=SIZE.fit_steps, grad="es", es_pairs=2 if nw.smoke_mode() else 4)
CHECK = {"duration": SIZE.duration, "transient": SIZE.transient}  # hard-controller check
print(
    f"smoke mode: {nw.smoke_mode()}, window {WINDOW.warmup:.1f} s warm-up + "
    f"{WINDOW.window:.1f} s, {SETTINGS.steps} steps x {SIZE.fit_starts} starts"
)

# %% [markdown]
# ## 1. Parameter recovery
#
# The target statistics are simulated at known values (`truth`) on the same relaxed window;
# the fit starts from random points inside the bounds.

# %%
t0 = time.perf_counter()
recovery = fit_targets.synthetic_stats(WINDOW)
starts = fit.random_starts(recovery.specs, SIZE.fit_starts, seed=0)
result = fit.fit(recovery.loss, recovery.specs, starts, SETTINGS)
print(f"fit: {result.steps_run} steps in {time.perf_counter() - t0:.1f} s (compile included)")
table = pd.DataFrame(
    {
        "parameter": [s.name for s in recovery.specs],
        "unit": [s.unit for s in recovery.specs],
        "bounds": [f"{s.lo:g} .. {s.hi:g}" for s in recovery.specs],
        "truth": recovery.truth,
        "start (best run)": starts[result.best_start],
        "fitted": result.theta,
    }
)
display(table.round(4))

# %% [markdown]
# In the full-size run (4 starts × 60 steps, 35 s) the velocity came back to within 0.1 %
# (0.620 m/s), the swing gain and PEP shift less well (1.27 vs 1.15, 0.030 vs 0.020 m): the
# loss sees only swing, stance, period and speed, and the PEP shift is not identifiable from
# them even with 8 starts (`results/fit/README.md`). Rule parameters are recovered from richer
# data: `walknet fit --target synthetic` fits the rule-1 gain, rule-2 window start and rule-3
# gain to foot-x and swing trajectories of short windows (`fit/recovery.py`).
#
# The loss of every start (lowest so far), and its wall time:

# %%
fig_loss = Figure(figsize=(10.0, 3.6), layout="constrained")
ax_step, ax_wall = fig_loss.subplots(1, 2)
best_so_far = np.fmin.accumulate(np.where(np.isfinite(result.history), result.history, np.inf))
for k in range(best_so_far.shape[1]):
    ax_step.semilogy(best_so_far[:, k], label=f"start {k}")
ax_step.set(xlabel="optimiser step", ylabel="loss (–)", title="parameter recovery: loss")
ax_step.legend(fontsize=8)
ax_wall.semilogy(result.history_wall_s, best_so_far[:, result.best_start], "-o", ms=3)
ax_wall.set(xlabel="wall time (s)", ylabel="loss (–)", title=f"best start ({result.best_start})")
nw.save(fig_loss, "03_fit_loss")
display(fig_loss)

# %% [markdown]
# ## 2. Before and after, on the hard controller
#
# Footfall diagrams (black = swing) of the preset the parameters started from, the fitted
# values and the hidden truth, each simulated with the hard controller.

# %%
runs, rows = [], []
for name, theta in (("preset", recovery.init), ("fitted", result.theta), ("truth", recovery.truth)):
    stats, records = fit_targets.hard_stats(recovery, theta, **CHECK)
    s = stats[0]
    rows.append({"run": name} | {k: s[k] for k in ("period_s", "swing_s", "duty", "speed_mps")})
    title = f"{name}: " + ", ".join(f"{p.name} {v:.3g}" for p, v in zip(recovery.specs, theta))
    runs.append((records[0], 0.01, title))
display(pd.DataFrame(rows).round(3))
fig_ff = nw.footfall_stack(runs, t_span=6.0)
nw.save(fig_ff, "03_fit_footfalls")
display(fig_ff)

# %% [markdown]
# ## 3. The fly
#
# The clip's swing/stance record is extracted from the tracked tarsus tips (`fly.clip_record`);
# its durations are converted to model time (`fly.TIME_SCALE`). Six free parameters: velocity,
# swing speed, the midpoints of the ipsilateral and contralateral rule-3 thresholds, and the
# gains of rules 1 and 3. A short fit here; `results/fit/README.md` has a longer one (8 starts ×
# 120 steps) and says honestly how far it gets (phases of the right legs stay off by 0.1–0.15).

# %%
t0 = time.perf_counter()
fly_fit = fit_targets.fly_problem(WINDOW)
fly_starts = fit.random_starts(fly_fit.specs, SIZE.fit_starts, seed=1)
fly_result = fit.fit(fly_fit.loss, fly_fit.specs, fly_starts, SETTINGS)
print(f"fly fit: {fly_result.steps_run} steps in {time.perf_counter() - t0:.1f} s")
before, before_rec = fit_targets.hard_stats(fly_fit, fly_fit.init, **CHECK)
after, after_rec = fit_targets.hard_stats(fly_fit, fly_result.theta, **CHECK)
keys = list(fly_fit.targets)
display(
    pd.DataFrame(
        {
            "clip (model time)": [fly_fit.targets[k] for k in keys],
            "before (tuned)": [before[0][k] for k in keys],
            "fitted (hard)": [after[0][k] for k in keys],
        },
        index=keys,
    ).round(3)
)
clip_sw, clip_dt = fly.clip_record()
fig_fly = nw.footfall_stack(
    [
        (clip_sw, clip_dt / fly.TIME_SCALE, "the fly (clip, in model time: fly time x 8)"),
        (before_rec[0], 0.01, "Walknet before the fit (model time)"),
        (after_rec[0], 0.01, "Walknet after the fit (model time)"),
    ],
    t_span=6.0,
)
nw.save(fig_fly, "03_fly_footfalls")
display(fig_fly)
