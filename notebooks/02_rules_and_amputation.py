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
# # 02 — Coordination rules and leg amputation
#
# Each Walknet leg is its own controller: it swings, lands at its anterior extreme position
# (AEP), pushes the body during stance, and lifts off again when its foot passes its posterior
# extreme position (PEP). What makes six such controllers walk *together* are a handful of local
# **coordination rules** between neighbouring legs (Cruse 1990; Schilling et al. 2013,
# Sect. 3.2). Rules 1–3 act on the receiver's PEP — a shift to the rear delays its next lift-off,
# a shift forward makes it earlier — rule 4 acts on its AEP, rule 5 on the load:
#
# | rule | sender → receiver | what it does | why |
# |---|---|---|---|
# | **1** | ipsilateral, back → front (L2→L1, L3→L2, …) | while the sender swings, and for a short velocity-dependent delay after it touched down, the receiver's PEP moves back (−0.20 m, then −0.05 m) | a leg does not lift while the leg behind it is in the air: neighbours never swing together, the body stays supported |
# | **2** | ipsilateral back → front, and contralateral | 0.27–0.32 s after the sender's touchdown the receiver's PEP moves forward (+0.08 m ipsi, +0.02 m contra; `tuned`: +0.14 m ipsi at 0.25–0.30 s) | invites the receiver to swing soon after the sender landed: the back-to-front *metachronal wave* |
# | **3** | ipsilateral front → back, and contralateral | while the sender in stance passes a position (measured from its own PEP, further ahead at higher speed) the receiver's PEP moves forward (+0.125 m ipsi) | the receiver lifts off once the sender has walked far enough; the velocity dependence of the threshold produces the gait continuum (notebook 01) |
# | **4** | ipsilateral front → back (Target-net) | the swing of a middle or hind leg aims at the current foot position of the leg in front of it | the posterior foot lands next to the anterior one, as stick insects place their feet (Dean 1990) |
# | **5** | own leg, and neighbours | more load on a leg moves its own PEP back (longer stance); a neighbour's supra-threshold load adds to the local load signal | a leg carrying weight does not lift; load is shared (Schilling et al. 2007) |
# | **middle-leg influence** | ipsilateral hind → front | active only when the middle leg is missing: the front leg's PEP moves back while the hind leg swings or is early in its stance (as rule 1), and forward once the hind leg has passed a speed-dependent position (as rule 3) | after a middle-leg amputation hind and front legs need a direct link; with it they alternate (seed Sect. 4.2; `walknet scenario amputation`) |
#
# Rule 6 (treading-on-tarsus, Graham 1979) had never been part of a Walknet; here it is `rule6.py`,
# off in every preset (`walknet scenario rule6`), and not part of the gain vector below.
#
# Every rule's strength is one entry of `Params.rules.gain` (6 multipliers, in the order above),
# and amputation is the presence mask `Params.leg_mask` — both plain arrays, so switching a rule
# off or removing a leg never recompiles anything. Set `WALKNET_SMOKE=1` for tiny sizes.

# %%
# %matplotlib inline
import ipywidgets as widgets
from IPython.display import display

from walknet_jax.analysis import notebook_widgets as nw
from walknet_jax.analysis import plots
from walknet_jax.legs import LEG_NAMES
from walknet_jax.types import RULE_NAMES

PRESET = "tuned"
SIZE = nw.sizes()
CFG = nw.run_config(SIZE)
print(f"smoke mode: {nw.smoke_mode()}, {CFG.duration:.0f} s per run, figures in {nw.output_dir()}")

# %% [markdown]
# ## 1. Play with the rules
#
# Tick a rule off, scale it (0 = off, 1 = the preset, 2 = twice as strong), remove legs
# (ctrl/cmd-click for several), change the velocity. The callback `nw.rules_callback` runs one
# hexapod and shows its **footfall diagram**, the **phase** of every leg's lift-off relative to
# L1 (red dashed: ideal tripod; green dotted: the two tetrapods) and the **legs-down histogram**
# (fraction of time with 0…6 feet on the ground: a wave keeps ≥ 5 down, a tetrapod ≥ 4, a
# tripod ≥ 3).

# %%
controls = {
    "velocity": widgets.FloatSlider(0.3, min=0.05, max=0.75, step=0.05, description="v (m/s)")
}
controls["amputated"] = widgets.SelectMultiple(options=LEG_NAMES, description="amputate")
rows = []
for name, label in zip(RULE_NAMES, nw.RULE_LABELS):
    controls[name] = widgets.Checkbox(True, description=label, layout={"width": "420px"})
    controls[f"{name}_scale"] = widgets.FloatSlider(
        1.0, min=0.0, max=2.0, step=0.1, description="× gain"
    )
    rows.append(widgets.HBox([controls[name], controls[f"{name}_scale"]]))
for c in controls.values():
    c.continuous_update = False


def show_rules(**kw):
    display(nw.rules_callback(preset=PRESET, cfg=CFG, transient=SIZE.transient, **kw))


panel = widgets.VBox([controls["velocity"], controls["amputated"], *rows])
display(panel, widgets.interactive_output(show_rules, controls))

# %% [markdown]
# ## 2. Switching rule 1 off
#
# The same callback without widgets, at 0.7 m/s, where the tuned preset walks a tripod. Rule 1
# is what stops a leg from lifting while the leg behind it is still in the air. Without it the
# tripod loosens (its coordination strength TCS halves — 0.62 → 0.31 in the full-size run)
# and at times fewer than three feet are on the ground (1.6 % of the time).

# %%
FAST, SLOW = 0.7, 0.15  # m/s


def line(view):
    s = view.summary
    down3 = 1.0 - s["frac_3down"]
    return f"TCS {s['tcs']:.2f}, gait {s['gait_class']}, time with < 3 legs down {down3:.1%}"


with_r1 = nw.rules_callback(FAST, preset=PRESET, cfg=CFG, transient=SIZE.transient)
without_r1 = nw.rules_callback(FAST, preset=PRESET, cfg=CFG, transient=SIZE.transient, rule1=False)
print("gains passed on:", with_r1.params.rules.gain, "->", without_r1.params.rules.gain)
print(f"rule 1 on:  {line(with_r1)}\nrule 1 off: {line(without_r1)}")
for tag, view in (("rule1_on", with_r1), ("rule1_off", without_r1)):
    for kind, fig in view.figures.items():
        nw.save(fig, f"02_{tag}_{kind}")
display(with_r1.figures["footfall"], without_r1.figures["footfall"])

# %% [markdown]
# ## 3. Knock out one rule at a time
#
# Seven hexapods in one vmapped call: all rules on, then each rule off in turn (same velocity,
# same start posture) — once slow (wave gait) and once fast (tripod). In the full-size run:
# slow, switching off rule 1, 2 or 3 turns the wave (≥ 5 legs down 100 % of the time) into a
# tetrapod (90–94 %); fast, rules 1, 3 and 4 hold the tripod together (TCS 0.61 → 0.12, 0.34
# and 0.0 without them), while rules 2 and 5 and the middle-leg influence change little on an
# intact animal.

# %%
columns = ["condition", "period_s", "duty", "tcs", "frac_3down", "frac_5down", "gait_class"]
for tag, v in (("slow", SLOW), ("fast", FAST)):
    knockout, hists = nw.knockout_table(v, PRESET, CFG, SIZE.transient)
    title = f"Legs on the ground at {v} m/s, one rule off at a time"
    fig_ko = plots.legs_down_histogram(hists, labels=knockout["condition"], title=title)
    nw.save(fig_ko, f"02_knockout_legs_down_{tag}")
    print(f"{v} m/s")
    display(knockout[columns].round(3), fig_ko)

# %% [markdown]
# ## 4. Amputation
#
# Walknet copes with the loss of up to two legs (Kindermann 2002; seed Sect. 4.2) — except that
# after losing a **middle leg** its hind and front neighbours lose their link (rules 1–3 only
# connect *adjacent* legs). The middle-leg influence restores it: with it the front and hind legs
# of that side alternate (phase 0.47–0.56 in the `amputation` scenario), without it the front leg
# follows its contralateral partner. Here L2 is removed at 0.5 m/s, with and without that
# influence.

# %%
MEDIUM = 0.5  # m/s
amp_on = nw.rules_callback(MEDIUM, ("L2",), PRESET, CFG, SIZE.transient)
amp_off = nw.rules_callback(MEDIUM, ("L2",), PRESET, CFG, SIZE.transient, middle_leg=False)
for tag, view in (("L2_middle_on", amp_on), ("L2_middle_off", amp_off)):
    s = view.summary
    print(
        f"{tag}: period {s['period_s']:.2f} s, gait {s['gait_class']}, "
        f"statically unstable {s['frac_unstable']:.1%} of the time, fell {s['fell']}"
    )
    for kind, fig in view.figures.items():
        nw.save(fig, f"02_{tag}_{kind}")
display(amp_on.figures["footfall"], amp_off.figures["footfall"])
display(amp_on.figures["phases"], amp_off.figures["phases"])
