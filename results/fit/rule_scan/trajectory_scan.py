"""1-D scans of the trajectory recovery loss (``walknet_jax.fit.recovery``) around the truth.

Why ``walknet fit --target synthetic`` fits trajectories at ``tau_soft`` = 1.0: for each
relaxation temperature, the data (foot x and swing indicator of the 16 windows of 0.6 s,
``fit_recovery.Shots``) are simulated at the truth (the three fitted rule parameters plus three
more candidates at their ``tuned`` values), then the loss is evaluated — jitted and vmapped, as
the fit does — with one parameter at a time moved by a relative offset. A second table compares
the relaxed controller's gait (12 s, 4 s transient, swing = indicator > 0.5) with the hard
one's at the recovery velocity.

Run: ``python results/fit/rule_scan/trajectory_scan.py > results/fit/rule_scan/trajectory_scan.txt``
(about 2 min on 2 CPU cores).
"""

import time

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import presets, rollout
from walknet_jax.analysis import gait
from walknet_jax.fit import ParamSpec, apply_specs
from walknet_jax.fit import recovery as fr
from walknet_jax.types import Config

EXTRA = (
    (ParamSpec("rule2_gain", "rules.gain", 0.5, 1.5, "1", "set", 1), 1.0),
    (ParamSpec("r3_contra_c0", "rules.r3_contra_linear", 0.3, 0.7, "1", "set", 0), 0.5),
    (ParamSpec("r3_ipsi_v0", "rules.r3_ipsi_sigmoid", 0.2, 0.6, "m/s", "set", 2), 0.37),
)
SPECS = fr.RECOVERY_SPECS + tuple(s for s, _ in EXTRA)
TRUTH = np.array(list(fr.RECOVERY_TRUTH) + [t for _, t in EXTRA])
OFFSETS = (-0.3, -0.2, -0.1, -0.05, -0.02, -0.01, 0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3)
TAUS = (0.3, 0.6, 1.0)

base = presets.get_preset("tuned", fr.RECOVERY_VELOCITY)
print(f"recovery loss (fit_recovery.trajectory_loss) at v = {fr.RECOVERY_VELOCITY} m/s;")
print(f"relative offsets {OFFSETS}; first three rows = the fitted parameters")
for tau in TAUS:
    t0 = time.perf_counter()
    shots = fr.Shots(tau_soft=tau)
    observe = lambda th, shots=shots: fr.trajectories(apply_specs(base, SPECS, th), shots)
    data = jax.jit(observe)(jnp.asarray(TRUTH, jnp.float32))
    loss = jax.jit(jax.vmap(lambda th, o=observe, d=data, s=shots: fr.trajectory_loss(o(th), d, s)))
    pts = np.array(
        [TRUTH * (1 + d * np.eye(len(SPECS))[i]) for i in range(len(SPECS)) for d in OFFSETS]
    )
    vals = np.asarray(loss(jnp.asarray(pts, jnp.float32))).reshape(len(SPECS), len(OFFSETS))
    print(f"tau_soft = {tau}  ({time.perf_counter() - t0:.0f} s)")
    for s, t, row in zip(SPECS, TRUTH, vals):
        print(f"  {s.name:13s} truth {t:5.2f}: " + " ".join(f"{x:7.2f}" for x in row))

print(
    "\ngait of the relaxed vs the hard controller (tuned, recovery velocity, 12 s, 4 s transient)"
)
params = presets.get_preset("tuned", fr.RECOVERY_VELOCITY)
keys = ("period_s", "swing_s", "duty", "phase_L2", "phase_L3", "phase_R1", "speed_mps")
print(f"  {'tau_soft':>8s} {'ambiguous':>9s} " + " ".join(f"{k:>9s}" for k in keys))
for tau in (None, *TAUS):
    cfg = Config(duration=12.0, soft=tau is not None, tau_soft=tau or 0.05)
    rec = rollout.rollout(params, cfg, jax.random.key(0))
    sw = np.asarray(rec.swinging)
    ambiguous = np.mean((sw > 0.1) & (sw < 0.9))
    s = gait.summarize(
        (sw > 0.5).astype(float), cfg.ctrl_dt, body_x=np.asarray(rec.x), transient=4.0
    )
    label = "hard" if tau is None else str(tau)
    print(f"  {label:>8s} {ambiguous:9.3f} " + " ".join(f"{float(s[k]):9.3f}" for k in keys))
