"""1-D scans of the relaxed recovery loss in rule parameters (why the recovery test uses body
parameters): targets simulated at the truth, loss at 0, ±2, 5, 10 % of one parameter at a time
(at 0 the loss need not be 0: the target is computed eagerly, the loss jitted and vmapped, and
the relaxed window is sensitive to rounding).

Run: ``python results/fit/rule_scan/rule_scan.py > results/fit/rule_scan/scan.txt``.
"""

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import fit, presets
from walknet_jax.fit import ParamSpec
from walknet_jax.fit import targets as fit_targets

SCALES = {k: 0.02 for k in fit_targets.PHASES} | {
    "swing_s": 0.005,
    "stance_s": 0.01,
    "period_s": 0.01,
    "duty": 0.01,
    "speed_mps": 0.005,
}
CASES = {
    0.4: (
        (ParamSpec("r3_ipsi_v0", "rules.r3_ipsi_sigmoid", 0.2, 0.8, "m/s", "set", 2), 0.40),
        (ParamSpec("r3_contra_c0", "rules.r3_contra_linear", 0.2, 0.8, "1", "set", 0), 0.56),
        (ParamSpec("r2_start", "rules.r2_start", 0.1, 0.4, "s"), 0.28),
    ),
    0.7: (
        (ParamSpec("rule3_gain", "rules.gain", 0.3, 2.0, "1", "set", 2), 1.15),
        (ParamSpec("r3_contra_c0", "rules.r3_contra_linear", 0.2, 0.8, "1", "set", 0), 0.56),
        (ParamSpec("r3_ipsi_v0", "rules.r3_ipsi_sigmoid", 0.2, 0.8, "m/s", "set", 2), 0.40),
        (ParamSpec("rule2_gain", "rules.gain", 0.3, 2.0, "1", "set", 1), 1.10),
        (ParamSpec("r2_start", "rules.r2_start", 0.1, 0.4, "s"), 0.27),
    ),
}
OFFSETS = (-0.1, -0.05, -0.02, 0.0, 0.02, 0.05, 0.1)

win = fit_targets.Window()
for v, case in CASES.items():
    specs = tuple(s for s, _ in case)
    truth = np.array([t for _, t in case])
    base = presets.get_preset("tuned", v)
    stats = lambda th, base=base, specs=specs: fit_targets.model_stats(
        fit.apply_specs(base, specs, th), win
    )
    target = {k: x for k, x in jax.jit(stats)(jnp.asarray(truth, jnp.float32)).items()}
    target = {k: x for k, x in target.items() if jnp.ndim(x) == 0}
    f = jax.jit(jax.vmap(lambda th, st=stats, tg=target: fit_targets.stat_loss(st(th), tg, SCALES)))
    pts = np.array(
        [truth * (1 + d * np.eye(len(case))[i]) for i in range(len(case)) for d in OFFSETS]
    )
    loss = np.asarray(f(jnp.asarray(pts, jnp.float32))).reshape(len(case), len(OFFSETS))
    print(f"v = {v} m/s; relative offsets {OFFSETS}")
    for (s, t), row in zip(case, loss):
        print(f"  {s.name:13s} truth {t:5.2f}: " + " ".join(f"{x:8.2f}" for x in row))
