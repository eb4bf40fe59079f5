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
# # 01 — The gait continuum: one controller, every gait
#
# A stick insect does not switch between a small set of gaits. As it walks faster its step
# pattern changes *continuously*: slow animals walk a **wave gait** (five or six legs on the
# ground, legs lifted one after the other from back to front), at medium speed a **tetrapod**
# (four legs down), and fast animals a **tripod** (front and hind leg of one side together with
# the middle leg of the other side). Walknet has no gait table and no central oscillator: each
# leg decides for itself when to lift off (at its posterior extreme position, PEP), and the
# coordination rules between neighbouring legs shift those PEPs (Schilling et al. 2013,
# Sects. 1 and 3.2). The gaits *emerge* from the commanded velocity alone.
#
# This notebook shows that continuum on the kinematic body:
#
# 1. one **vmapped sweep** — hundreds of velocities simulated in one compiled call;
# 2. the two classic read-outs: the **continuum map** (period, duty factor, legs down … vs
#    velocity) and **delay 3-1 vs period** (seed Fig. 6, after Graham 1972);
# 3. a **velocity slider**: pick a velocity, see that run's footfall diagram (seed Fig. 2) and
#    where it sits among all the others.
#
# Set `WALKNET_SMOKE=1` to run everything at tiny sizes (that is what CI does).

# %%
# %matplotlib inline
import time

import ipywidgets as widgets
import numpy as np
from IPython.display import display

from walknet_jax import presets
from walknet_jax.analysis import notebook_widgets as nw
from walknet_jax.analysis import plots

PRESET = "tuned"  # the default preset; try "seed2013" or "hector2021"
SIZE = nw.sizes()
CFG = nw.run_config(SIZE)
print(f"smoke mode: {nw.smoke_mode()}, {CFG.duration:.0f} s per run, figures in {nw.output_dir()}")

# %% [markdown]
# ## 1. Many velocities in one call
#
# `sweep.grid` turns one `Params` into a batch (one entry per velocity, each with its own random
# start posture); `sweep.run_batched` runs the whole batch as **one** `jax.vmap`ped, jitted
# rollout. The first 10 s of every run (the transient from the random start) are discarded
# before the gait statistics (smoke mode: 1 s).

# %%
lo, hi = presets.VELOCITY_RANGE[PRESET]
velocities = np.linspace(lo, hi, SIZE.n_velocities)
t0 = time.perf_counter()
continuum = nw.velocity_sweep(PRESET, velocities, CFG, SIZE.transient)
elapsed = time.perf_counter() - t0
print(
    f"{len(velocities)} velocities x {CFG.duration:.0f} s in one call: {elapsed:.1f} s "
    f"(compile included), {len(velocities) * CFG.n_steps / elapsed:,.0f} control steps/s"
)
columns = ["velocity", "period_s", "swing_s", "duty", nw.DELAY, "tcs", "gait_class"]
display(continuum[columns].round(3))

# %% [markdown]
# ## 2. The continuum map
#
# Swing duration stays nearly constant (0.2–0.27 s) while the stance gets shorter: the period
# falls with velocity and the duty factor (fraction of the step spent on the ground) drops from
# ~0.97 (wave) to ~0.63 (tripod). TCS, the tripod coordination strength (Wosnitza et al. 2013;
# 1 = ideal tripod), climbs from 0 to about 0.7 once the two tripods swing as blocks. (Numbers:
# the full-size run of the `tuned` preset; every velocity is one run from its own random start
# posture, so single runs stick out where two gaits compete.)

# %%
fig_map = plots.continuum_map(
    continuum["velocity"], continuum, title=f"Gait continuum ({PRESET}, kinematic body)"
)
nw.save(fig_map, "01_continuum_map")
display(fig_map)

# %% [markdown]
# ## 3. Delay 3-1 vs period
#
# The delay 3-1 is the time from a hind leg's lift-off to the next lift-off of the front leg of
# the same side (here measured along the chain hind → middle → front, `delay31_chain_s`, which
# does not flip between ~0 and ~one period when a tripod jitters). In insects it stays roughly constant while the period changes, so the ratio
# delay/period — and with it the gait — is set by the period (seed Fig. 6): near the diagonal
# (delay = period) lies the tripod, at 2/3 of it the tetrapod, at 1/3 the wave.

# %%
fig_delay = plots.delay31_vs_period(
    continuum["period_s"], continuum[nw.DELAY], color=continuum["velocity"]
)
nw.save(fig_delay, "01_delay31_vs_period")
display(fig_delay)

# %% [markdown]
# ## 4. The velocity slider
#
# Move the slider (it runs when you let go): the callback `nw.gait_view` simulates one hexapod
# at that velocity — the rollout is compiled once, so each new velocity takes a fraction of a
# second — and draws its footfall diagram (black = swing) next to the delay 3-1 vs period plane,
# with this run as a red star among the sweep above.
#
# Things to look for: at the slowest velocities the legs lift one at a time, back to front
# (L3 → L2 → L1); at the fastest, L1, R2, L3 swing together, alternating with R1, L2, R3.

# %%
slider = widgets.FloatSlider(
    value=0.3, min=lo, max=hi, step=0.01, description="v (m/s)", continuous_update=False
)
slider_view = widgets.interact(
    lambda velocity: nw.gait_view(velocity, PRESET, CFG, SIZE.transient, continuum),
    velocity=slider,
)

# %% [markdown]
# The same callback at three fixed velocities (saved for the README and for CI):

# %%
for name, v in (("slow", lo), ("medium", 0.5 * (lo + hi)), ("fast", hi)):
    fig = nw.gait_view(v, PRESET, CFG, SIZE.transient, continuum)
    nw.save(fig, f"01_gait_view_{name}")
display(fig)
