"""Gait summary of one run inside a compiled program (DESIGN §6, §6.1): jit/vmap-able JAX.

:func:`summarize` computes every column of :func:`walknet_jax.analysis.gait.summarize` (the numpy
reference, whose module doc holds the definitions) from the same inputs, with the same
semantics: medians pooled over legs and cycles, circular means of swing-onset phases relative
to L1, TCS episodes of the tripod groups, strictly-later ipsilateral delays and the delay 3-1
chained through the middle leg, the transient rule (statistics use events at or after
``transient`` s; a reference cycle may start before it), absent legs (zeroed, their metrics
NaN), ``standing`` when no cycle completes, NaN exactly where the reference gives NaN.

How (all shapes static, nothing branches on traced values):

- The (T, 6) swing record is packed into 32-sample words (:mod:`walknet_jax.analysis.bitset`): swing
  onsets, tripod-group "any leg" / "all three legs" in swing and their onsets are word logic.
- Event buffers of fixed size: per leg the lift-offs at or after the transient (``capacity``
  slots), per tripod group the episode starts (any-leg onsets) at or after it (3 × capacity:
  each starts with an onset of one of the group's legs).
- Everything else is a rank query on the words ("set samples up to t"): a cycle's swing
  duration is the number of swing samples between its lift-offs, a delay's receiver onset the
  next buffered onset after the sender's, an episode's length and all-three-in-swing time the
  any / all samples between its start and the next one. One batched gather answers them all.
- Medians are exact order statistics found by bisection over the integer sample counts
  (period, swing, stance, delays) or over the float32 bit patterns (duty): no sort.
- The legs-down histogram and the flags come straight from the samples.

Buffer sizing. A lift-off needs a stance sample before it, so a leg (or a tripod group) has
at most :func:`lossless_capacity` = ceil((T − first) / 2) onsets at or after the first
post-transient sample ``first``; buffers of that size lose nothing for any record of that
length. Work and memory grow with the capacity (lossless: 1,000 slots per leg for 3,000
samples after a 10-s transient at 100 Hz), so the default is :func:`default_capacity`: the
onsets of a leg stepping with a mean period of :data:`MIN_MEAN_PERIOD_S` = 0.25 s (81 slots
per leg and 243 per group for that record: 3.9 KB of int32 buffers per run besides the
record). A run with more onsets on a present leg is flagged (:data:`OVERFLOW`, returned by
:func:`summarize_flagged`) and gets NaN in every event-derived column (period, swing, stance,
duty, delays, phases, resultant lengths, pattern distances, TCS; ``gait_class_delay``
``undefined``); the legs-down fractions, ``n_steps``, ``gait_class``, speed, stability and
flags are counted from the samples and stay exact.

Precision: float columns are float32 (times from exact sample counts × dt; phases, duty and
TCS as ratios of sample counts), so they match the float64 reference to float32 rounding. Class
boundaries are decided on exact sample counts (legs-down fraction ≥ 0.95 as the float64 quotient
of one count; delay 3-1 / period against 1/2 and 5/6 exactly), whereas the reference decides an
exact tie by float64 rounding of its time differences (e.g. period 4 samples, delay 2: the
reference's ratio is 0.4999999999999996, "wave"; here exactly 1/2, "tetrapod").
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from walknet_jax.analysis import bitset, gait, gait_events
from walknet_jax.legs import LEG_NAMES, N_LEGS

#: The columns of :func:`gait.summarize`, in its order.
SUMMARY_COLUMNS: tuple[str, ...] = tuple(gait.summarize(np.zeros((1, N_LEGS)), 0.01))
#: Label of each int code of ``gait_class`` and ``gait_class_delay``.
GAIT_CLASSES: tuple[str, ...] = ("undefined", "standing", "irregular", "tripod", "tetrapod", "wave")
INT_COLUMNS = ("n_steps", "gait_class", "gait_class_delay")
BOOL_COLUMNS = ("fell", "diverged")
#: Key of the overflow flag in :func:`summarize_flagged` (True: events did not fit).
OVERFLOW = "events_overflow"
_CODE = {name: k for k, name in enumerate(GAIT_CLASSES)}


#: Shortest mean step period (s) the default buffers hold without overflow: 4 steps/s per leg.
MIN_MEAN_PERIOD_S = 0.25


def lossless_capacity(n_samples: int, dt: float, transient: float = gait.DEFAULT_TRANSIENT):
    """Most swing onsets one leg (or tripod group) can have at or after the transient: an
    onset needs a stance sample before it, so ceil((T − first) / 2) (at least 1)."""
    return max(math.ceil((n_samples - gait._first(transient, dt)) / 2), 1)


def default_capacity(n_samples: int, dt: float, transient: float = gait.DEFAULT_TRANSIENT):
    """Event slots per leg for :func:`summarize`'s default: onsets of a leg stepping with a
    mean period of :data:`MIN_MEAN_PERIOD_S` over the analysed samples, + 1, never more than
    :func:`lossless_capacity` (e.g. 81 for 3,000 samples at 100 Hz after a 10-s transient)."""
    analysed = (n_samples - gait._first(transient, dt)) * dt
    physical = math.ceil(analysed / MIN_MEAN_PERIOD_S - 1e-9) + 1
    return min(max(physical, 1), lossless_capacity(n_samples, dt, transient))


def _durations(ev: gait_events.Events, q: dict):
    """Per-cycle period, swing and stance (3, 6, M−1) samples and validity (6, M−1)."""
    ok = (jnp.arange(ev.up.shape[1] - 1)[None, :] + 1 < ev.n_up[:, None]) & ev.fits
    period = ev.up[:, 1:] - ev.up[:, :-1]
    swing = q["rank"]["swing_to_end"] - q["rank"]["swing_to_start"]  # swing samples [u0, u1)
    return jnp.stack([period, swing, period - swing]), ok


def _delay_spans(ev: gait_events.Events, q: dict):
    """Per-event delays 3-1, 3-2, 2-1 and 3-1 via 2, (4, 2, M) samples, and validity."""
    pick, rank, pos = gait_events.pick, q["rank"], q["pos"]
    sent = (jnp.arange(ev.up.shape[1])[None, :] < ev.n_up[:, None]) & ev.fits  # (6, M)
    spans, valid = [], []
    for name, send, recv in gait_events.DELAYS:
        spans.append(pos[name] - pick(ev.up, send))
        valid.append(pick(sent, send) & (rank[name] < pick(ev.n_up, recv)[:, None]))
    spans.append(pos["chain"] - pick(ev.up, gait_events.HIND))  # hind → middle → front onset
    valid.append(valid[1] & rank["chain_found"])
    return jnp.stack(spans), jnp.stack(valid)


def _pad_rows(x, n: int):
    """(R, ...) → (R, n): flattened per row and zero-padded to n columns."""
    x = x.reshape(x.shape[0], -1)
    return jnp.pad(x, ((0, 0), (0, n - x.shape[1])))


def _medians(ev: gait_events.Events, q: dict, dt: float) -> dict:
    """Period, swing, stance, duty and the four delays: medians pooled over legs (s)."""
    spans, ok = _durations(ev, q)
    delays, d_ok = _delay_spans(ev, q)
    n = max(spans[0].size, delays[0].size)
    values = jnp.concatenate([_pad_rows(spans, n), _pad_rows(delays, n)])  # (7, n) samples
    valid = jnp.concatenate([_pad_rows(jnp.broadcast_to(ok, spans.shape), n), _pad_rows(d_ok, n)])
    lo, hi, count = gait_events.middle(values, valid, max(ev.n_samples, 1).bit_length())
    med = jnp.where(count > 0, (lo + hi).astype(jnp.float32) * (dt / 2), jnp.nan)
    duty = jnp.where(ok, spans[2] / jnp.where(ok, spans[0], 1), 0.0).astype(jnp.float32)
    bits = jax.lax.bitcast_convert_type(duty, jnp.int32).reshape(1, -1)  # monotone for ≥ 0
    d_lo, d_hi, d_n = gait_events.middle(bits, ok.reshape(1, -1), 30)  # duty ≤ 1 < 2^30 bits
    as_float = partial(jax.lax.bitcast_convert_type, new_dtype=jnp.float32)
    names = ("period_s", "swing_s", "stance_s", "delay31_s", "delay32_s", "delay21_s")
    out = {k: med[i] for i, k in enumerate(names)} | {"delay31_chain_s": med[6]}
    out["duty"] = jnp.where(d_n[0] > 0, (as_float(d_lo[0]) + as_float(d_hi[0])) / 2, jnp.nan)
    return out | {"_twice_period": lo[0] + hi[0], "_twice_delay31": lo[3] + hi[3]}


def _phases(ev: gait_events.Events, q: dict) -> tuple:
    """(6,) circular mean swing-onset phase vs L1 (cycles, [0, 1)) and resultant length."""
    t, r = ev.up, q["rank"]["to_ref"]  # r: L1 lift-offs in [first, t]
    prev = jnp.where(r >= 1, q["pos"]["ref_prev"], ev.ref_before)
    nxt = q["pos"]["ref_next"]
    ok = (jnp.arange(t.shape[1])[None, :] < ev.n_up[:, None]) & (prev >= 0) & (r < ev.n_up[0])
    ok &= ev.fits
    phase = jnp.where(ok, (t - prev) / jnp.where(ok, nxt - prev, 1), 0.0).astype(jnp.float32)
    ang = 2 * np.pi * phase
    c = jnp.sum(jnp.where(ok, jnp.cos(ang), 0.0), axis=1)
    s = jnp.sum(jnp.where(ok, jnp.sin(ang), 0.0), axis=1)
    n = jnp.sum(ok, axis=1)
    mean = jnp.mod(jnp.arctan2(s, c) / (2 * np.pi), 1.0)
    mean = jnp.where(mean >= 1.0, 0.0, mean)  # a −0 angle rounded up to 1.0 in float32
    length = jnp.hypot(c, s) / jnp.maximum(n, 1)
    return jnp.where(n > 0, mean, jnp.nan), jnp.where(n > 0, length, jnp.nan)


def _tcs(ev: gait_events.Events, q: dict):
    """Mean TCS over the post-transient episodes of both complete tripod groups (NaN: none)."""
    r = q["rank"]
    complete = (q["a_next"] != bitset.NO_EVENT) | ~ev.any_at_end[:, None]  # not cut by the end
    ok = (jnp.arange(ev.episode.shape[1])[None, :] < ev.n_episode[:, None]) & complete
    ok &= ev.group_present[:, None] & ev.fits
    length = r["any_to_end"] - r["any_to_start"]
    together = r["all3_to_end"] - r["all3_to_start"]  # samples with all three legs in swing
    ratio = jnp.where(ok, together / jnp.where(ok, length, 1), 0.0)
    n = jnp.sum(ok)
    return jnp.where(n > 0, jnp.sum(ratio) / jnp.maximum(n, 1), jnp.nan).astype(jnp.float32)


#: Ideal swing-onset phase patterns (4, 6): tripod, the two tetrapods, wave (gait module).
_PATTERNS = np.stack([gait.TRIPOD_PATTERN, *gait.TETRAPOD_PATTERNS, gait.WAVE_PATTERN])


def _phase_columns(ev: gait_events.Events, q: dict) -> dict:
    """Mean phases and resultant lengths of L2..R3 and the distances to the ideal patterns:
    mean circular distance (cycles) over the legs with a defined phase, NaN if none."""
    mean, length = _phases(ev, q)
    d = jnp.mod(mean[None, 1:] - _PATTERNS[:, 1:].astype(np.float32), 1.0)  # (4, 5)
    d = jnp.minimum(d, 1.0 - d)
    ok = jnp.isfinite(d)
    dist = jnp.sum(jnp.where(ok, d, 0.0), axis=1) / jnp.sum(ok, axis=1)  # 0 / 0: NaN
    out = {f"phase_{n}": mean[k] for k, n in enumerate(LEG_NAMES) if k}
    out |= {f"phase_R_{n}": length[k] for k, n in enumerate(LEG_NAMES) if k}
    return out | {
        "tripod_distance": dist[0],
        "tetrapod_distance": jnp.minimum(dist[1], dist[2]),  # both NaN or both defined
        "wave_distance": dist[3],
    }


def _gait_threshold(n_post: int) -> int:
    """Fewest post-transient samples whose fraction of ``n_post`` is ≥ GAIT_FRACTION (float64,
    as the reference compares a fraction)."""
    k = max(math.floor(gait.GAIT_FRACTION * n_post) - 2, 0)
    while k / n_post < gait.GAIT_FRACTION:
        k += 1
    return k


def _legs_down_columns(ev: gait_events.Events, n_post: int, n_steps) -> dict:
    """Legs-down fractions, mean and the legs-down gait class (NaN/undefined: no samples)."""
    upper = np.arange(7)[None, :] >= np.arange(7)[:, None]
    at_least = jnp.sum(jnp.where(upper, ev.legs_down, 0), axis=1)  # (7,) samples, ≥ c legs
    if n_post == 0:
        nan = jnp.float32(jnp.nan)
        out = {f"frac_{c}down": nan for c in (3, 4, 5, 6)} | {"legs_down_mean": nan}
        return out | {"gait_class": jnp.int32(_CODE["undefined"])}
    frac = at_least.astype(jnp.float32) / n_post
    thr = _gait_threshold(n_post)
    code = jnp.where(at_least[3] >= thr, _CODE["tripod"], _CODE["irregular"])
    code = jnp.where(at_least[4] >= thr, _CODE["tetrapod"], code)
    code = jnp.where(at_least[5] >= thr, _CODE["wave"], code)
    mean = jnp.sum(ev.legs_down * jnp.arange(7)).astype(jnp.float32) / n_post
    return {f"frac_{c}down": frac[c] for c in (3, 4, 5, 6)} | {
        "legs_down_mean": mean,
        "gait_class": jnp.where(n_steps == 0, _CODE["standing"], code).astype(jnp.int32),
    }


def _delay_class(twice_delay31, twice_period, defined):
    """Seed-Fig. 6 region of (period, delay 3-1), exact on sample counts (module doc)."""
    code = jnp.where(2 * twice_delay31 < twice_period, _CODE["wave"], _CODE["tripod"])
    code = jnp.where(
        (code == _CODE["tripod"]) & (6 * twice_delay31 < 5 * twice_period), _CODE["tetrapod"], code
    )
    return jnp.where(defined, code, _CODE["undefined"]).astype(jnp.int32)


def _body_columns(dt: float, first: int, body_x, stability_margin, fell, diverged) -> dict:
    """Speed (m/s), stability-margin statistics (m, fraction) and the fell/diverged flags."""
    nan = jnp.float32(jnp.nan)
    out = {"speed_mps": nan, "stability_min_m": nan, "stability_mean_m": nan}
    out |= {"frac_unstable": nan}
    if body_x is not None:
        x = jnp.asarray(body_x, jnp.float32)[first:]
        if x.shape[0] >= 2:
            out["speed_mps"] = (x[-1] - x[0]) / jnp.float32((x.shape[0] - 1) * dt)
    if stability_margin is not None:
        sm = jnp.asarray(stability_margin, jnp.float32)[first:]
        ok = jnp.isfinite(sm)
        n = jnp.sum(ok)
        some = n > 0
        out["stability_min_m"] = jnp.where(some, jnp.min(jnp.where(ok, sm, jnp.inf)), nan)
        out["stability_mean_m"] = jnp.where(some, jnp.sum(jnp.where(ok, sm, 0.0)) / n, nan)
        out["frac_unstable"] = jnp.where(some, jnp.sum(ok & (sm < 0)) / n, nan)
    flag = lambda v: jnp.any(jnp.asarray(v) != 0)
    out["fell"] = flag(False if fell is None else fell)
    out["diverged"] = flag(False if diverged is None else diverged)
    return out


def _dtype(column: str):
    return (
        jnp.bool_ if column in BOOL_COLUMNS else jnp.int32 if column in INT_COLUMNS else jnp.float32
    )


def summarize(
    swinging,
    dt,
    *,
    leg_mask=None,
    body_x=None,
    stability_margin=None,
    fell=None,
    diverged=None,
    transient=gait.DEFAULT_TRANSIENT,
    capacity=None,
    flag: bool = False,
) -> dict:
    """One run's DESIGN §6.1 summary, the columns of :func:`gait.summarize`, in JAX.

    Pure and unjitted: callers ``jit``/``vmap`` it (``dt``, ``transient``, ``capacity``
    static).

    Args:
        swinging: (T, 6) 0/1 swing record (bool, uint8 or float; 1 = swing), legs L1..R3.
        dt: sample interval, s (Python float).
        leg_mask: (6,) presence, 0/1 (absent legs never swing; their metrics are NaN).
        body_x: (T,) world forward position, m. stability_margin: (T,) m (< 0 unstable).
        fell: (T,) or () flag; diverged: () flag.
        transient: s discarded before statistics (Python float).
        capacity: event slots per leg and tripod group (None: :func:`default_capacity`;
            :func:`lossless_capacity` never overflows; module doc).
        flag: also return :data:`OVERFLOW` (see :func:`summarize_flagged`).

    Returns:
        dict of 0-d arrays keyed by :data:`SUMMARY_COLUMNS`: float32 (s, m, m/s, cycles,
        fractions; NaN where undefined), int32 ``n_steps`` and the codes ``gait_class``,
        ``gait_class_delay`` (labels :data:`GAIT_CLASSES`), bool ``fell``, ``diverged``.
    """
    sw = jnp.asarray(swinging)
    if sw.ndim != 2 or sw.shape[1] != N_LEGS:
        raise ValueError(f"swinging must have shape (T, 6), got {sw.shape}")
    n_t, first = sw.shape[0], gait._first(transient, dt)
    cap = default_capacity(n_t, dt, transient) if capacity is None else int(capacity)
    if cap < 1:
        raise ValueError(f"capacity must be ≥ 1 event per leg, got {capacity}")
    mask = jnp.ones(N_LEGS, bool) if leg_mask is None else jnp.asarray(leg_mask) > 0.5
    ev = gait_events.read(sw, mask, first, cap, min(3 * cap, lossless_capacity(n_t, dt, transient)))
    q = gait_events.queries(ev)
    out = _medians(ev, q, dt) | _phase_columns(ev, q)
    out["tcs"] = _tcs(ev, q)
    n_steps = jnp.sum(jnp.maximum(ev.n_up - 1, 0)).astype(jnp.int32)
    out |= _legs_down_columns(ev, n_t - first if n_t > first else 0, n_steps)
    out |= _body_columns(dt, first, body_x, stability_margin, fell, diverged)
    defined = jnp.isfinite(out["delay31_s"]) & jnp.isfinite(out["period_s"])
    out["gait_class_delay"] = _delay_class(out["_twice_delay31"], out["_twice_period"], defined)
    out["n_steps"] = n_steps
    cols = {k: out[k].astype(_dtype(k)) for k in SUMMARY_COLUMNS}
    return (cols | {OVERFLOW: ~ev.fits}) if flag else cols


def summarize_flagged(swinging, dt, **kw) -> dict:
    """:func:`summarize` (same arguments) plus the :data:`OVERFLOW` flag: () bool, True when
    a present leg had more onsets than ``capacity`` (its event columns are then NaN)."""
    return summarize(swinging, dt, **kw, flag=True)


@partial(jax.jit, static_argnames=("dt", "transient", "capacity", "batch_size"))
def summarize_runs(
    swinging, dt, *, transient=gait.DEFAULT_TRANSIENT, capacity=None, batch_size=None, **per_run
) -> dict:
    """:func:`summarize_flagged` over runs, jitted: (B, T, 6) records and the per-run keywords
    of :func:`summarize` with a leading run axis (``leg_mask`` (B, 6) or (6,), ``body_x`` and
    ``stability_margin`` (B, T), ``fell`` (B, T) or (B,), ``diverged`` (B,); None: left out)
    → dict of (B,) arrays. ``batch_size`` runs at a time are vectorised (``lax.map``; None:
    all at once)."""
    n = swinging.shape[0]
    args = {k: v for k, v in per_run.items() if v is not None}
    if "leg_mask" in args:
        args["leg_mask"] = jnp.broadcast_to(args["leg_mask"], (n, N_LEGS))
    kw = {"transient": transient, "capacity": capacity}

    def one(a):
        return summarize_flagged(a["swinging"], dt, **{k: a[k] for k in args}, **kw)

    return jax.lax.map(one, {"swinging": swinging} | args, batch_size=batch_size or n)


def to_frame(rows: dict) -> pd.DataFrame:
    """Batched device output (dict of (B,) arrays) → DataFrame with :func:`gait.summarize`'s
    columns and dtypes (float64, bool, int64 ``n_steps``, gait-class labels), index ``run``."""
    labels = np.array(GAIT_CLASSES, dtype=object)
    data = {}
    for col in SUMMARY_COLUMNS:
        v = np.asarray(rows[col])
        if col in ("gait_class", "gait_class_delay"):
            data[col] = labels[v.astype(int)]
        elif col in BOOL_COLUMNS:
            data[col] = v.astype(bool)
        else:
            data[col] = v.astype(np.int64 if col == "n_steps" else np.float64)
    return pd.DataFrame(data).rename_axis("run")
