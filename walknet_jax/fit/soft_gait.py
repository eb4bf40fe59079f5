"""Differentiable gait statistics of a soft swing record (DESIGN §6, §7): pure JAX, unjitted.

The input is a swing record ``s`` (T, 6) with values in [0, 1] (1 = swing), legs ``L1 L2 L3 R1 R2
R3``, sampled every ``dt`` s — the soft swing indicator of the relaxed controller or a hard 0/1
record. Every statistic is a smooth (almost everywhere) function of ``s``, so gradients flow
from the statistics back into the controller. On hard records they approximate the host-side
definitions of ``gait.py`` (tests give the tolerances); the estimators differ as follows:

- **Swing fraction / duty** = Hann-weighted time average of ``s`` / of ``1 − s`` per leg
  (``gait.py``: median over cycles of stance / period); the taper removes the jump that a
  plain mean makes when a swing crosses the window's edge.
- **Period** = 1 / dominant frequency of the swing signals: the power spectrum (Hann window,
  pooled over legs) on a fine frequency grid, peak refined by parabolic interpolation of the
  log power. A pulse train's fundamental always dominates its harmonics, so the peak is the step
  frequency. ``swing_s = swing fraction × period``, ``stance_s = duty × period``.
- **Phase vs L1** = argument of the first Fourier coefficient (at the step frequency) of each
  leg's *swing-onset density* ``relu(Δs)`` relative to L1's: the circular mean of swing-onset
  phases, as ``gait.py`` defines them. **Delays** a→b = period × ((φ_b − φ_a) mod 1), i.e. the
  time to the next receiver onset (ideal tripod: delay 3-1 = one period).
- **Legs-down fractions**: treating ``1 − s_k`` as independent stance probabilities, the
  Poisson-binomial distribution of the number of legs down per sample (exact for 0/1 records).
- **TCS**: per tripod group, Σ_t Π s / Σ_t (1 − Π(1 − s)), pooled over episodes.
- **Coupling efficacy** (Dürr 2005 style): p_obs = event-weighted fraction of sender events
  followed by a receiver swing onset within ``window``; p_shuf = the same for a uniformly random
  circular shift of the receiver onsets (computed exactly, the limit of ``gait.py``'s shuffles);
  efficacy = p_obs − p_shuf. :func:`duerr_efficacy` normalises this coupling strength by its
  theoretical maximum (Dürr's "efficacy"), for excitatory and inhibitory rules.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from walknet_jax.legs import LEG_NAMES, TRIPOD_GROUPS

Array = jax.Array
#: Ipsilateral (sender, receiver) pairs of delays 3-1, 3-2, 2-1, left and right (as gait.py).
DELAY_PAIRS = {"31": ((2, 0), (5, 3)), "32": ((2, 1), (5, 4)), "21": ((1, 0), (4, 3))}


def _is_hard(s: Array) -> Array:
    """() True when every value of the record is exactly 0 or 1 (a hard record)."""
    v = jax.lax.stop_gradient(s)
    return jnp.all((v == 0.0) | (v == 1.0))


def _event_density(s: Array, sign: float) -> Array:
    """(T, 6) density of the events where ``sign·Δs > 0`` (soft: ``relu(sign·Δs)``).

    On a hard record (a straight-through rollout, ``fit.straight``) the derivative of ``s`` is a
    sub-step shift of each event, which moves ``Δs`` by a dipole over the event's sample and the
    next; both halves belong to that event, so there the density keeps ``Δs``'s derivative on
    those two samples (an event moved earlier is one event, earlier) instead of ``relu``'s,
    which drops the half that lands on a sample with ``Δs = 0``.
    """
    d = sign * jnp.diff(s, axis=0)
    d = jnp.concatenate([jnp.zeros_like(s[:1]), d], axis=0)
    v = jax.lax.stop_gradient(d)
    event = v > 0.5
    near = event | jnp.concatenate([jnp.zeros_like(event[:1]), event[:-1]], axis=0)
    hard = jax.nn.relu(v) + jnp.where(near, d - v, 0.0)
    return jnp.where(_is_hard(s), hard, jax.nn.relu(d))


def onset_density(s: Array) -> Array:
    """(T, 6) soft swing-onset density ``relu(s_t − s_{t−1})`` (0 at t = 0); an onset at sample
    i of a hard record gives a 1 at row i, as ``gait.swing_onsets`` (hard records: see
    :func:`_event_density` for its derivative)."""
    return _event_density(s, 1.0)


def touchdown_density(s: Array) -> Array:
    """(T, 6) soft stance-onset density ``relu(s_{t−1} − s_t)``."""
    return _event_density(s, -1.0)


def swing_fraction(s: Array) -> Array:
    """(6,) fraction of time each leg swings (dimensionless), Hann-weighted over the record so
    that a swing entering or leaving the window changes it smoothly."""
    w = _hann(s.shape[0])
    return jnp.sum(w[:, None] * s, axis=0) / jnp.sum(w)


def _hann(n: int) -> Array:
    return 0.5 - 0.5 * jnp.cos(2 * jnp.pi * (jnp.arange(n) + 0.5) / n)


def fourier(x: Array, dt: float, freq: Array) -> Array:
    """Hann-windowed Fourier coefficients of the columns of ``x`` (T, C) at ``freq`` (F,) Hz.

    Returns:
        (F, C) complex coefficients (window-normalised, column means removed).
    """
    n = x.shape[0]
    w = _hann(n)
    xc = x - jnp.sum(w[:, None] * x, axis=0) / jnp.sum(w)
    t = jnp.arange(n) * dt
    basis = jnp.exp(-2j * jnp.pi * freq[:, None] * t[None, :]) * w[None, :]
    return basis @ xc.astype(jnp.complex64) / jnp.sum(w)


def step_frequency(
    s: Array, dt: float, f_range: tuple[float, float] | None = None, n_freq: int = 400
) -> Array:
    """Dominant step frequency of the swing signals, Hz (scalar).

    Args:
        s: (T, 6) swing record.
        dt: sample interval, s.
        f_range: (f_min, f_max) Hz searched; default (1.2 / span, 0.25 / dt), i.e. at least
            1.2 cycles in the record.
        n_freq: grid points (log-spaced) of the search.
    """
    span = s.shape[0] * dt
    lo, hi = f_range if f_range is not None else (1.2 / span, 0.25 / dt)
    freq = jnp.exp(jnp.linspace(math.log(lo), math.log(hi), n_freq))
    power = jnp.sum(jnp.abs(fourier(s, dt, freq)) ** 2, axis=1)
    logp = jnp.log(power + 1e-12)
    k = jnp.clip(jnp.argmax(logp), 1, n_freq - 2)
    a, b, c = logp[k - 1], logp[k], logp[k + 1]
    delta = 0.5 * (a - c) / jnp.where(jnp.abs(a - 2 * b + c) > 1e-12, a - 2 * b + c, -1e-12)
    logf = jnp.log(freq)
    step = logf[1] - logf[0]
    return jnp.exp(logf[k] + jnp.clip(delta, -0.5, 0.5) * step)


def onset_phases(s: Array, dt: float, freq: Array, ref: int = 0) -> tuple[Array, Array]:
    """Swing-onset phase of every leg relative to ``ref`` at step frequency ``freq``.

    Returns:
        phases (6,) in [0, 1) cycles (ref: 0) and their unit phasors (6,) complex — use the
        phasors in losses (``|z − z*|²`` is smooth across the 0/1 wrap).
    """
    c = fourier(onset_density(s), dt, jnp.reshape(freq, (1,)))[0]
    rel = c * jnp.conj(c[ref])
    z = jnp.conj(rel) / (jnp.abs(rel) + 1e-12)
    return jnp.mod(jnp.angle(z) / (2 * jnp.pi), 1.0), z


def legs_down_distribution(s: Array, leg_mask: Array | None = None) -> Array:
    """(T, 7) probability of 0..6 legs in stance per sample (Poisson-binomial over legs)."""
    p = 1.0 - s if leg_mask is None else (1.0 - s) * leg_mask[None, :]
    dist = jnp.zeros((s.shape[0], 7)).at[:, 0].set(1.0)
    for k in range(6):
        pk = p[:, k : k + 1]
        dist = dist * (1.0 - pk) + jnp.pad(dist[:, :-1], ((0, 0), (1, 0))) * pk
    return dist


def legs_down_fractions(s: Array, leg_mask: Array | None = None) -> Array:
    """(7,) fraction of time with at least n legs in stance, n = 0..6."""
    hist = jnp.mean(legs_down_distribution(s, leg_mask), axis=0)
    return jnp.cumsum(hist[::-1])[::-1]


def tcs(s: Array) -> Array:
    """Tripod coordination strength (pooled over episodes and both groups), scalar 0..1."""
    all3 = jnp.stack([jnp.prod(s[:, list(g)], axis=1) for g in TRIPOD_GROUPS])
    any_ = jnp.stack([1.0 - jnp.prod(1.0 - s[:, list(g)], axis=1) for g in TRIPOD_GROUPS])
    return jnp.sum(all3) / (jnp.sum(any_) + 1e-9)


def _window_counts(r: Array, lo: int, hi: int, circular: bool) -> Array:
    """(T,) Σ r[t+lo .. t+hi] (inclusive), zero-padded or circular."""
    n = r.shape[0]
    ext = jnp.concatenate([r, r, r]) if circular else jnp.concatenate([0 * r, r, 0 * r])
    c = jnp.concatenate([jnp.zeros(1), jnp.cumsum(ext)])
    t = jnp.arange(n) + n
    return c[t + hi + 1] - c[t + lo]


def _at_most_one(count: Array, hard: Array) -> Array:
    """``min(count, 1)``; on a hard record with the derivative of ``count`` where it is 0 or 1
    (an onset entering or leaving the window) and none where it is ≥ 2."""
    v = jax.lax.stop_gradient(count)
    return jnp.where(hard, jnp.where(v > 1.5, 1.0, count), jnp.minimum(count, 1.0))


def _hits(s: Array, dt: float, sender: int, receiver: int, window, sender_event: str):
    lo = math.ceil(window[0] / dt - 1e-6)
    hi = math.floor(window[1] / dt + 1e-6)
    dens = touchdown_density(s) if sender_event == "stance" else onset_density(s)
    ev = dens[:, sender]
    r = onset_density(s)[:, receiver]
    n = s.shape[0]
    t = jnp.arange(n)
    valid = ((t + lo >= 0) & (t + hi <= n - 1)).astype(s.dtype)
    hit = _at_most_one(_window_counts(r, lo, hi, False), _is_hard(s))
    p_obs = jnp.sum(ev * valid * hit) / (jnp.sum(ev * valid) + 1e-9)
    p_shuf = jnp.mean(_at_most_one(_window_counts(r, lo, hi, True), _is_hard(s)))
    return p_obs, p_shuf


def coupling_efficacy(
    s: Array,
    dt: float,
    sender: int,
    receiver: int,
    window: tuple[float, float] = (0.0, 0.3),
    sender_event: str = "stance",
) -> Array:
    """p_obs − p_shuf of sender→receiver (as ``gait.coupling_efficacy``), scalar in [−1, 1].

    Args:
        s: (T, 6) swing record; dt: sample interval (s).
        sender: leg index of the sender (``receiver``: of the receiver).
        receiver: leg index.
        window: (lo, hi) s after each sender event in which a receiver swing onset counts
            (lo may be negative: onsets before the event).
        sender_event: ``'stance'`` (sender touchdown) or ``'swing'`` (sender lift-off).
    """
    p_obs, p_shuf = _hits(s, dt, sender, receiver, window, sender_event)
    return p_obs - p_shuf


def duerr_efficacy(
    s: Array,
    dt: float,
    sender: int,
    receiver: int,
    window: tuple[float, float],
    sender_event: str,
    inhibitory: bool,
) -> Array:
    """Coupling strength divided by its theoretical maximum (Dürr 2005 "efficacy"), 0..1.

    Excitatory rules (2, 3): ``(p_obs − p_shuf) / (1 − p_shuf)`` (1: the receiver always starts a
    swing in the window). Inhibitory rule 1: ``(p_shuf − p_obs) / p_shuf`` (1: the receiver
    never starts a swing in the window, e.g. while the sender swings).
    """
    p_obs, p_shuf = _hits(s, dt, sender, receiver, window, sender_event)
    if inhibitory:
        return (p_shuf - p_obs) / (p_shuf + 1e-9)
    return (p_obs - p_shuf) / (1.0 - p_shuf + 1e-9)


def soft_summary(
    s: Array,
    dt: float,
    leg_mask: Array | None = None,
    f_range: tuple[float, float] | None = None,
) -> dict[str, Array]:
    """Differentiable DESIGN §6.1 statistics of one record (all legs present unless masked).

    Args:
        s: (T, 6) swing record in [0, 1]; dt: sample interval (s).
        leg_mask: (6,) presence (only the legs-down fractions use it).
        f_range: step-frequency search range, Hz (see :func:`step_frequency`).

    Returns:
        dict of scalars: ``period_s, swing_s, stance_s, duty, delay31_s, delay32_s, delay21_s,
        phase_L2 … phase_R3, tcs, frac_3down, frac_4down, frac_5down``; extras ``freq_hz``,
        ``swing_fraction`` (6,), ``phasor`` (6,) complex.
    """
    s = jnp.asarray(s, jnp.float32)
    freq = step_frequency(s, dt, f_range)
    period = 1.0 / freq
    frac = swing_fraction(s)
    phases, z = onset_phases(s, dt, freq)
    out = {
        "period_s": period,
        "swing_s": jnp.mean(frac) * period,
        "stance_s": (1.0 - jnp.mean(frac)) * period,
        "duty": 1.0 - jnp.mean(frac),
    }
    for which, pairs in DELAY_PAIRS.items():
        lags = [jnp.mod(phases[b] - phases[a], 1.0) for a, b in pairs]
        lags = [jnp.where(lag < 1e-3, 1.0, lag) for lag in lags]  # "strictly later" onset
        out[f"delay{which}_s"] = period * (lags[0] + lags[1]) / 2
    out |= {f"phase_{n}": phases[k] for k, n in enumerate(LEG_NAMES) if k}
    out["tcs"] = tcs(s)
    frac_down = legs_down_fractions(s, leg_mask)
    out |= {f"frac_{n}down": frac_down[n] for n in (3, 4, 5)}
    out |= {"freq_hz": freq, "swing_fraction": frac, "phasor": z}
    return out
