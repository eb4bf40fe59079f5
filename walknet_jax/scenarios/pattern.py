"""Step-by-step coordination pattern of a swing record: when is a pattern "stable" or "recovered"?

Shared by the disturbance and random-start scenarios (seed Sect. 4: "stable reactions to
various disturbances during stance or swing, converging to a stable walking pattern when
starting from arbitrary leg configurations"). Host-side numpy on one record at a time.

Definitions (times in s, phases in cycles):

- A *step* of the counting leg ``ref`` is one of its step cycles, swing onset i to swing onset
  i + 1 (``t_i``, ``t_{i+1}``, period ``T_i = t_{i+1} − t_i``).
- The *pattern* of step i is the (6,) vector of swing-onset phases of every present leg within
  that cycle, ``φ_j(i) = (t_j − t_i) / T_i`` for the first onset ``t_j`` of leg j in
  ``[t_i − ε, t_{i+1} − ε)`` (ε = one sample, so a leg lifting together with ``ref`` gets phase
  ≈ 0 rather than ≈ 1). A leg with no onset in the cycle has phase NaN (the pattern is broken).
- Two patterns *match* when every present leg's phases are within ``PHASE_TOL`` (0.1 cycles,
  circular distance) and the periods within ``PERIOD_TOL`` (15 %).
- Steps to *convergence* (random starts): the final pattern is the circular mean of the last
  ``N_FINAL`` steps; it is *stable* if each of those steps matches it. The walk has converged at
  step n (1-based) when step n and every later step match the final pattern.
- Steps to *local stability* (reported beside convergence, never judged): the first step n from
  which ``LOCAL_STEPS`` consecutive steps all match their own mean pattern, whether or not that
  is the final one (a walk that settles at once but then drifts slowly counts from step 1).
- Steps to *recovery* (disturbances): steps of the disturbed leg counted from the first swing
  onset after the disturbance ends (step 1); recovered at step n when step n and every later
  step match the pattern of the undisturbed run with the same parameters.
"""

from __future__ import annotations

import numpy as np

from walknet_jax.analysis import gait

PHASE_TOL = 0.1
PERIOD_TOL = 0.15
N_FINAL = 3
LOCAL_STEPS = 5


def _steps(swinging, dt, ref, mask, t_min):
    onsets = gait.swing_onsets(swinging, dt, leg_mask=mask)
    r = onsets[ref][onsets[ref] >= t_min - 1e-9]
    return onsets, r


def step_patterns(swinging, dt, ref, centre, *, leg_mask=None, t_min=0.0):
    """Per-step phase patterns of a record, counted on leg ``ref``.

    Leg j's phase in step i comes from its swing onsets in the one-cycle window centred on the
    expected phase ``centre[j]``, ``[t_i + (centre_j − ½) T_i, t_i + (centre_j + ½) T_i)``; it
    is NaN unless there is exactly one (a skipped or doubled step breaks the pattern).

    Args:
        swinging: (T, 6) 0/1 swing record; dt: sample interval (s).
        ref: index of the counting leg.
        centre: (6,) expected phases (cycles), e.g. a reference pattern.
        leg_mask: (6,) presence mask (absent legs get phase NaN).
        t_min: only steps whose first swing onset is at or after ``t_min`` (s).

    Returns:
        (starts (n,) s, periods (n,) s, phases (n, 6) in [0, 1) cycles, NaN where undefined).
    """
    mask = np.ones(6, bool) if leg_mask is None else np.asarray(leg_mask) > 0.5
    onsets, r = _steps(swinging, dt, ref, mask, t_min)
    t0, period = r[:-1], np.diff(r)
    phases = np.full((period.size, 6), np.nan)
    for j in np.flatnonzero(mask & np.isfinite(centre)):
        lo = t0 + (centre[j] - 0.5) * period
        a = np.searchsorted(onsets[j], lo, side="left")
        b = np.searchsorted(onsets[j], lo + period, side="left")
        one = (b - a) == 1
        tj = onsets[j][a[one]]
        phases[one, j] = np.mod((tj - t0[one]) / period[one], 1.0)
    return t0, period, phases


def rough_pattern(swinging, dt, ref, *, leg_mask=None, t_min=0.0, last=None):
    """Circular-mean phase (6,) of every leg's onsets relative to the ``ref`` cycles they fall
    in (all onsets, no windows), over the steps at or after ``t_min`` or the ``last`` steps;
    the centres :func:`step_patterns` needs. NaN for absent legs or legs without onsets."""
    mask = np.ones(6, bool) if leg_mask is None else np.asarray(leg_mask) > 0.5
    onsets, r = _steps(swinging, dt, ref, mask, t_min)
    if last is not None:
        r = r[-(last + 1) :]
    out = np.full(6, np.nan)
    for j in np.flatnonzero(mask):
        t = onsets[j][(onsets[j] >= r[0] - 0.5 * dt) & (onsets[j] < r[-1] - 0.5 * dt)]
        if r.size < 2 or t.size == 0:
            continue
        k = np.clip(np.searchsorted(r, t + 0.5 * dt, side="right") - 1, 0, r.size - 2)
        out[j] = gait.circular_stats(np.mod((t - r[k]) / (r[k + 1] - r[k]), 1.0))[0]
    return out


def match(phases, periods, ref_phases, ref_period, *, leg_mask=None):
    """(n,) bool: which steps match a reference pattern (module doc).

    Args:
        phases: (n, 6) step phases; periods: (n,) s.
        ref_phases: (6,) reference phases (cycles); ref_period: () s.
        leg_mask: (6,) legs that must match (default: legs with a finite reference phase).
    """
    ref_phases = np.asarray(ref_phases, float)
    legs = np.isfinite(ref_phases) if leg_mask is None else np.asarray(leg_mask) > 0.5
    d = gait.circular_distance(np.asarray(phases)[:, legs], ref_phases[legs])
    phase_ok = np.all(np.nan_to_num(d, nan=1.0) <= PHASE_TOL, axis=1)
    period_ok = np.abs(np.asarray(periods) - ref_period) <= PERIOD_TOL * ref_period
    return phase_ok & period_ok


def mean_pattern(phases, periods):
    """Circular-mean phases (6,) and mean period () of a set of steps (NaN columns stay NaN)."""
    phases = np.asarray(phases, float)
    z = np.exp(2j * np.pi * phases)
    with np.errstate(invalid="ignore"):
        mean = np.mod(np.angle(np.mean(z, axis=0)) / (2 * np.pi), 1.0)
    mean[~np.all(np.isfinite(phases), axis=0)] = np.nan
    return mean, float(np.mean(periods)) if len(periods) else np.nan


def first_matching_step(ok: np.ndarray) -> int | None:
    """1-based index of the first step from which every step matches; None if the last fails."""
    ok = np.asarray(ok, bool)
    if ok.size == 0 or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return int(bad[-1] + 2) if bad.size else 1


def steps_to_convergence(swinging, dt, ref, *, leg_mask=None, t_min=0.0, local=False):
    """Steps of leg ``ref`` (from ``t_min`` s on) until the walk settles into its final pattern.

    Returns:
        dict with ``steps`` (1-based step from which every step matches the final pattern; None
        if the final pattern is not stable or there are fewer than ``N_FINAL + 1`` steps),
        ``stable`` (bool), ``n_steps``, ``final_phases`` (6,), ``final_period_s``; with
        ``local``, also ``local_steps`` (``first_self_consistent_step`` of the same steps).
    """
    mask = np.ones(6) if leg_mask is None else np.asarray(leg_mask, float)
    centre = rough_pattern(swinging, dt, ref, leg_mask=mask, last=N_FINAL, t_min=t_min)
    kw = {"leg_mask": mask, "t_min": t_min}
    _, periods, phases = step_patterns(swinging, dt, ref, centre, **kw)
    out = {"steps": None, "stable": False, "n_steps": int(periods.size)}
    if local:  # reported, not judged; off by default (a third more host time per record)
        out["local_steps"] = first_self_consistent_step(phases, periods, leg_mask=mask)
    out |= {"final_phases": np.full(6, np.nan), "final_period_s": np.nan}
    if periods.size < N_FINAL + 1:
        return out
    final, final_period = mean_pattern(phases[-N_FINAL:], periods[-N_FINAL:])
    ok = match(phases, periods, final, final_period, leg_mask=mask)
    out |= {"final_phases": final, "final_period_s": final_period}
    out["stable"] = bool(ok[-N_FINAL:].all())
    out["steps"] = first_matching_step(ok) if out["stable"] else None
    return out


def first_self_consistent_step(phases, periods, *, leg_mask=None, n_steps=LOCAL_STEPS):
    """First step (1-based) from which ``n_steps`` consecutive steps all match their own mean
    pattern (*local stability*, module doc); None if no such run of steps exists.

    Args:
        phases: (n, 6) step phases (cycles); periods: (n,) s (``step_patterns``).
        leg_mask: (6,) legs that must match (default: all).
    """
    mask = np.ones(6) if leg_mask is None else np.asarray(leg_mask, float)
    present = mask > 0.5
    for n in range(np.size(periods) - n_steps + 1):
        ph, per = phases[n : n + n_steps], periods[n : n + n_steps]
        if not np.all(np.isfinite(ph[:, present])):
            continue
        mean, mean_period = mean_pattern(ph, per)
        if match(ph, per, mean, mean_period, leg_mask=mask).all():
            return n + 1
    return None


def steps_to_recovery(swinging, reference, dt, leg, t_end, *, leg_mask=None):
    """Steps of the disturbed ``leg`` after the disturbance (ends at ``t_end`` s) until the
    pattern matches the undisturbed ``reference`` record's again (module doc).

    Returns:
        dict with ``steps`` (None if the last step still differs), ``n_steps`` after ``t_end``,
        ``ref_phases`` (6,), ``ref_period_s``, ``ref_stable`` (every reference step after
        ``t_end`` matches the reference mean) and ``deviation`` (n,) the largest per-leg phase
        distance (cycles) of each step from the reference pattern (0.5 where a leg's step is
        missing or doubled).
    """
    mask = np.ones(6) if leg_mask is None else np.asarray(leg_mask, float)
    centre = rough_pattern(reference, dt, leg, leg_mask=mask, t_min=t_end)
    kw = {"leg_mask": mask, "t_min": t_end}
    _, ref_periods, ref_phases = step_patterns(reference, dt, leg, centre, **kw)
    ref_mean, ref_period = mean_pattern(ref_phases, ref_periods)
    ref_ok = match(ref_phases, ref_periods, ref_mean, ref_period, leg_mask=mask)
    starts, periods, phases = step_patterns(swinging, dt, leg, ref_mean, **kw)
    ok = match(phases, periods, ref_mean, ref_period, leg_mask=mask)
    present = mask > 0.5
    dev = gait.circular_distance(phases[:, present], ref_mean[present])
    return {
        "steps": first_matching_step(ok),
        "n_steps": int(periods.size),
        "ref_phases": ref_mean,
        "ref_period_s": ref_period,
        "ref_stable": bool(ref_ok.all()),
        "deviation": np.max(np.nan_to_num(dev, nan=0.5), axis=1),
        "period_s": periods,
        "starts_s": starts,
    }
