"""Random-start convergence vs the timing and gating levers of the rules (disturbance and random-start scenarios).

``random_start_scan.py`` scaled the contralateral coupling strength; this scan varies the
*timing* and gating constants that the seed, DESIGN §4.3 or the reference notes leave open or
set differently: rule 2's start delay (seed 0.27 s, Hector 0.37 s, ``tuned`` 0.25 s, a
velocity-dependent delay as neuroWalknet's rule 2i) and window length, rule 1's stance part
(seed −0.05 m for ``delay_1b``), the minimum swing time (``tuned`` 0.1 s, Hector 0.2 s), the
sensor gain and the time constants of the motivation and channel units, rule 3's window
placement and width (seed 0.03 m, Hector's ipsilateral ``active_distance`` 0.05 m), Hector's
further rule-1 edges (middle → hind −0.13 m, front → middle −0.065 m), the contralateral rule-2
gain and contralateral rule 3 (off above a speed, as neuroWalknet's 3c). Every variant is a
function of the batched ``tuned`` Params (a velocity-dependent constant is set per run from its
velocity; no controller change) and is scored, in the same process, by

* the random-start scenario's own draws and count (``random_start.run_batch``,
  ``pattern.steps_to_convergence`` on L1; 0.4–0.75 m/s, 30 s); ``--runs 1000 --seed 5`` are
  exactly the draws of the full scenario, other seeds give independent draws;
* the continuum checks of ``tests/test_continuum.py`` (16 velocities × 4 start postures × 60 s,
  the same asserts, each reported as pass/fail);
* optionally (``--disturbance``) the disturbance scenario (L1–L3, 0.4/0.5/0.75 m/s, 4 and 8 cm
  pushes and the held swing; ``pattern.steps_to_recovery``).

``--diagnose`` also writes, for the listed variants, every run's per-step L1 patterns and the
PEP-threshold shift at every lift-off (``<out>.diag.npz``: which rule triggered each lift-off).
``--variants`` takes a ';'-separated list of ``VARIANTS`` names, ``all`` (the single levers),
``grid`` (the ``H:`` Hector-derived grid), ``near`` (the ``N:`` probes on its best point),
``middle`` (``M:``, rule 1 between the middle legs) or ``coupled`` (``C:``, on ``tuned_coupled``).
Results: ``results/scenarios/random-start/levers_*.json``.

Usage (GPU, or one CPU core: the kinematic body runs 256 starts × 30 s in ≈ 6 s there):
    python sweeps/research/random_start_levers.py --runs 512 --out levers.json [--disturbance]
    python sweeps/research/random_start_levers.py --runs 256 --variants grid --no-continuum --out g.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import legs, presets, rollout, sweep
from walknet_jax.controller import motivation
from walknet_jax.scenarios import disturbance as dist
from walknet_jax.scenarios import pattern
from walknet_jax.scenarios import random_start as rs
from walknet_jax.types import Config

CONTRA = np.asarray(legs.CONTRA, np.float32)
SEG = np.asarray(legs.SEGMENT)


def _v(p, like_ndim=0):
    """Per-run velocity with ``like_ndim`` trailing singleton axes (scalar or (B,) Params)."""
    v = jnp.asarray(p.velocity)
    return v.reshape(v.shape + (1,) * like_ndim)


def _rules(p, **kw):
    return p.replace(rules=p.rules.replace(**kw))


def _mot(p, **kw):
    return p.replace(motivation=p.motivation.replace(**kw))


def r2_start(value):
    return lambda p: _rules(p, r2_start=jnp.full_like(p.rules.r2_start, value))


def r2_start_over_v(k, cap=0.25):
    """Rule 2 delay ``min(cap, k / v)``: a constant fraction of the stance duration (∝ 1/v)."""
    return lambda p: _rules(
        p, r2_start=jnp.minimum(cap, k / jnp.maximum(_v(p), 1e-3)) + 0 * p.rules.r2_start
    )


def r1_stance(ratio):
    return lambda p: _rules(p, r1_stance_ratio=jnp.full_like(p.rules.r1_stance_ratio, ratio))


def min_swing(value):
    return lambda p: _mot(p, min_swing_time=jnp.full_like(p.motivation.min_swing_time, value))


def sensor_gain(value):
    return lambda p: _mot(p, sensor_gain=jnp.full_like(p.motivation.sensor_gain, value))


def channel_tau(value):
    return lambda p: _mot(p, channel_tau=jnp.full_like(p.motivation.channel_tau, value))


def tau_leg(value):
    tau = np.asarray(motivation.default_network(tau_leg=value)[2], np.float32)
    return lambda p: _mot(p, tau=jnp.broadcast_to(tau, jnp.shape(p.motivation.tau)))


def r3_placement(value):
    return lambda p: _rules(
        p, r3_window_placement=jnp.full_like(p.rules.r3_window_placement, value)
    )


def contra_scale(r1=1.0, r2=1.0, r3=1.0, seg=(1.0, 1.0, 1.0)):
    """Contralateral shifts of rules 1/2/3 scaled (rule 2's also per segment ``seg``)."""
    segw = np.asarray(seg, np.float32)[SEG][:, None] * CONTRA

    def f(p):
        r = p.rules
        keep = 1.0 - CONTRA
        return _rules(
            p,
            r1_swing_shift=r.r1_swing_shift * (keep + r1 * CONTRA),
            r2_shift=r.r2_shift * (keep + r2 * segw),
            r3_shift=r.r3_shift * (keep + r3 * CONTRA),
        )

    return f


def r3c_off_above(v0):
    """Contralateral rule 3 off above ``v0`` m/s (neuroWalknet disables 3c above 12 mV)."""

    def f(p):
        on = (_v(p, 2) <= v0).astype(jnp.float32)
        r = p.rules
        return _rules(p, r3_shift=r.r3_shift * ((1.0 - CONTRA) + on * CONTRA))

    return f


def middle_r1_contra(shift=-0.13):
    """Rule 1 also between the middle legs (neither seed nor Hector: a mechanism probe)."""
    mid = CONTRA * (SEG == 1)[:, None]
    return lambda p: _rules(p, r1_swing_shift=p.rules.r1_swing_shift + shift * mid)


def r3_window(ipsi, contra=0.03):
    """Rule 3 position windows (m): seed 0.03 (its "thr=0.03"), Hector ipsi 0.05, contra 0.03."""
    w = np.array([ipsi, contra], np.float32)
    return lambda p: _rules(p, r3_window=jnp.broadcast_to(w, jnp.shape(p.rules.r3_window)))


def r2_duration(value):
    return lambda p: _rules(p, r2_duration=jnp.full_like(p.rules.r2_duration, value))


def hector_r1_extra():
    """Hector's further rule-1 edges (reference notes §1.4): middle → hind −0.13, front → middle
    −0.065 (``tuned`` already has its front and hind contralateral −0.13)."""
    ant_post = np.asarray(legs.IPSI_ANT_TO_POST, np.float32)
    extra = -0.13 * ant_post * (SEG == 1)[:, None] - 0.065 * ant_post * (SEG == 0)[:, None]
    return lambda p: _rules(p, r1_swing_shift=p.rules.r1_swing_shift + extra)


def chain(*fs):
    def f(p):
        for g in fs:
            p = g(p)
        return p

    return f


IDENT = chain()

#: name → (variant function, source that justifies it)
VARIANTS = {
    "tuned": (IDENT, "preset"),
    "r2_start=0.15": (r2_start(0.15), "probe"),
    "r2_start=0.20": (r2_start(0.20), "probe"),
    "r2_start=0.27": (r2_start(0.27), "seed pseudocode"),
    "r2_start=0.32": (r2_start(0.32), "probe"),
    "r2_start=0.37": (r2_start(0.37), "Hector (reference A)"),
    "r2_start=.08/v": (r2_start_over_v(0.08), "neuroWalknet 2i velocity-dependent"),
    "r2_start=.10/v": (r2_start_over_v(0.10), "neuroWalknet 2i velocity-dependent"),
    "r2_start=.125/v": (r2_start_over_v(0.125), "neuroWalknet 2i velocity-dependent"),
    "r1_stance=0.25": (r1_stance(0.25), "seed pseudocode −0.05 m"),
    "min_swing=0.2": (min_swing(0.2), "Hector 0.2 s"),
    "min_swing=0.15": (min_swing(0.15), "probe"),
    "sensor_gain=1": (sensor_gain(1.0), "probe"),
    "sensor_gain=4": (sensor_gain(4.0), "probe"),
    "tau_leg=0.01": (tau_leg(0.01), "probe"),
    "tau_leg=0.05": (tau_leg(0.05), "probe"),
    "channel_tau=0.005": (channel_tau(0.005), "probe"),
    "channel_tau=0.05": (channel_tau(0.05), "probe"),
    "r3_window=[thr,thr+w]": (r3_placement(1.0), "seed text reading 2"),
    "r2c_seg=1:1:3": (contra_scale(seg=(1.0, 1.0, 3.0)), "neuroWalknet 2c gains"),
    "r2c=2+r3c=0": (contra_scale(r2=2.0, r3=0.0), "contra_scan best"),
    "r1c_middle": (middle_r1_contra(), "mechanism probe (not in seed/Hector)"),
    "r3w=0.05/0.03": (r3_window(0.05), "Hector active_distance 0.05 (ipsi)"),
    "r3w=0.05/0.05": (r3_window(0.05, 0.05), "probe"),
    "r3w=0.08/0.03": (r3_window(0.08), "probe"),
    "r2_duration=0.13": (r2_duration(0.13), "jsimmering backup window 0.27-0.40 s"),
    "r2_duration=0.10": (r2_duration(0.10), "probe"),
    "r3w=0.05+r2_duration=0.13": (chain(r3_window(0.05), r2_duration(0.13)), "Hector+jsimmering"),
    "r3w=0.05+tau_leg=0.01": (chain(r3_window(0.05), tau_leg(0.01)), "probe"),
    "r3w=0.05+r2c=2+r3c=0": (chain(r3_window(0.05), contra_scale(r2=2.0, r3=0.0)), "probe"),
    "r3w=0.04/0.03": (r3_window(0.04), "probe"),
    "r3w=0.06/0.03": (r3_window(0.06), "probe"),
    "r3w=0.05+sensor_gain=4": (chain(r3_window(0.05), sensor_gain(4.0)), "probe"),
    "r3w=0.05+min_swing=0.2": (chain(r3_window(0.05), min_swing(0.2)), "Hector"),
    "r3w=0.05+r3c_hector": (
        chain(r3_window(0.05), contra_scale(r3=0.1 / 0.03)),
        "Hector rule 3: ipsi window 0.05, contra 0.1/0/0.033",
    ),
    "r3w=0.05+sensor_gain=4+tau_leg=0.01": (
        chain(r3_window(0.05), sensor_gain(4.0), tau_leg(0.01)),
        "probe",
    ),
    "r3w=0.05+hector_r1_extra": (chain(r3_window(0.05), hector_r1_extra()), "Hector rule 1"),
    "hector_r1_extra": (hector_r1_extra(), "Hector rule 1"),
    "r3w=0.05+r1x+r2c=2+r3c=0": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(r2=2.0, r3=0.0)),
        "probe",
    ),
    "r3w=0.05+r1x+r2c=2": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(r2=2.0)),
        "probe",
    ),
    "r3w=0.05+r1x+r3c=0": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(r3=0.0)),
        "probe",
    ),
    "r3w=0.05+r1x+r2c_seg=1:1:3": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(seg=(1.0, 1.0, 3.0))),
        "neuroWalknet 2c",
    ),
    "r3w=0.05+r1x+min_swing=0.2": (
        chain(r3_window(0.05), hector_r1_extra(), min_swing(0.2)),
        "Hector",
    ),
    "r3w=0.05+r1x+r2_start=0.27": (
        chain(r3_window(0.05), hector_r1_extra(), r2_start(0.27)),
        "Hector + seed rule 2 delay",
    ),
    "r3w=0.05+r1x+r2_start=0.37": (
        chain(r3_window(0.05), hector_r1_extra(), r2_start(0.37)),
        "Hector rule 2 delay",
    ),
    "r3w=0.05+r1x+r2c=1.75+r3c=0": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(r2=1.75, r3=0.0)),
        "ratio 1:4",
    ),
    "r3w=0.05+r1x+r2c=1.75": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(r2=1.75)),
        "seed 2c:2i ratio 1:4",
    ),
    "r3w=0.05+r1x+r2c=1.75+r3c_off>0.3": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(r2=1.75), r3c_off_above(0.3)),
        "neuroWalknet 3c off at speed",
    ),
    "r3w=0.05+r1x+r2c=1.75+r3c_off>0.45": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(r2=1.75), r3c_off_above(0.45)),
        "neuroWalknet 3c off at speed",
    ),
    "r3w=0.05+r1x+r2c=2+r3c=0+min_swing=0.2": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(r2=2.0, r3=0.0), min_swing(0.2)),
        "probe",
    ),
    "r3w=0.05+r1x+r2c=2+r3c_off>0.3": (
        chain(r3_window(0.05), hector_r1_extra(), contra_scale(r2=2.0), r3c_off_above(0.3)),
        "neuroWalknet 3c off at speed",
    ),
    "r2c_seg=3:1:1": (contra_scale(seg=(3.0, 1.0, 1.0)), "probe: front capture range"),
    "sensor_gain=3": (sensor_gain(3.0), "probe"),
    "tau_leg=0.015": (tau_leg(0.015), "probe"),
    "sensor_gain=4+tau_leg=0.01": (chain(sensor_gain(4.0), tau_leg(0.01)), "probe"),
    "tau_leg=0.01+r2c=2+r3c=0": (chain(tau_leg(0.01), contra_scale(r2=2.0, r3=0.0)), "probe"),
    "sensor_gain=4+r2c=2+r3c=0": (
        chain(sensor_gain(4.0), contra_scale(r2=2.0, r3=0.0)),
        "probe",
    ),
    "r2_start=0.27+min_swing=0.2": (chain(r2_start(0.27), min_swing(0.2)), "seed+Hector"),
    "r2_start=0.37+min_swing=0.2": (chain(r2_start(0.37), min_swing(0.2)), "Hector"),
}

#: The Hector-derived combination grid (reference notes §1.4: ipsilateral rule-3 window 0.05 m,
#: rule 1 middle → hind and front → middle; §1.3: 0.2 s minimum swing) × contralateral rule 2
#: gain × contralateral rule 3 (kept, off, or off above 0.3 m/s as neuroWalknet's 3c).
R3C = {"kept": lambda p: p, "0": contra_scale(r3=0.0), "off>0.3": r3c_off_above(0.3)}
for _w in (0.05, 0.06):
    for _r2c in (1.0, 1.75, 2.0, 2.5, 3.0):
        for _r3c, _f3 in R3C.items():
            for _ms in (0.1, 0.2):
                VARIANTS[f"H:w={_w},r2c={_r2c},r3c={_r3c},ms={_ms}"] = (
                    chain(
                        r3_window(_w),
                        hector_r1_extra(),
                        contra_scale(r2=_r2c),
                        _f3,
                        min_swing(_ms),
                    ),
                    "Hector-derived grid",
                )

#: Probes on top of the best grid point (``BEST``): what closes the remaining slow runs?
BEST = VARIANTS["H:w=0.05,r2c=2.0,r3c=off>0.3,ms=0.2"][0]
for _name, _f in {
    "r2_duration=0.08": r2_duration(0.08),
    "r2_duration=0.10": r2_duration(0.10),
    "r1c_middle": middle_r1_contra(),
    "r2c_seg=1:1:1.5": contra_scale(seg=(1.0, 1.0, 1.5)),
    "sensor_gain=3": sensor_gain(3.0),
    "min_swing=0.25": min_swing(0.25),
    "r2_start=0.27": r2_start(0.27),
    "r1_stance=0.25": r1_stance(0.25),
}.items():
    VARIANTS[f"BEST+{_name}"] = (chain(BEST, _f), "probe on the best grid point")


def r3c_segment(front, middle, hind):
    """Contralateral rule-3 displacements per segment (m; seed 0.03 / 0 / 0.01), at all speeds."""
    contra = CONTRA * np.array([front, middle, hind], np.float32)[SEG][:, None]
    return lambda p: _rules(p, r3_shift=p.rules.r3_shift * (1.0 - CONTRA) + contra)


#: Contralateral coupling near anti-phase (scans of 2026-12-14): in ``BEST``'s slow rest the
#: whole right side sits 0.05-0.12 cycles off its final phase and drifts back at 0.01-0.04
#: cycles per step, i.e. left-right coupling is nearly neutral over a band around anti-phase.
#: Probes: contralateral rule 3 kept at every speed (seed) with larger displacements or window,
#: a middle-leg contralateral rule 3, rule 1 between the middle legs, wider ipsi windows.
for _w in (0.05, 0.06):
    _best = chain(r3_window(_w), hector_r1_extra(), contra_scale(r2=2.0), min_swing(0.2))
    _n = f"N:w={_w}"
    for _k in (1.0, 2.0, 3.0):
        for _cw in (0.03, 0.06):
            VARIANTS[f"{_n},r3c=seed*{_k},cw={_cw}"] = (
                chain(_best, r3c_segment(0.03 * _k, 0.0, 0.01 * _k), r3_window(_w, _cw)),
                "contralateral rule 3 at every speed",
            )
    VARIANTS[f"{_n},r3c=.03/.03/.01"] = (
        chain(_best, r3c_segment(0.03, 0.03, 0.01)),
        "middle-leg contralateral rule 3",
    )
    VARIANTS[f"{_n},r3c_off>0.3,r1c_middle"] = (
        chain(_best, r3c_off_above(0.3), middle_r1_contra()),
        "probe",
    )
    VARIANTS[f"{_n},r3c_off>0.3,r1c_middle=-0.065"] = (
        chain(_best, r3c_off_above(0.3), middle_r1_contra(-0.065)),
        "probe",
    )
    VARIANTS[f"{_n},r3c_off>0.3,tau_leg=0.015"] = (
        chain(_best, r3c_off_above(0.3), tau_leg(0.015)),
        "probe",
    )
for _w in (0.07, 0.08):
    VARIANTS[f"N:w={_w},r3c_off>0.3"] = (
        chain(r3_window(_w), hector_r1_extra(), contra_scale(r2=2.0), min_swing(0.2),
              r3c_off_above(0.3)),
        "wider ipsilateral rule-3 window",
    )  # fmt: skip


#: Rule 1 between the middle legs too: Cruse et al. (1995) let rules 1 and 2 act between every
#: intrasegmental pair (Dürr 2005, J Exp Biol 208:2253, Fig. 2A; rule 1's measured efficacy
#: 29-65 % contralaterally). ``M:`` is the ``N:`` winner's neighbourhood.
def middle_variant(w, r1m, r2c, *extra, r3c_off=True):
    """``M:`` point: ipsi rule-3 window ``w``, Hector's rule-1 edges, contralateral rule 2 × ``r2c``,
    0.2 s minimum swing, contralateral rule 3 off above 0.3 m/s (unless ``r3c_off`` is False),
    rule 1 between the middle legs at ``r1m`` m, then ``extra``."""
    off = (r3c_off_above(0.3),) if r3c_off else ()
    base = (r3_window(w), hector_r1_extra(), contra_scale(r2=r2c), min_swing(0.2), *off)
    return chain(*base, middle_r1_contra(r1m), *extra)


_CRUSE = "Cruse et al. 1995 rule 1 at every intrasegmental pair"
for _w in (0.06, 0.07, 0.08, 0.1):
    for _r1m, _r2c in [*((a, b) for a in (-0.10, -0.13, -0.16) for b in (1.5, 2.0, 2.5)),
                       (-0.13, 3.0)]:  # fmt: skip
        VARIANTS[f"M:w={_w},r1m={_r1m},r2c={_r2c}"] = (middle_variant(_w, _r1m, _r2c), _CRUSE)
    VARIANTS[f"M:w={_w},r1m=-0.13,r2c=2.5,tau_leg=0.015"] = (
        middle_variant(_w, -0.13, 2.5, tau_leg(0.015)),
        "probe",
    )
    VARIANTS[f"M:w={_w},r1m=-0.13,r2c=2.0,r3c=kept"] = (
        middle_variant(_w, -0.13, 2.0, r3c_off=False),
        _CRUSE,
    )


#: Probes on ``tuned_coupled`` (= ``M:w=0.07,r1m=-0.13,r2c=2.5``): stronger contralateral rule 1,
#: longer rule-2 windows, rule 1's stance part; aimed at the left-right phase near anti-phase.
COUPLED = VARIANTS["M:w=0.07,r1m=-0.13,r2c=2.5"][0]
for _name, _f in {
    "r1c=-0.2": contra_scale(r1=0.2 / 0.13),
    "r1c=-0.26": contra_scale(r1=2.0),
    "r1c=-0.2,r2c=0.04": contra_scale(r1=0.2 / 0.13, r2=0.8),
    "r2_duration=0.07": r2_duration(0.07),
    "r2_duration=0.08": r2_duration(0.08),
    "r2_duration=0.09": r2_duration(0.09),
    "r2_duration=0.10": r2_duration(0.10),
    "r2_duration=0.15": r2_duration(0.15),
    "r1_stance=0.25": r1_stance(0.25),
}.items():
    VARIANTS[f"C:{_name}"] = (chain(COUPLED, _f), "probe on tuned_coupled")


def steps_of(swinging: np.ndarray) -> int:
    r = pattern.steps_to_convergence(swinging.astype(float), Config().ctrl_dt, 0)
    return -1 if r["steps"] is None else int(r["steps"])


def diag_of(args):
    """Per-step L1 patterns and lift-off PEP shifts of one run (for ``--diagnose``)."""
    swinging, pep_thr, pep_default = args
    dt = Config().ctrl_dt
    sw = swinging.astype(float)
    r = pattern.steps_to_convergence(sw, dt, 0)
    centre = pattern.rough_pattern(sw, dt, 0, last=pattern.N_FINAL)
    starts, periods, phases = pattern.step_patterns(sw, dt, 0, centre)
    lift = []
    for leg in range(6):
        idx = np.flatnonzero(np.diff(swinging[:, leg].astype(np.int8)) == 1) + 1
        shift = pep_thr[np.maximum(idx - 1, 0), leg] - pep_default[leg]
        lift += [(leg, int(i), float(s)) for i, s in zip(idx, shift)]
    return {
        "steps": -1 if r["steps"] is None else int(r["steps"]),
        "final": r["final_phases"],
        "starts": starts,
        "periods": periods,
        "phases": phases,
        "lift": np.asarray(lift, float).reshape(-1, 3),
    }


def random_start_eval(fn, base, cfg, velocity, keys, pool, diagnose=False):
    params = fn(rollout.batch_params(base, velocity.size).replace(velocity=jnp.asarray(velocity)))
    rec = jax.device_get(rs.run_batch(params, cfg, keys)[0])
    sw = np.asarray(rec.swinging) > 0.5
    steps = np.array(pool.map(steps_of, list(sw), chunksize=8))
    within = rs.within_steps(steps)
    out = {
        "within_5_steps": float(within.mean()),
        "within_10_steps": float(rs.within_steps(steps, 10).mean()),
        "never": float((steps < 0).mean()),
        "fell": float(np.asarray(rec.fell).any(axis=1).mean()),
        "per_velocity": {f"{v}": float(within[velocity == v].mean()) for v in rs.VELOCITIES},
        "median_steps": {
            f"{v}": float(np.median(np.where(steps < 0, 99, steps)[velocity == v]))
            for v in rs.VELOCITIES
        },
    }
    diag = None
    if diagnose:
        pep0 = np.asarray(params.swing.pep_x_fw)[0]
        thr = np.asarray(rec.pep_threshold)
        diag = pool.map(diag_of, [(sw[i], thr[i], pep0) for i in range(sw.shape[0])], chunksize=8)
    return out, steps, diag


def _summ(args):
    from walknet_jax.analysis import gait

    sw, x, margin, fell, div = args
    return gait.summarize(
        sw, Config().ctrl_dt, body_x=x, stability_margin=margin, fell=fell, diverged=div,
        transient=10.0,
    )  # fmt: skip


def continuum_eval(fn, base, pool):
    """The asserts of tests/test_continuum.py (tuned fixture) for one variant: name → bool."""
    import pandas as pd

    n_v, n_s = 16, 4
    lo, hi = presets.VELOCITY_RANGE["tuned"]
    batched, table = sweep.grid(base, np.linspace(lo, hi, n_v), n_s, seed=0)
    batched = fn(batched)
    cfg = Config(duration=60.0)
    rec = sweep.run_batched(batched, cfg, progress=False, chunk_size=64)
    args = [
        (rec.swinging[i], rec.x[i], rec.stability_margin[i], rec.fell[i],
         bool(np.asarray(rec.diverged[i]).any()))
        for i in range(len(table))
    ]  # fmt: skip
    s = pd.concat([table, pd.DataFrame(pool.map(_summ, args))], axis=1)
    vs = np.sort(s["velocity"].unique())
    at = lambda i: s[s["velocity"] == vs[i]]
    by = s.groupby("velocity")
    period = by["period_s"].median().to_numpy()
    swing = by["swing_s"].median().to_numpy()
    delay = by["delay31_chain_s"].median().to_numpy()
    fast, slow = at(-1), at(0)
    anti = [
        fast["phase_R1"].to_numpy(),
        (fast["phase_R2"] - fast["phase_L2"]).to_numpy() % 1.0,
        (fast["phase_R3"] - fast["phase_L3"]).to_numpy() % 1.0,
    ]
    sl = slice(0, n_v // 3)
    ratio = delay / period
    speed = s["speed_mps"] / s["velocity"]
    ld = by["legs_down_mean"].median().to_numpy()
    checks = {
        "wave_slowest": bool(slow["frac_5down"].min() >= 0.8),
        "tetrapod_middle": bool(
            all(at(i)["frac_4down"].min() >= 0.9 for i in (n_v // 2 - 1, n_v // 2))
        ),
        "tripod_fastest": bool(fast["tcs"].min() >= 0.7 and fast["frac_3down"].min() >= 0.95),
        "contra_antiphase_fastest": bool(all(np.all(np.abs(a - 0.5) <= 0.15) for a in anti)),
        "period_falls_swing_const": bool(
            np.all(np.diff(period) < 0) and np.std(swing) / np.mean(swing) <= 0.15
        ),
        "delay31_flat_slow": bool(
            np.ptp(delay[sl]) < 0.25 * np.ptp(period[sl]) and np.all(delay[sl] < 0.6 * period[sl])
        ),
        "delay31_tripod_end": bool(
            abs(delay[-1] - period[-1]) <= 0.15 * period[-1] and ratio[-1] > ratio[n_v // 2]
        ),
        "no_falls_speed": bool(
            not s["fell"].any() and not s["diverged"].any() and speed.between(0.6, 1.4).all()
        ),
        "gait_class_sequence": bool(
            (slow["gait_class"] == "wave").mean() >= 0.75
            and (fast["gait_class"] != "wave").all()
            and ld[0] > ld[len(ld) // 2] > ld[-1]
        ),
    }
    info = {
        "tcs_fastest_min": float(fast["tcs"].min()),
        "frac4_middle_min": float(min(at(i)["frac_4down"].min() for i in (7, 8))),
        "frac5_slowest_min": float(slow["frac_5down"].min()),
        "period_s": [round(float(x), 3) for x in period],
        "delay31_s": [round(float(x), 3) for x in delay],
    }
    return {"all_pass": all(checks.values()), "checks": checks, "info": info}


def disturbance_eval(fn, base, pool):
    """The disturbance scenario (full version) for one variant."""
    cfg = Config(duration=25.0)
    dt = cfg.ctrl_dt
    rows = []
    for v in dist.FULL_VELOCITIES:
        params = fn(base.replace(velocity=jnp.float32(v) + 0 * base.velocity))
        ref = jax.device_get(rollout.rollout(params, cfg, jax.random.key(0)))
        reference = np.asarray(ref.swinging)
        specs, batch = dist._specs(reference, dt, (0, 1, 2), dist.PUSH_M)
        rec = jax.device_get(dist.run_batch(params, cfg, *batch))
        fell = np.asarray(rec.fell).any(axis=1)
        for i, spec in enumerate(specs):
            leg, t_off = spec[1], spec[4]
            r = pattern.steps_to_recovery(rec.swinging[i], reference, dt, leg, t_off)
            c = pattern.steps_to_convergence(rec.swinging[i], dt, leg, t_min=t_off)
            rows.append(
                {"v": v, "leg": legs.LEG_NAMES[leg], "kind": spec[0], "push_m": spec[2],
                 "steps": r["steps"], "any_stable": c["steps"], "ref_stable": r["ref_stable"],
                 "fell": bool(fell[i])}
            )  # fmt: skip
    ok = [r["steps"] is not None and r["steps"] <= dist.MAX_STEPS for r in rows]
    return {
        "recovered_within_3": int(sum(ok)),
        "n": len(rows),
        "ref_stable_all": all(r["ref_stable"] for r in rows),
        "fell_any": any(r["fell"] for r in rows),
        "misses": [r for r, k in zip(rows, ok) if not k],
    }


def write(path, rows) -> None:
    doc = {"device": str(jax.devices()[0].device_kind), "runs": rows[0]["runs"],
           "duration_s": rs.DURATION, "velocities_mps": list(rs.VELOCITIES),
           "date_utc": time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()), "variants": rows}  # fmt: skip
    with open(path, "w") as f:
        json.dump(doc, f, indent=1, default=str)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=512, help="random starts per variant")
    ap.add_argument("--variants", default="all", help="';' list of VARIANTS names, all, or grid")
    ap.add_argument("--no-continuum", action="store_true")
    ap.add_argument("--disturbance", action="store_true")
    ap.add_argument("--diagnose", default="", help="';' list of variants to diagnose")
    ap.add_argument("--seed", type=int, default=5, help="start draws (5: the scenario's)")
    ap.add_argument("--workers", type=int, default=max(mp.cpu_count() - 1, 1))
    ap.add_argument("--out", required=True, help="JSON output")
    args = ap.parse_args(argv)
    single = [n for n in VARIANTS if not n.startswith(("H:", "BEST+", "N:", "M:", "C:"))]
    grid = [n for n in VARIANTS if n.startswith("H:")]
    near = ["tuned", "H:w=0.05,r2c=2.0,r3c=off>0.3,ms=0.2"] + [n for n in VARIANTS if n[:2] == "N:"]
    middle = [n for n in VARIANTS if n[:2] == "M:"]
    coupled = ["M:w=0.07,r1m=-0.13,r2c=2.5"] + [n for n in VARIANTS if n[:2] == "C:"]
    names = {"all": single, "grid": grid, "near": near, "middle": middle, "coupled": coupled}
    names = names.get(args.variants)
    names = names or args.variants.split(";")
    diagnose = [d for d in args.diagnose.split(";") if d]
    base, cfg = presets.get_preset("tuned"), Config(duration=rs.DURATION)
    velocity, keys = rs.draws(args.runs, args.seed)
    rows, diag, start = [], {}, time.perf_counter()
    os.environ["JAX_PLATFORMS"] = "cpu"  # the host-analysis workers must not take the GPU
    with mp.get_context("spawn").Pool(args.workers) as pool:
        for name in names:
            fn, source = VARIANTS[name]
            row = {"variant": name, "source": source, "runs": args.runs, "seed": args.seed}
            res, steps, d = random_start_eval(
                fn, base, cfg, velocity, keys, pool, diagnose=name in diagnose
            )
            row |= res
            if d is not None:
                diag[name] = (steps, d)
            if not args.no_continuum:
                row["continuum"] = continuum_eval(fn, base, pool)
            if args.disturbance:
                row["disturbance"] = disturbance_eval(fn, base, pool)
            rows.append(row)
            print(json.dumps(row, default=str), f"{time.perf_counter() - start:.0f} s", flush=True)
            write(args.out, rows)
    write(args.out, rows)
    if diag:
        flat = {}
        for name, (steps, ds) in diag.items():
            key = name.replace("=", "_").replace(",", "_")
            flat[f"{key}/velocity"] = velocity
            flat[f"{key}/steps"] = steps
            for j, d in enumerate(ds):
                for k in ("final", "starts", "periods", "phases", "lift"):
                    flat[f"{key}/{j}/{k}"] = np.asarray(d[k], np.float32)
        np.savez_compressed(args.out.removesuffix(".json") + ".diag.npz", **flat)


if __name__ == "__main__":
    main()
