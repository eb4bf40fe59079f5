"""Gait analysis of stance/swing records (DESIGN §6, §6.1): host-side numpy, one run at a time.

A record is ``swinging`` (T, 6) of 0/1 (1 = leg in swing), sampled every ``dt`` s, legs in the
order ``L1 L2 L3 R1 R2 R3``. Sample ``i`` is at time ``i * dt``. Amputated legs are given by a
presence mask ``leg_mask`` (6,) of 0/1; their column is forced to "never swings" and every metric
that involves them is NaN. Summary statistics use only events at or after ``transient`` s.

Definitions (all times in s, phases in cycles, 0..1):

- Swing onset = rising edge 0→1 at sample ``i`` (time ``i*dt``); stance onset = falling edge.
  A record that starts in swing has no onset at sample 0.
- Step cycle = lift-off → touchdown → next lift-off of one leg; period, swing, stance and duty
  (stance / period) come only from complete cycles whose first lift-off is ≥ ``transient``.
- Delay a-b = time from a swing onset of leg a to the next (strictly later) swing onset of the
  ipsilateral leg b; delay 3-1 of an ideal tripod is therefore one period, as in seed Fig. 6.
- Phase of leg k = (t_k − t_ref,prev) / (period of the reference cycle containing t_k), ref = L1.
- Gait class from legs down (seed Sect. 1, "at any time"): ``wave`` if ≥ 5 legs are in stance
  for ≥ ``GAIT_FRACTION`` (95 %) of the time, else ``tetrapod`` for ≥ 4, ``tripod`` for ≥ 3,
  else ``irregular``; ``standing`` when no step cycle completes, ``undefined`` if no samples.
- TCS episode: a maximal run of samples in which at least one leg of a tripod group swings (so
  swings that overlap, or follow back-to-back, chain into one episode). Episode TCS = samples
  with all three legs swinging / samples of the run (first lift-off to last touchdown). Runs
  touching the record's ends or starting before ``transient`` are dropped; TCS is the mean over
  episodes of both groups (a group with an absent leg is skipped).
- Coupling efficacy (Dürr 2005 style): p_obs = fraction of sender events (touchdowns by default)
  followed by ≥ 1 receiver swing onset within ``window`` s; p_shuf = the same after circularly
  shifting the receiver's onset train by uniform random offsets (fixed seed) within the analysed
  span; efficacy = p_obs − mean(p_shuf), in [−1, 1].
"""

from __future__ import annotations

from itertools import permutations

import numpy as np
import pandas as pd

from walknet_jax.legs import LEG_NAMES, N_LEGS, TRIPOD_GROUPS, leg_index

DEFAULT_TRANSIENT = 10.0
GAIT_FRACTION = 0.95
#: Delay 3-1 / period boundaries of the seed-Fig. 6 regions: wave < 1/2 ≤ tetrapod < 5/6 ≤ tripod,
#: midway between the ideal ratios 1/3 (6-leg wave), 2/3 (tetrapod) and 1 (tripod).
WAVE_MAX_RATIO = 0.5
TETRAPOD_MAX_RATIO = 5.0 / 6.0
#: Ideal swing-onset phases relative to L1 (order L1 L2 L3 R1 R2 R3), cycles.
TRIPOD_PATTERN = np.array([0.0, 0.5, 0.0, 0.5, 0.0, 0.5])
#: Two mirror tetrapods: ipsilateral back-to-front wave of 1/3 cycle, right side ±1/3 cycle.
TETRAPOD_PATTERNS = (
    np.array([0.0, 2 / 3, 1 / 3, 1 / 3, 0.0, 2 / 3]),  # pairs L1+R2, L3+R1, L2+R3
    np.array([0.0, 2 / 3, 1 / 3, 2 / 3, 1 / 3, 0.0]),  # pairs L1+R3, L3+R2, L2+R1
)
#: Ideal 6-leg wave (Wilson 1966): ipsilateral offset 1/6 back-to-front, sides in antiphase.
WAVE_PATTERN = np.array([0.0, 5 / 6, 2 / 3, 0.5, 1 / 3, 1 / 6])
#: Ipsilateral (sender, receiver) leg pairs of each delay, left and right side.
DELAY_PAIRS = {"31": ((2, 0), (5, 3)), "32": ((2, 1), (5, 4)), "21": ((1, 0), (4, 3))}


def _prep(swinging, leg_mask=None) -> tuple[np.ndarray, np.ndarray]:
    """(T, 6) record and (6,) mask → bool swing array with absent legs zeroed, bool mask."""
    sw = np.asarray(swinging, dtype=float)
    if sw.ndim != 2 or sw.shape[1] != N_LEGS:
        raise ValueError(f"swinging must have shape (T, 6), got {sw.shape}")
    mask = np.ones(N_LEGS, bool) if leg_mask is None else np.asarray(leg_mask, float) > 0.5
    return (sw > 0.5) & mask[None, :], mask


def _leg(leg) -> int:
    return leg_index(leg) if isinstance(leg, str) else int(leg)


def _edges(sw: np.ndarray, sign: int) -> list[np.ndarray]:
    d = np.diff(sw.astype(np.int8), axis=0)
    return [np.flatnonzero(d[:, k] == sign) + 1 for k in range(sw.shape[1])]


def _first(transient: float, dt: float) -> int:
    """Index of the first sample at or after ``transient`` s."""
    return max(int(np.ceil(transient / dt - 1e-9)), 0)


def _runs(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) sample indices of the runs of True in a 1-D bool array."""
    d = np.diff(np.concatenate([[0], x.astype(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def swing_onsets(swinging, dt: float, *, leg_mask=None) -> list[np.ndarray]:
    """Swing-onset (lift-off) times per leg.

    Args:
        swinging: (T, 6) 0/1 swing record; dt: sample interval (s); leg_mask: (6,) presence.

    Returns:
        List of 6 ascending arrays of onset times (s), rising edges 0→1; empty for absent legs.
    """
    sw, _ = _prep(swinging, leg_mask)
    return [i * dt for i in _edges(sw, 1)]


def stance_onsets(swinging, dt: float, *, leg_mask=None) -> list[np.ndarray]:
    """Stance-onset (touchdown) times per leg: falling edges 1→0, list of 6 arrays (s)."""
    sw, _ = _prep(swinging, leg_mask)
    return [i * dt for i in _edges(sw, -1)]


def step_cycles(swinging, dt, *, leg_mask=None, transient=DEFAULT_TRANSIENT) -> list[np.ndarray]:
    """Complete step cycles per leg whose lift-off is at or after ``transient``.

    Returns:
        List of 6 arrays (n_k, 3): lift-off, touchdown and next lift-off times (s).
    """
    sw, _ = _prep(swinging, leg_mask)
    out = []
    for up, down in zip(_edges(sw, 1), _edges(sw, -1)):
        up = up[up >= _first(transient, dt)]
        td = down[np.searchsorted(down, up[:-1], side="right")]  # a fall lies between two rises
        out.append(np.stack([up[:-1], td, up[1:]], axis=1) * dt)
    return out


def step_periods(swinging, dt, **kw) -> list[np.ndarray]:
    """Step periods (s) per leg, lift-off to next lift-off; ``kw`` as :func:`step_cycles`."""
    return [c[:, 2] - c[:, 0] for c in step_cycles(swinging, dt, **kw)]


def swing_durations(swinging, dt, **kw) -> list[np.ndarray]:
    """Swing durations (s) per leg, lift-off to touchdown, complete cycles only."""
    return [c[:, 1] - c[:, 0] for c in step_cycles(swinging, dt, **kw)]


def stance_durations(swinging, dt, **kw) -> list[np.ndarray]:
    """Stance durations (s) per leg, touchdown to next lift-off, complete cycles only."""
    return [c[:, 2] - c[:, 1] for c in step_cycles(swinging, dt, **kw)]


def duty_factors(swinging, dt, **kw) -> list[np.ndarray]:
    """Duty factor (stance / period, dimensionless) per leg and complete cycle."""
    return [(c[:, 2] - c[:, 1]) / (c[:, 2] - c[:, 0]) for c in step_cycles(swinging, dt, **kw)]


def delays(swinging, dt, sender, receiver, *, via=(), leg_mask=None, transient=DEFAULT_TRANSIENT):
    """Delay from each swing onset of ``sender`` (≥ transient) to the next receiver swing onset.

    Args:
        swinging: (T, 6) record; dt: sample interval (s); sender, receiver: index or ``'L3'``.
        via: legs to pass through first (``via=('L2',)``: hind onset → next middle onset →
            next front onset), which follows the metachronal wave and so keeps a jittered
            tripod's delay 3-1 near one period instead of splitting it between ~0 and ~period.

    Returns:
        (n,) delays (s), one per sender onset followed by a receiver onset; empty if absent.
    """
    on = _edges(_prep(swinging, leg_mask)[0], 1)  # sample indices: exact arithmetic
    start = t = on[_leg(sender)][on[_leg(sender)] >= _first(transient, dt)]
    for leg in [*np.atleast_1d(via), receiver]:
        nxt = on[_leg(leg)]
        j = np.searchsorted(nxt, t, side="right")  # strictly later
        start, t = start[j < nxt.size], nxt[j[j < nxt.size]]
    return (t - start) * dt


def pooled_delays(swinging, dt, which="31", *, chain=False, **kw) -> np.ndarray:
    """Ipsilateral delay ``'31'`` (hind→front), ``'32'`` or ``'21'``, both sides pooled (s);
    ``chain=True`` routes delay 3-1 through the middle leg (see :func:`delays`)."""
    via = [(a - 1,) if chain and which == "31" else () for a, _ in DELAY_PAIRS[which]]
    pairs = zip(DELAY_PAIRS[which], via)
    return np.concatenate([delays(swinging, dt, a, b, via=v, **kw) for (a, b), v in pairs])


def relative_phases(swinging, dt, *, ref=0, leg_mask=None, transient=DEFAULT_TRANSIENT):
    """Swing-onset phase of every leg relative to the reference leg's step cycle.

    Returns:
        List of 6 arrays of phases in [0, 1) (cycles), one per onset at or after ``transient``
        that lies inside a complete reference cycle; all empty if the reference leg is absent.
    """
    on = _edges(_prep(swinging, leg_mask)[0], 1)  # sample indices: exact ratios
    r = on[_leg(ref)]
    out = []
    for t in on:
        t = t[t >= _first(transient, dt)]
        j = np.searchsorted(r, t, side="right") - 1
        ok = (j >= 0) & (j + 1 < r.size)
        j, t = j[ok], t[ok]
        out.append(np.mod((t - r[j]) / (r[j + 1] - r[j]), 1.0))
    return out


def circular_stats(phases) -> tuple[float, float]:
    """Circular mean phase in [0, 1) and resultant length in [0, 1]; NaNs if no phases."""
    p = np.asarray(phases, float)
    if p.size == 0:
        return float("nan"), float("nan")
    z = np.mean(np.exp(2j * np.pi * p))
    return float(np.mod(np.angle(z) / (2 * np.pi), 1.0)), float(np.abs(z))


def circular_distance(a, b):
    """Shortest distance between phases on the unit circle (cycles, 0..0.5); broadcasts."""
    d = np.mod(np.asarray(a, float) - np.asarray(b, float), 1.0)
    return np.minimum(d, 1.0 - d)


def pattern_distance(mean_phases, pattern) -> float:
    """Mean circular distance (cycles, 0..0.5) of legs L2..R3 to an ideal phase pattern.

    Legs with NaN phase (absent, or no steps) are ignored; NaN if none is defined.
    """
    d = circular_distance(np.asarray(mean_phases, float)[1:], np.asarray(pattern)[1:])
    return float(np.nanmean(d)) if np.isfinite(d).any() else float("nan")


def legs_down(swinging, *, leg_mask=None) -> np.ndarray:
    """(T,) number of legs in stance (present and not swinging) per sample."""
    sw, mask = _prep(swinging, leg_mask)
    return (mask[None, :] & ~sw).sum(axis=1)


def legs_down_histogram(swinging, dt, *, leg_mask=None, transient=DEFAULT_TRANSIENT):
    """(7,) fraction of the post-transient time with 0..6 legs in stance (NaN if no samples)."""
    n = legs_down(swinging, leg_mask=leg_mask)[_first(transient, dt) :]
    if n.size == 0:
        return np.full(N_LEGS + 1, np.nan)
    return np.bincount(n, minlength=N_LEGS + 1) / n.size


def gait_class(frac_3down, frac_4down, frac_5down, *, n_steps=None, threshold=GAIT_FRACTION):
    """Gait label from legs-down fractions: wave / tetrapod / tripod / irregular (module doc)."""
    f = (frac_5down, frac_4down, frac_3down)
    if not np.isfinite(f).all():
        return "undefined"
    names = ("wave", "tetrapod", "tripod")
    best = next((n for n, x in zip(names, f) if x >= threshold), "irregular")
    return "standing" if n_steps == 0 else best


def gait_from_delay_ratio(delay31_s, period_s) -> str:
    """Seed-Fig. 6 region of a (period, delay 3-1) point: wave / tetrapod / tripod / undefined."""
    r = delay31_s / period_s if period_s > 0 else float("nan")
    if not np.isfinite(r):
        return "undefined"
    return "wave" if r < WAVE_MAX_RATIO else "tetrapod" if r < TETRAPOD_MAX_RATIO else "tripod"


def tcs_episodes(swinging, dt, *, leg_mask=None, transient=DEFAULT_TRANSIENT) -> np.ndarray:
    """Tripod coordination strength per swing episode of the tripod groups (module doc).

    Returns:
        (n, 4) rows ``(group 0|1, start s, end s, tcs)``; groups with an absent leg are skipped.
    """
    sw, mask = _prep(swinging, leg_mask)
    rows = []
    for g, legs in enumerate(TRIPOD_GROUPS):
        if not mask[list(legs)].all():
            continue
        grp = sw[:, list(legs)]
        all3 = np.concatenate([[0], np.cumsum(grp.all(axis=1))])
        for a, b in zip(*_runs(grp.any(axis=1))):
            if a == 0 or b == sw.shape[0] or a < _first(transient, dt):
                continue
            rows.append((g, a * dt, b * dt, (all3[b] - all3[a]) / (b - a)))
    return np.asarray(rows, float).reshape(-1, 4)


def tcs(swinging, dt, *, leg_mask=None, transient=DEFAULT_TRANSIENT) -> float:
    """Mean TCS over episodes (1 = ideal tripod, 0 = group legs never swing together); NaN if
    there is no episode or no complete tripod group."""
    ep = tcs_episodes(swinging, dt, leg_mask=leg_mask, transient=transient)
    return float(ep[:, 3].mean()) if ep.size else float("nan")


def coupling_efficacy(
    swinging,
    dt,
    sender,
    receiver,
    *,
    window=(0.0, 0.3),
    sender_event="stance",
    n_shuffle=100,
    seed=0,
    leg_mask=None,
    transient=DEFAULT_TRANSIENT,
) -> float:
    """Coupling efficacy of sender→receiver: observed minus shuffled swing likelihood.

    Args:
        swinging: (T, 6) record; dt: sample interval (s); sender, receiver: index or name.
        window: (lo, hi) s after each sender event in which a receiver swing onset counts.
        sender_event: ``'stance'`` (sender touchdown) or ``'swing'`` (sender lift-off).
        n_shuffle: number of random circular shifts of the receiver's onset train.
        seed: seed of the shift generator (fixed → reproducible).

    Returns:
        p_obs − mean p_shuf in [−1, 1]; NaN if a leg is absent or there is no usable event.
    """
    if sender_event not in ("stance", "swing"):
        raise ValueError(f"sender_event must be 'stance' or 'swing', got {sender_event!r}")
    s, r = _leg(sender), _leg(receiver)
    _, mask = _prep(swinging, leg_mask)
    ev = (stance_onsets if sender_event == "stance" else swing_onsets)(swinging, dt)[s]
    t0, t1 = transient, (np.shape(swinging)[0] - 1) * dt
    ev = ev[(ev >= t0 - 1e-9) & (ev + window[1] <= t1 + 1e-9)]
    if not (mask[s] and mask[r]) or ev.size == 0 or t1 <= t0:
        return float("nan")
    rec = swing_onsets(swinging, dt)[r]
    rec = rec[rec >= t0 - 1e-9]
    shifts = np.random.default_rng(seed).uniform(0.0, t1 - t0, n_shuffle)
    trains = np.concatenate(
        [rec[None, :], t0 + np.mod(rec[None, :] - t0 + shifts[:, None], t1 - t0)]
    )
    lag = trains[:, None, :] - ev[None, :, None]  # (1 + n_shuffle, n_events, n_onsets)
    hit = ((lag >= window[0] - 1e-9) & (lag <= window[1] + 1e-9)).any(axis=2).mean(axis=1)
    return float(hit[0] - hit[1:].mean())


def coupling_matrix(swinging, dt, **kw) -> np.ndarray:
    """(6, 6) coupling efficacy indexed ``[sender, receiver]`` (NaN diagonal); ``kw`` as
    :func:`coupling_efficacy`."""
    m = np.full((N_LEGS, N_LEGS), np.nan)
    for s, r in permutations(range(N_LEGS), 2):
        m[s, r] = coupling_efficacy(swinging, dt, s, r, **kw)
    return m


def body_speed(body_x, dt, *, transient=DEFAULT_TRANSIENT) -> float:
    """Mean forward speed (m/s) from the (T,) world x position (m) after the transient."""
    x = np.asarray(body_x, float)[_first(transient, dt) :]
    return float((x[-1] - x[0]) / ((x.size - 1) * dt)) if x.size >= 2 else float("nan")


def _median(arrays) -> float:
    a = np.concatenate([np.asarray(x, float) for x in arrays]) if arrays else np.zeros(0)
    return float(np.median(a)) if a.size else float("nan")


def summarize(
    swinging,
    dt,
    *,
    leg_mask=None,
    body_x=None,
    stability_margin=None,
    fell=None,
    diverged=False,
    transient=DEFAULT_TRANSIENT,
) -> dict:
    """Per-run summary: the DESIGN §6.1 record columns plus extras. Never raises on degenerate
    records (no steps, all stance, too short): undefined values are NaN.

    Args:
        swinging: (T, 6) 0/1 swing record; dt: sample interval (s).
        leg_mask: (6,) presence mask; body_x: (T,) world forward position (m);
        stability_margin: (T,) static stability margin (m, < 0 unstable).
        fell: (T,) or scalar bool; diverged: bool; transient: s discarded before statistics.

    Returns:
        dict: ``period_s, swing_s, stance_s, duty`` and ``delay31_s, delay32_s, delay21_s``
        (medians pooled over legs/sides and cycles), ``phase_L2 … phase_R3`` (circular means vs
        L1), ``tcs, frac_3down, frac_4down, frac_5down, speed_mps, fell, diverged``; extras
        ``phase_R_*`` (resultant lengths), ``tripod/tetrapod/wave_distance`` (cycles),
        ``gait_class, gait_class_delay, n_steps, delay31_chain_s, frac_6down, legs_down_mean, stability_min_m,
        stability_mean_m, frac_unstable``.
    """
    kw = {"leg_mask": leg_mask, "transient": transient}
    cyc = [c for c in step_cycles(swinging, dt, **kw) if c.size]
    out = {
        "period_s": _median([c[:, 2] - c[:, 0] for c in cyc]),
        "swing_s": _median([c[:, 1] - c[:, 0] for c in cyc]),
        "stance_s": _median([c[:, 2] - c[:, 1] for c in cyc]),
        "duty": _median([(c[:, 2] - c[:, 1]) / (c[:, 2] - c[:, 0]) for c in cyc]),
    }
    for which in DELAY_PAIRS:
        out[f"delay{which}_s"] = _median([pooled_delays(swinging, dt, which, **kw)])
    chain31 = _median([pooled_delays(swinging, dt, "31", chain=True, **kw)])
    stats = [circular_stats(p) for p in relative_phases(swinging, dt, **kw)]
    mean_phase = np.array([m for m, _ in stats])
    out |= {f"phase_{n}": mean_phase[k] for k, n in enumerate(LEG_NAMES) if k}
    out["tcs"] = tcs(swinging, dt, **kw)
    hist = legs_down_histogram(swinging, dt, **kw)
    for n in (3, 4, 5):
        out[f"frac_{n}down"] = float(hist[n:].sum()) if np.isfinite(hist).all() else float("nan")
    out["speed_mps"] = body_speed(body_x, dt, transient=transient) if body_x is not None else np.nan
    out["fell"] = bool(np.any(np.asarray(fell))) if fell is not None else False
    out["diverged"] = bool(np.any(np.asarray(diverged)))
    # extras
    out |= {f"phase_R_{n}": stats[k][1] for k, n in enumerate(LEG_NAMES) if k}
    out["tripod_distance"] = pattern_distance(mean_phase, TRIPOD_PATTERN)
    tetra = [pattern_distance(mean_phase, p) for p in TETRAPOD_PATTERNS]
    out["tetrapod_distance"] = float(np.nanmin(tetra)) if np.isfinite(tetra).any() else np.nan
    out["wave_distance"] = pattern_distance(mean_phase, WAVE_PATTERN)
    out["n_steps"] = int(sum(c.shape[0] for c in cyc))
    fr = [out[f"frac_{n}down"] for n in (3, 4, 5)]
    out["gait_class"] = gait_class(*fr, n_steps=out["n_steps"])
    out["gait_class_delay"] = gait_from_delay_ratio(out["delay31_s"], out["period_s"])
    out["delay31_chain_s"] = chain31
    out["frac_6down"] = float(hist[6])
    out["legs_down_mean"] = float(np.dot(hist, np.arange(N_LEGS + 1)))
    sm = np.asarray([] if stability_margin is None else stability_margin, float)
    sm = sm[_first(transient, dt) :]
    sm = sm[np.isfinite(sm)]
    vals = (sm.min(), sm.mean(), (sm < 0).mean()) if sm.size else (np.nan,) * 3
    for key, v in zip(("stability_min_m", "stability_mean_m", "frac_unstable"), vals):
        out[key] = float(v)
    return {k: (float(v) if isinstance(v, np.floating) else v) for k, v in out.items()}


def summarize_batch(
    swinging, dt, *, leg_mask=None, diverged=None, transient=DEFAULT_TRANSIENT, **per_run
) -> pd.DataFrame:
    """:func:`summarize` over a batch of runs.

    Args:
        swinging: (B, T, 6) records; dt: sample interval (s).
        leg_mask: (6,) shared or (B, 6) per-run presence mask; diverged: (B,) bool.
        **per_run: ``body_x``, ``stability_margin`` (B, T) and ``fell`` (B, T) or (B,), split
            along the run axis and passed to :func:`summarize`.

    Returns:
        DataFrame with one row per run (index ``run`` = 0..B−1) and the summary columns.
    """
    sw = np.asarray(swinging)
    if sw.ndim != 3:
        raise ValueError(f"swinging must have shape (B, T, 6), got {sw.shape}")
    n = sw.shape[0]
    mask = np.broadcast_to(np.ones(N_LEGS) if leg_mask is None else leg_mask, (n, N_LEGS))
    div = np.broadcast_to(np.asarray(False if diverged is None else diverged, bool), (n,))
    per = {k: np.asarray(v) for k, v in per_run.items() if v is not None}
    rows = []
    for b in range(n):
        one = {k: v[b] for k, v in per.items()} | {"transient": transient}
        rows.append(summarize(sw[b], dt, leg_mask=mask[b], diverged=div[b], **one))
    return pd.DataFrame(rows).rename_axis("run")
