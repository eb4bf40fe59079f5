"""Events of one swing record for the compiled gait summary (:mod:`gait_device`).

:func:`read` packs a (T, 6) record into 32-sample words (:mod:`walknet_jax.analysis.bitset`) and
reads the fixed-size event buffers: per leg the lift-offs (swing onsets) at or after the first
post-transient sample, per tripod group the episode starts (onsets of "some leg of the group in
swing") at or after it. :func:`queries` answers, in one batched gather, every question the metrics
ask of them (rank queries on the words: swing samples within a cycle, the next onset of another leg,
any-/all-in-swing samples within an episode), and :func:`middle` gives exact medians by bisection.
Definitions: :mod:`walknet_jax.analysis.gait`; sizing: :mod:`gait_device`.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax.analysis import bitset
from walknet_jax.legs import N_LEGS, TRIPOD_GROUPS

#: Hind, middle and front leg of the left and the right side (ipsilateral delays).
HIND, MID, FRONT = np.array([2, 5]), np.array([1, 4]), np.array([0, 3])
#: The delays: (name of their :func:`queries` entry, sender legs, receiver legs): 3-1, 3-2, 2-1.
DELAYS = (("hind_to_front", HIND, FRONT), ("hind_to_mid", HIND, MID), ("mid_to_front", MID, FRONT))


#: Rows of the packed words: lift-offs ≥ first per leg, swing per leg, per tripod group the
#: samples with any / all three legs in swing and the episode starts (any-swing onsets) ≥ first.
_UP, _SWING, _ANY, _ALL3, _EPISODE = np.arange(6), 6 + np.arange(6), [12, 13], [14, 15], [16, 17]


class Events(NamedTuple):
    """Packed words and event buffers of one run (positions are sample indices)."""

    words: jax.Array  # (18, W) uint32, rows _UP, _SWING, _ANY, _ALL3, _EPISODE
    excl: jax.Array  # (18, W) int32 prefix counts of the words (bitset.rank)
    up: jax.Array  # (6, M) lift-offs ≥ first, ascending, NO_EVENT past n_up (M = capacity)
    n_up: jax.Array  # (6,) number of lift-offs ≥ first (> M: overflow)
    episode: jax.Array  # (2, E) tripod-group episode starts ≥ first (E = episode capacity)
    n_episode: jax.Array  # (2,)
    ref_before: jax.Array  # () last L1 lift-off before first, −1 if none
    any_at_end: jax.Array  # (2,) bool: some leg of the group swings at the last sample
    group_present: jax.Array  # (2,) bool
    legs_down: jax.Array  # (7,) post-transient samples with 0..6 present legs in stance
    fits: jax.Array  # () bool: every onset of a present leg and complete group is in a buffer
    n_samples: int  # T (static)


def read(swinging, mask, first: int, capacity: int, episode_capacity: int) -> Events:
    """Pack a (T, 6) 0/1 record (absent legs, ``mask`` (6,) bool False, zeroed) and read its
    event buffers, onsets at or after sample ``first``: ``capacity`` slots per leg,
    ``episode_capacity`` per tripod group (each episode starts with an onset of one of its
    three legs, so 3 × capacity never overflows while the legs fit)."""
    n_t = swinging.shape[0]
    sw = jnp.where(mask[:, None], bitset.pack(swinging), np.uint32(0))  # (6, W); absent: 0
    edge_ok, post = bitset.span(n_t, 1, n_t), bitset.span(n_t, first, n_t)

    def rises(x):
        return x & ~bitset.previous(x) & edge_ok  # 0 → 1 at t ≥ 1

    any_sw = jnp.stack([sw[a] | sw[b] | sw[c] for a, b, c in TRIPOD_GROUPS])  # (2, W)
    all3 = jnp.stack([sw[a] & sw[b] & sw[c] for a, b, c in TRIPOD_GROUPS])
    words = jnp.concatenate([rises(sw) & post, sw, any_sw, all3, rises(any_sw) & post])
    excl = bitset.prefix(words)
    up, n_up = bitset.events(words[:6], excl[:6], capacity)  # rows _UP
    episode, n_episode = bitset.events(words[16:], excl[16:], episode_capacity)  # _EPISODE
    stats = _sample_stats(swinging, mask, first)
    fits = jnp.all(n_up <= capacity) & jnp.all((n_episode <= episode_capacity) | ~stats[2])
    return Events(words, excl, up, n_up, episode, n_episode, *stats, fits=fits, n_samples=n_t)


def _sample_stats(swinging, mask, first: int) -> tuple:
    """From the (T, 6) samples: the last L1 lift-off before ``first`` (−1: none), whether each
    tripod group has a leg in swing at the last sample, whether each group is complete, and the
    (7,) post-transient histogram of present legs in stance."""
    on = bitset.truth(swinging) & mask
    l1 = on[:first, 0]
    t = jnp.arange(1, l1.shape[0])
    ref_before = jnp.max(jnp.where(l1[1:] & ~l1[:-1], t, -1), initial=-1)
    at_end = groups(on[-1], jnp.any) if on.shape[0] else jnp.zeros(2, bool)
    down = jnp.sum(mask & ~on[first:], axis=1)  # (T − first,) present legs in stance
    hist = jnp.sum(down[:, None] == jnp.arange(N_LEGS + 1), axis=0, dtype=jnp.int32)
    return ref_before.astype(jnp.int32), at_end, groups(mask, jnp.all), hist


def pick(x, rows):
    """x[rows] for a static numpy index: slices and a stack (a gather would be a kernel)."""
    return jnp.stack([x[int(i)] for i in rows])


def groups(x, reduce):
    """(2,) ``reduce`` (jnp.any / jnp.all) of a (6,) leg vector over each tripod group."""
    return jnp.stack([reduce(pick(x, g)) for g in TRIPOD_GROUPS])


def _kth(values, valid, k, n_bits: int):
    """(R,) k-th smallest (0-based) valid value per row of (R, N) ints in [0, 2^n_bits)."""

    def step(_, lohi):
        lo, hi = lohi
        mid = (lo + hi) >> 1
        enough = jnp.sum(valid & (values <= mid[:, None]), axis=-1) >= k + 1
        return jnp.where(enough, lo, mid + 1), jnp.where(enough, mid, hi)

    lo = jnp.zeros(values.shape[0], jnp.int32)
    hi = jnp.full(values.shape[0], 2**n_bits - 1, jnp.int32)
    return jax.lax.fori_loop(0, n_bits, step, (lo, hi))[0]


def middle(values, valid, n_bits: int):
    """The two middle order statistics of each row's valid values (equal if their number is
    odd) and that number: ``(lo (R,), hi (R,), n (R,))``; the median is (lo + hi) / 2."""
    n = jnp.sum(valid, axis=-1)
    k = jnp.maximum(n - 1, 0) >> 1
    lo = _kth(values, valid, k, n_bits)
    n_le = jnp.sum(valid & (values <= lo[:, None]), axis=-1)
    above = jnp.where(valid & (values > lo[:, None]), values, 2**31 - 1).min(
        axis=-1, initial=2**31 - 1
    )
    return lo, jnp.where((n % 2 == 1) | (n_le >= k + 2), lo, above), n


def _batched(fn, queries: dict) -> dict:
    """Run ``fn(rows, t)`` once on all queries ``{name: (rows (R,) numpy, t (R, Q))}``
    concatenated (one gather instead of one per query) and split the result by name."""
    rows = [
        np.broadcast_to(np.asarray(r)[:, None], t.shape).reshape(-1) for r, t in queries.values()
    ]
    flat = fn(np.concatenate(rows), jnp.concatenate([t.reshape(-1) for _, t in queries.values()]))
    ends = np.cumsum([t.size for _, t in queries.values()])[:-1]
    parts = jnp.split(flat, ends)
    return {k: v.reshape(t.shape) for (k, (_, t)), v in zip(queries.items(), parts)}


def queries(ev: Events) -> dict:
    """Every rank the metrics need, in one batch: swing samples before each cycle's ends,
    the index in ``ev.up`` of the next lift-off of a receiver leg (delays) or of L1 (phases),
    and the any-/all-swing samples before each tripod-group episode's ends."""
    u0, u1, a = ev.up[:, :-1], ev.up[:, 1:], ev.episode
    a_next = jnp.pad(a[:, 1:], ((0, 0), (0, 1)), constant_values=bitset.NO_EVENT)
    end = jnp.minimum(a_next, ev.n_samples) - 1  # an episode lies in [a, end], its fall ≤ end
    hind, mid = pick(ev.up, HIND), pick(ev.up, MID)
    ranks = _batched(
        partial(bitset.rank, ev.words, ev.excl),
        {
            "swing_to_end": (_SWING, u1 - 1),
            "swing_to_start": (_SWING, u0 - 1),
            "hind_to_front": (_UP[FRONT], hind),
            "hind_to_mid": (_UP[MID], hind),
            "mid_to_front": (_UP[FRONT], mid),
            "to_ref": (_UP[np.zeros(6, int)], ev.up),
            "any_to_end": (_ANY, end),
            "any_to_start": (_ANY, a - 1),
            "all3_to_end": (_ALL3, end),
            "all3_to_start": (_ALL3, a - 1),
        },
    )
    lookup = partial(_lookup, ev)
    nxt = {name: (recv, ranks[name]) for name, _, recv in DELAYS}
    nxt |= {"ref_prev": (np.zeros(6, int), ranks["to_ref"] - 1)}
    nxt |= {"ref_next": (np.zeros(6, int), ranks["to_ref"])}
    pos = _batched(lookup, nxt)
    # Delay 3-1 via 2: the next front onset after the middle onset that follows the hind one.
    mid_index = jnp.clip(ranks["hind_to_mid"], 0, ev.up.shape[1] - 1)
    pos["chain"] = jnp.take_along_axis(pos["mid_to_front"], mid_index, axis=1)
    found = ranks["mid_to_front"] < pick(ev.n_up, FRONT)[:, None]
    ranks["chain_found"] = jnp.take_along_axis(found, mid_index, axis=1)
    return {"rank": ranks, "pos": pos, "end": end, "a_next": a_next}


def _lookup(ev: Events, legs, index):
    """``ev.up[legs, index]``, index clipped into the buffer (callers check it against n_up)."""
    m = ev.up.shape[1]
    return ev.up.reshape(-1)[jnp.asarray(legs) * m + jnp.clip(index, 0, m - 1)]
