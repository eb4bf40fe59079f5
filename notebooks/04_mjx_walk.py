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
# # 04 — A hexapod walking in MuJoCo MJX physics
#
# The same Walknet controller as in notebooks 01–03, now driving a physical robot: a
# Hector-scale hexapod (a stick insect ×20: 0.26 m femur, 0.30 m tibia, 6.4 kg body) simulated by
# MuJoCo MJX (`walknet_jax/models/hexapod.xml`; `Config(body="mjx")`). Its legs are position
# servos that integrate the controller's joint-velocity commands; the feet sense the analog
# ground load that rule 5 uses; height control makes each stance leg a soft spring.
#
# What you see:
#
# 1. a check that the MJX body imports and walks (if it does not, the notebook says so and
#    falls back to the kinematic body);
# 2. the walk as a 3-D stick-figure animation drawn from the recorded joint angles (MuJoCo's own
#    renderer is used instead when an OpenGL backend is available, e.g. `MUJOCO_GL=egl`);
# 3. a time slider to scrub through the walk;
# 4. an amputation example: the same robot with one leg removed — just a different
#    `Params.leg_mask`, the compiled program is the same.
#
# MJX on a CPU compiles for a while (tens of seconds) and runs slower than the kinematic body;
# `WALKNET_SMOKE=1` keeps the walk to 1.5 s.

# %%
# %matplotlib inline
import ipywidgets as widgets
from IPython.display import HTML, display
from matplotlib.figure import Figure

from walknet_jax import hexapod_view as hv
from walknet_jax import notebook_widgets as nw
from walknet_jax import plots
from walknet_jax.legs import parse_mask

PRESET = "tuned"
VELOCITY = 0.3  # m/s
SIZE = nw.sizes()
print(f"smoke mode: {nw.smoke_mode()}, figures in {nw.output_dir()}")

# %% [markdown]
# ## 1. Does the MJX body walk?

# %%
BODY, reason = "mjx", ""
try:
    CFG = nw.run_config(SIZE, body="mjx")
    walk = hv.trajectory(nw.make_params(PRESET, VELOCITY), CFG)
    ok, reason = hv.walk_check(walk, VELOCITY)
except Exception as err:  # noqa: BLE001 - any failure of the MJX body means: fall back
    ok, reason = False, f"the MJX body failed: {type(err).__name__}: {err}"
if not ok:
    BODY = "kinematic"
    print(f"MJX body not usable here ({reason}) -> using the kinematic body instead.")
    CFG = nw.run_config(SIZE, body="kinematic").replace(duration=SIZE.mjx_duration)
    walk = hv.trajectory(nw.make_params(PRESET, VELOCITY), CFG)
    ok, reason = hv.walk_check(walk, VELOCITY)
print(f"{BODY} body, v = {VELOCITY} m/s: {reason}")

# %% [markdown]
# ## 2. The walk
#
# Stance legs are black, swinging legs red, the body outline (through the six coxae) blue. The
# stick figure is the forward kinematics of the recorded joint angles, placed at the recorded
# body position and orientation — exactly the chain the physics model simulates.

# %%
frames = (
    hv.mujoco_frames(walk["qpos"][:: max(1, len(walk["qpos"]) // 4)]) if BODY == "mjx" else None
)
if frames:
    fig_r = Figure(figsize=(3.2 * len(frames), 2.6), layout="constrained")
    for j, img in enumerate(frames):
        ax = fig_r.add_subplot(1, len(frames), j + 1)
        ax.imshow(img)
        ax.set_axis_off()
    nw.save(fig_r, "04_mujoco_frames")
    display(fig_r)
else:
    print("No OpenGL backend for MuJoCo's renderer here: showing matplotlib stick figures.")

strip = hv.filmstrip(walk, 4, title=f"{BODY} body, v = {VELOCITY} m/s")
nw.save(strip, "04_walk_filmstrip")
display(strip)

# %%
anim = hv.animation(walk, SIZE.n_frames, title=f"{BODY}:")
anim.save(nw.output_dir() / "04_walk.gif", writer="pillow", dpi=60)
display(HTML(anim.to_jshtml()))

# %% [markdown]
# ## 3. Scrub through time
#
# The callback `hv.frame_view` draws the hexapod at the chosen time.

# %%
time_slider = widgets.FloatSlider(
    0.0,
    min=0.0,
    max=float(walk["time"][-1]),
    step=0.05,
    description="t (s)",
    continuous_update=False,
)
time_view = widgets.interact(lambda t: hv.frame_view(walk, t), t=time_slider)

# %%
fig_ff = plots.footfall_diagram(
    walk["swinging"], CFG.ctrl_dt, title=f"Footfall, {BODY} body, v = {VELOCITY} m/s"
)
nw.save(fig_ff, "04_walk_footfall")
display(fig_ff)

# %% [markdown]
# ## 4. Amputation: the robot without its right middle leg
#
# On the MJX body an amputated leg holds a folded stump posture and its foot contact is
# disabled (a per-configuration `geom_margin`), so it carries exactly zero load. The remaining
# five legs reorganise: the middle-leg influence (notebook 02) links R3 directly to R1.

# %%
AMPUTATED = "R2"
mask = parse_mask(AMPUTATED)
walk_amp = hv.trajectory(nw.make_params(PRESET, VELOCITY, amputated=AMPUTATED), CFG)
ok_amp, reason_amp = hv.walk_check(walk_amp, VELOCITY)
print(f"{BODY} body without {AMPUTATED}: {reason_amp}")
strip_amp = hv.filmstrip(walk_amp, 4, leg_mask=mask, title=f"{BODY} body without {AMPUTATED}")
nw.save(strip_amp, "04_amputated_filmstrip")
fig_ff_amp = plots.footfall_diagram(
    walk_amp["swinging"], CFG.ctrl_dt, leg_mask=mask, title=f"Footfall without {AMPUTATED}"
)
nw.save(fig_ff_amp, "04_amputated_footfall")
display(strip_amp, fig_ff_amp)
