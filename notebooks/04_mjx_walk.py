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
# MuJoCo MJX (`walknet_jax/bodies/models/hexapod.xml`; `Config(body="mjx")`). Its legs are position
# servos that integrate the controller's joint-velocity commands; the feet sense the analog
# ground load that rule 5 uses; height control makes each stance leg a soft spring.
#
# What you see:
#
# 1. a check that the MJX body imports and walks (if it does not, the notebook says so and
#    falls back to the kinematic body);
# 2. the walk rendered by MuJoCo offscreen (`walknet_jax.bodies.render`: EGL on a GPU machine,
#    OSMesa on a CPU; a tracking camera, legs red in swing, dark in stance) as a video and a
#    filmstrip — or, where no OpenGL backend exists, as a matplotlib stick-figure animation;
# 3. a time slider to scrub through the walk (stick figure);
# 4. an amputation example: the same robot without its left hind leg — just a different
#    `Params.leg_mask`, the compiled program is the same. The remaining legs shift their step
#    ranges rearward (`posture.py`), as insects do after losing a hind leg.
#
# The same pictures from the command line: `walknet render --body mjx --velocity 0.3 --mask L3
# --out walk.mp4`. MJX on a CPU compiles for a while (tens of seconds) and runs slower than the
# kinematic body; `WALKNET_SMOKE=1` keeps the walk to 1.5 s.

# %%
# %matplotlib inline
# MuJoCo chooses its OpenGL backend when it is first imported: choose it first.
from walknet_jax.bodies import render

GL = render.select_backend()
print(GL.message)

import ipywidgets as widgets
from IPython.display import HTML, Video, display

from walknet_jax.analysis import hexapod_view as hv
from walknet_jax.analysis import notebook_widgets as nw
from walknet_jax.analysis import plots
from walknet_jax.legs import parse_mask

PRESET = "tuned_mjx"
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
# MuJoCo replays the recorded posture (root pose and 18 joint angles per control step) in the
# physics model: stance legs dark, swinging legs red, the trunk blue, the chequered floor 0.25 m
# per square. Without an OpenGL backend the matplotlib stick figure is shown instead (stance
# black, swing red, body outline through the six coxae blue) — the same forward kinematics.


# %%
def show_walk(traj, name: str, title: str, leg_mask=None):
    """Video and filmstrip of a walk: MuJoCo-rendered where GL works, else stick figures."""
    if GL.name is not None:
        images, times = render.frames(traj, leg_mask, width=400, height=300)
        video = render.write_video(images, nw.output_dir() / f"{name}.mp4", fps=25.0)
        fig = render.filmstrip(images, times, 4, title=f"{title} (MuJoCo, {GL.name})")
        display(Video(str(video), embed=True, width=400))
    else:
        print(f"{GL.message}: matplotlib stick figures instead.")
        fig = hv.filmstrip(traj, 4, leg_mask=leg_mask, title=title)
        anim = hv.animation(traj, SIZE.n_frames, leg_mask=leg_mask, title=f"{BODY}:")
        display(HTML(anim.to_jshtml()))
    nw.save(fig, f"{name}_filmstrip")
    display(fig)


show_walk(walk, "04_walk", f"{BODY} body, v = {VELOCITY} m/s")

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
# ## 4. Amputation: the robot without its left hind leg
#
# On the MJX body an amputated leg holds a folded stump posture (pale grey) and its foot contact
# is disabled (a per-configuration `geom_margin`), so it carries exactly zero load. With the
# intact animal's step ranges a hexapod without a hind leg tips over its missing corner
# whenever the ipsilateral middle leg swings (`results/mjx_amputation/`); as in insects after a
# hind-leg loss, `tuned_mjx` moves the remaining legs' steps rearward, the ipsilateral middle
# leg most (`walknet_jax/controller/posture.py`).

# %%
AMPUTATED = "L3"
mask = parse_mask(AMPUTATED)
walk_amp = hv.trajectory(nw.make_params(PRESET, VELOCITY, amputated=AMPUTATED), CFG)
ok_amp, reason_amp = hv.walk_check(walk_amp, VELOCITY)
print(f"{BODY} body without {AMPUTATED}: {reason_amp}")
show_walk(walk_amp, "04_amputated", f"{BODY} body without {AMPUTATED}", leg_mask=mask)
fig_ff_amp = plots.footfall_diagram(
    walk_amp["swinging"], CFG.ctrl_dt, leg_mask=mask, title=f"Footfall without {AMPUTATED}"
)
nw.save(fig_ff_amp, "04_amputated_footfall")
display(fig_ff_amp)
