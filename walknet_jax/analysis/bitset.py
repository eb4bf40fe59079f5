"""Bit-packed 0/1 time series for compiled event analysis (used by :mod:`gait_device`).

A row of ``T`` samples is stored as ``W = ceil(T / 32)`` uint32 words: bit ``b`` of word ``w``
is sample ``t = 32 w + b``; samples ``t ≥ T`` are 0. Edge detection, masks and logic over legs
are then word-wide bitwise operations, and the two questions an event analysis asks are cheap:

- ``rank(t)``: how many set bits lie at positions ≤ t (word prefix count + one popcount);
- ``select(j)``: where is the j-th set bit (binary search over the word prefix counts, then
  a 5-step search inside the word),

so the first ``M`` events of a row come out as a sorted, fixed-size buffer of positions
without a cumulative sum or a sort over the ``T`` samples (both are slow on CPU under ``vmap``).

Every function works on rows ``(R, W)`` with per-row queries ``(R, Q)``; all shapes are static
and nothing branches on traced values.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
from jax import lax

WORD = 32
#: Position given to the unused slots of an event buffer (beyond any sample index).
NO_EVENT = 2**30
_ALL = np.uint32(0xFFFFFFFF)


def n_words(n_samples: int) -> int:
    """Words needed for ``n_samples`` samples (at least one, so that T = 0 still has a shape)."""
    return max(math.ceil(n_samples / WORD), 1)


def truth(bits) -> jnp.ndarray:
    """0/1 samples as bool: float > 0.5 (NaN → False, as the numpy reference), else ≠ 0."""
    x = jnp.asarray(bits)
    return x > 0.5 if jnp.issubdtype(x.dtype, jnp.floating) else x != 0


def pack(bits) -> jnp.ndarray:
    """(T, R) time-major 0/1 (bool, int or float > 0.5) → (R, W) uint32 words."""
    x = truth(bits)
    t, r = x.shape
    w = n_words(t)
    x = jnp.pad(x, ((0, w * WORD - t), (0, 0))).reshape(w, WORD, r).astype(jnp.uint32)
    shift = jnp.arange(WORD, dtype=jnp.uint32)[None, :, None]
    return jnp.sum(x << shift, axis=1, dtype=jnp.uint32).T


def span(n_samples: int, lo: int, hi: int) -> np.ndarray:
    """(W,) constant words with the bits of the samples ``lo ≤ t < hi`` set (t < n_samples)."""
    t = np.arange(n_words(n_samples) * WORD)
    on = (t >= lo) & (t < min(hi, n_samples))
    return (
        (on.reshape(-1, WORD).astype(np.uint64) << np.arange(WORD, dtype=np.uint64))
        .sum(axis=1)
        .astype(np.uint32)
    )


def previous(words) -> jnp.ndarray:
    """Words of x(t − 1) (x(−1) = 0): each bit moves one sample later, carrying across words."""
    carry = jnp.pad(words[..., :-1] >> 31, [(0, 0)] * (words.ndim - 1) + [(1, 0)])
    return (words << 1) | carry


def popcount(words) -> jnp.ndarray:
    """Set bits per word, int32."""
    return lax.population_count(words).astype(jnp.int32)


def prefix(words) -> jnp.ndarray:
    """(R, W) exclusive prefix count: set bits in the words before each word, int32.

    A triangular matrix product in float32 at full precision, exact below 2^24 set bits.
    """
    w = words.shape[-1]
    upper = np.triu(np.ones((w, w), np.float32), 1)  # [v, w] = 1 where v < w
    counts = popcount(words).astype(jnp.float32)
    return jnp.matmul(counts, upper, precision=lax.Precision.HIGHEST).astype(jnp.int32)


def rank(words, excl, rows, t) -> jnp.ndarray:
    """Set bits at positions ≤ t of row ``rows`` (broadcast with t): (R, W) words and their
    :func:`prefix`, int32 t → int32 of t's shape. ``t < 0`` gives 0; ``t`` past the end the total.
    """
    n_w = words.shape[-1]
    tc = jnp.clip(t, -1, WORD * n_w - 1)
    flat = jnp.asarray(rows) * n_w + jnp.clip(tc >> 5, 0, n_w - 1)
    below = _ALL >> (WORD - 1 - (tc & 31)).astype(jnp.uint32)  # bits 0..t%32
    r = excl.reshape(-1)[flat] + popcount(words.reshape(-1)[flat] & below)
    return jnp.where(tc < 0, 0, r)


def _in_word(x, r) -> jnp.ndarray:
    """Bit index of the r-th (0-based) set bit of each uint32 ``x`` (r < popcount(x))."""
    pos = jnp.zeros_like(r)
    for width in (16, 8, 4, 2, 1):
        low = popcount(x & np.uint32((1 << width) - 1))
        go = r >= low
        r = jnp.where(go, r - low, r)
        x = jnp.where(go, x >> np.uint32(width), x)
        pos = jnp.where(go, pos + width, pos)
    return pos


def select(words, excl, j) -> jnp.ndarray:
    """Position of the j-th (0-based) set bit per row: (R, W), (R, W), (R, Q) → (R, Q) int32.

    Ranks at or beyond the row total give :data:`NO_EVENT`.
    """
    w_count = words.shape[-1]
    incl = excl + popcount(words)

    def halve(_, lohi):  # binary search for the first word with incl > j
        lo, hi = lohi
        mid = (lo + hi) >> 1
        go = jnp.take_along_axis(incl, jnp.minimum(mid, w_count - 1), -1, mode="clip") <= j
        return jnp.where(go, mid + 1, lo), jnp.where(go, hi, mid)

    start = (jnp.zeros_like(j), jnp.full_like(j, w_count))
    w = jnp.minimum(
        lax.fori_loop(0, math.ceil(math.log2(w_count + 1)), halve, start)[0], w_count - 1
    )
    r = j - jnp.take_along_axis(excl, w, axis=-1, mode="clip")
    pos = WORD * w + _in_word(jnp.take_along_axis(words, w, axis=-1, mode="clip"), r)
    return jnp.where(j < incl[..., -1:], pos, NO_EVENT)


def events(words, excl, capacity: int):
    """The first ``capacity`` set positions of each row, ascending: (R, W) words and their
    :func:`prefix` → ``(positions (R, capacity) int32, count (R,) int32)``. Unused slots hold
    :data:`NO_EVENT`; ``count`` is the row's full number of set bits (> capacity: overflow)."""
    j = jnp.broadcast_to(jnp.arange(capacity, dtype=jnp.int32), words.shape[:-1] + (capacity,))
    return select(words, excl, j), excl[..., -1] + popcount(words[..., -1])


def last(words) -> jnp.ndarray:
    """Highest set position per row (R, W) → (R,) int32, −1 for an empty row."""
    top = WORD - 1 - lax.clz(words).astype(jnp.int32) + WORD * jnp.arange(words.shape[-1])
    return jnp.max(jnp.where(words != 0, top, -1), axis=-1)


def count_planes(planes) -> tuple:
    """Bitwise sum of 6 bit-planes (6, W): per sample the number of set rows, as 3 bit-planes
    (weights 1, 2, 4), by two full adders and a half adder (carry-save, no per-sample loop)."""

    def full_add(a, b, c):
        return a ^ b ^ c, (a & b) | (c & (a ^ b))

    s_a, c_a = full_add(planes[0], planes[1], planes[2])
    s_b, c_b = full_add(planes[3], planes[4], planes[5])
    bit1, bit2 = full_add(c_a, c_b, s_a & s_b)
    return s_a ^ s_b, bit1, bit2


def equals(count_bits: tuple, value: int) -> jnp.ndarray:
    """Words with the bits set where the 3-plane count of :func:`count_planes` equals ``value``."""
    out = jnp.full_like(count_bits[0], _ALL)
    for k, plane in enumerate(count_bits):
        out &= plane if (value >> k) & 1 else ~plane
    return out
