"""The compiled gait summary (gait_device) against the numpy reference (gait.summarize).

One record length for every case (8 s at 100 Hz, 2-s transient) so that each configuration of
the device summary compiles once per module: real kinematic rollouts of four presets (walking,
standing at 0 m/s, single and double amputations, diverged runs) plus synthetic records (ideal
and jittered gaits, standing, all swing, amputated, too short, one leg never swinging, starts in
swing, events exactly at the transient, random Markov swing trains).

Tolerances (float32 device vs float64 reference): times, duty, fractions and speeds are formed
from exact integer sample counts and rounded to float32 once or twice, so they agree to 1e-6
relative (≥ 8 float32 ulps). Sums over up to a few hundred events (TCS, resultant lengths,
stability mean) agree to 1e-6 absolute. A circular mean phase is the angle of a resultant of
length R, whose rounding error (≤ 1e-6) turns into an angle error of ≤ 1e-6 / R: phases are
compared as circular distance × R ≤ 2e-6 (for R → 0 the mean phase is undefined in any
precision), pattern distances within the mean of those bounds over the legs. Integers, flags and
NaN-ness are exact. Gait labels are exact except at exact ties (legs-down fraction = 0.95,
delay 3-1 / period = 1/2 or 5/6): the device decides ties on exact counts, the reference by
float64 rounding of its time differences; those records are counted and the device's label
checked against the exact rule.
"""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from walknet_jax.analysis import gait
from walknet_jax.analysis import gait_device as gd
from walknet_jax.sweep import engine as E
from walknet_jax.sweep.spec import Axis, SweepSpec

DT, TRANSIENT, DURATION = 0.01, 2.0, 8.0
T = round(DURATION / DT)
FIRST = round(TRANSIENT / DT)
PRESETS = ("seed2013", "hector2021", "tuned", "tuned_coupled")
TIMES = ("period_s", "swing_s", "stance_s", "duty", "delay31_s", "delay32_s", "delay21_s")
RELATIVE = TIMES + ("delay31_chain_s", "frac_3down", "frac_4down", "frac_5down", "frac_6down")
RELATIVE += ("legs_down_mean", "stability_min_m")
ABSOLUTE = ("tcs", "frac_unstable") + tuple(f"phase_R_{n}" for n in gait.LEG_NAMES[1:])
PHASES = tuple(f"phase_{n}" for n in gait.LEG_NAMES[1:])
DISTANCES = ("tripod_distance", "tetrapod_distance", "wave_distance")
EXACT = ("n_steps", "fell", "diverged")
CHUNK = 48


def ideal(phases, period, swing, offset=0):
    """(T, 6) record: leg k swings ``swing`` samples from every sample ≡ phase_k·period."""
    i = np.arange(T)[:, None] - offset
    off = np.round(np.asarray(phases) * period).astype(int)[None, :]
    return (np.mod(i - off, period) < swing).astype(np.uint8)


def markov(rng, n):
    """(n, T, 6) random swing trains: per leg and record its own lift / touch-down rates."""
    p_up, p_down = rng.uniform(0.004, 0.5, (2, n, 6))
    state = rng.integers(0, 2, (n, 6)).astype(bool)
    out = np.zeros((n, T, 6), np.uint8)
    for t, u in enumerate(rng.random((T, n, 6))):
        state = np.where(state, u >= p_down, u < p_up)
        out[:, t] = state
    return out


def special_records():
    """(swinging, mask) pairs of the degenerate and boundary cases."""
    full, out = np.ones(6), []
    tripod = ideal(gait.TRIPOD_PATTERN, 50, 25)
    for period, swing in ((20, 9), (37, 12), (64, 30), (100, 50), (150, 40)):
        for pattern in (gait.TRIPOD_PATTERN, gait.TETRAPOD_PATTERNS[1], gait.WAVE_PATTERN):
            out.append((ideal(pattern, period, swing), full))
    jitter = np.random.default_rng(7)
    for _ in range(6):
        sw = tripod.copy()
        for k in range(6):
            sw[:, k] = np.roll(sw[:, k], jitter.integers(-6, 7))
        out.append((sw, full))
    for mask_legs in ([], [1], [0], [5], [1, 5], [0, 3], [2, 4], [0, 1, 2, 3, 4]):
        mask = full.copy()
        mask[mask_legs] = 0
        out += [(np.zeros((T, 6), np.uint8), mask), (tripod, mask)]  # mask zeroes the record
        out.append((tripod * mask.astype(np.uint8), mask))
    out.append((np.ones((T, 6), np.uint8), full))  # always in swing
    for k in range(6):  # one leg never swings (present)
        sw = tripod.copy()
        sw[:, k] = 0
        out.append((sw, full))
    once = np.zeros((T, 6), np.uint8)
    once[300:330] = 1  # one swing each after the transient: no complete cycle
    before = np.zeros((T, 6), np.uint8)
    before[: FIRST - 20] = ideal(gait.TRIPOD_PATTERN, 40, 20)[: FIRST - 20]  # steps end early
    out += [(once, full), (before, full)]
    for offset in (0, 10, 25, 37):  # starts in swing for some legs
        out.append((ideal(gait.TRIPOD_PATTERN, 50, 30, offset=offset), full))
    for shift in (-2, -1, 0, 1, 2):  # onsets, touchdowns and episodes at the transient
        a = ideal(gait.TRIPOD_PATTERN, 50, 20, offset=FIRST + shift)
        b = ideal(gait.TRIPOD_PATTERN, 50, 20, offset=FIRST + shift - 20)  # touchdown at it
        out += [(a, full), (b, full)]
    late = tripod.copy()
    late[-7:] = 1  # the last episode is cut by the record's end
    out.append((late, full))
    return out


def synthetic(rng):
    """All synthetic records as batch arrays, with body x, stability margins, flags."""
    special = special_records()
    random = markov(rng, 800)
    n = len(special) + len(random)
    masks = np.concatenate([np.stack([m for _, m in special]), rng.random((800, 6)) > 0.12])
    margin = rng.normal(0.02, 0.03, (n, T))
    margin[rng.random((n, T)) < 0.02] = np.nan
    return {
        "swinging": np.concatenate([np.stack([s for s, _ in special]), random]),
        "leg_mask": masks.astype(np.uint8),
        "body_x": np.cumsum(rng.normal(0.003, 0.002, (n, T)), axis=1),
        "stability_margin": margin,
        "fell": rng.random(n) < 0.1,
        "diverged": rng.random(n) < 0.05,
    }


def rollouts():
    """Kinematic runs of four presets (velocity × mask × start posture) and diverged runs."""
    base = {"duration": DURATION, "transient": TRANSIENT, "seeds": 2, "pose_stride": 10}
    specs = [
        SweepSpec(
            name=p,
            preset=p,
            velocities=[0.0, 0.1, 0.3, 0.5],
            masks=["", "L2", "R3", "L2+R3", "L1", "R1+L3"],
            **base,
        )
        for p in PRESETS
    ]
    heights = (0.2, float("nan"), 0.22, float("nan"), 0.18, 0.2, float("nan"), 0.25)
    specs.append(
        SweepSpec(
            name="nan",
            **base | {"seeds": 1},
            velocities=[],
            sampling="list",
            axes=[Axis("velocity", (0.1, 0.2, 0.3, 0.4) * 2), Axis("stance.body_height", heights)],
            allow_nonfinite=True,
        )
    )
    parts = []
    for spec in specs:
        out = E.run_in_memory(spec, chunk_size=CHUNK)
        parts.append(
            {
                "swinging": out["swinging"],
                "leg_mask": spec.plan().masks.astype(np.uint8),
                "body_x": out["body_x"],
                "stability_margin": out["stability_margin"],
                "fell": out["fell"],
                "diverged": out["diverged"],
            }
        )
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def numpy_rows(batch) -> list[dict]:
    """The reference's summary of every record of a batch, as dicts."""
    kw = {k: v for k, v in batch.items() if k != "swinging"}
    return gait.summarize_batch(batch["swinging"], DT, transient=TRANSIENT, **kw).to_dict("records")


@pytest.fixture(scope="module")
def real():
    return rollouts()


@pytest.fixture(scope="module")
def records(real):
    syn = synthetic(np.random.default_rng(0))
    return {k: np.concatenate([real[k], syn[k]]) for k in real}


@pytest.fixture(scope="module")
def reference(records):
    return numpy_rows(records)


@pytest.fixture(scope="module")
def lossless(records):
    """Device summaries with lossless buffers (one compile), numpy arrays."""
    cap = gd.lossless_capacity(T, DT, TRANSIENT)
    kw = {k: jnp.asarray(v) for k, v in records.items() if k != "swinging"}
    out = gd.summarize_runs(
        jnp.asarray(records["swinging"]), DT, **kw, transient=TRANSIENT, capacity=cap
    )
    return jax.tree.map(np.asarray, out)


def _ties(ref: dict) -> tuple[bool, bool]:
    """Is the reference's legs-down class / delay class at an exact boundary (a tie)?"""
    fr = [ref[f"frac_{c}down"] for c in (3, 4, 5)]
    down_tie = any(abs(f - gait.GAIT_FRACTION) < 1e-12 for f in fr)
    r = ref["delay31_s"] / ref["period_s"] if ref["period_s"] > 0 else np.nan
    delay_tie = bool(np.isfinite(r)) and min(abs(r - 0.5), abs(r - 5 / 6)) < 1e-9
    return down_tie, delay_tie


def _exact_classes(ref: dict) -> tuple[str, str]:
    """The reference's two labels with its fractions and ratio rounded to 1e-12 / 1e-9, i.e.
    exact ties decided by the definitions (≥ 0.95; wave < 1/2 ≤ tetrapod < 5/6 ≤ tripod)."""
    fr = {c: round(ref[f"frac_{c}down"], 12) for c in (3, 4, 5)}
    down = next(
        (g for g, c in (("wave", 5), ("tetrapod", 4), ("tripod", 3)) if fr[c] >= 0.95), "irregular"
    )
    down = "standing" if ref["n_steps"] == 0 else down
    r = round(ref["delay31_s"] / ref["period_s"], 9) if ref["period_s"] > 0 else np.nan
    delay = "wave" if r < 0.5 else "tetrapod" if r < round(5 / 6, 9) else "tripod"
    return down, delay


def _within(d: dict, r: dict, k: str, tol: float) -> bool:
    return bool(np.isnan(r[k]) or abs(d[k] - r[k]) <= tol)


def _numbers(d: dict, r: dict) -> list:
    """Float, integer and flag columns of one run beyond the module doc's tolerances."""
    bad = [
        k
        for k in gd.SUMMARY_COLUMNS
        if isinstance(r[k], float) and np.isnan(d[k]) != np.isnan(r[k])
    ]
    bad += [k for k in EXACT if d[k] != r[k]]
    bad += [k for k in RELATIVE if not _within(d, r, k, 1e-6 * abs(r[k]) + 1e-9)]
    bad += [k for k in ABSOLUTE if not _within(d, r, k, 1e-6)]
    if not _within(d, r, "stability_mean_m", 1e-6 * (1 + r["_margin"])):
        bad.append("stability_mean_m")
    if not _within(d, r, "speed_mps", 1e-6 * abs(r["speed_mps"]) + 4 * 2**-24 * r["_x_scale"]):
        bad.append("speed_mps")
    tol = []
    for k in PHASES:
        length = r[k.replace("phase_", "phase_R_")]
        tol.append(min(0.5, 2e-6 / length) if np.isfinite(length) and length > 0 else 0.5)
        if np.isfinite(r[k]) and gait.circular_distance(d[k], r[k]) > tol[-1]:
            bad.append(k)
    return bad + [k for k in DISTANCES if not _within(d, r, k, float(np.mean(tol)) + 1e-6)]


def mismatches(dev: dict, ref: list, rows) -> tuple[list, int]:
    """(disagreements (run, column, device, numpy) beyond the tolerances, exact ties)."""
    bad, ties = [], 0
    labels = np.asarray(gd.GAIT_CLASSES)
    for i in rows:
        r, d = ref[i], {k: dev[k][i] for k in gd.SUMMARY_COLUMNS}
        bad += [(i, k, d[k], r[k]) for k in _numbers(d, r)]
        down_tie, delay_tie = _ties(r)
        ties += down_tie or delay_tie
        exact = _exact_classes(r)
        for j, k in enumerate(("gait_class", "gait_class_delay")):
            want = exact[j] if (down_tie, delay_tie)[j] else r[k]
            if labels[d[k]] != want:
                bad.append((i, k, labels[d[k]], r[k]))
    return bad, ties


def _annotate(reference, records):
    """Attach each record's input scales (speed and stability tolerances) to its reference."""
    for i, r in enumerate(reference):
        x = np.asarray(records["body_x"][i], float)[FIRST:]
        r["_x_scale"] = float(np.max(np.abs(x)) / ((x.size - 1) * DT)) if x.size > 1 else 0.0
        r["_margin"] = float(np.nanmax(np.abs(records["stability_margin"][i][FIRST:]), initial=0))
    return reference


def test_columns_dtypes_and_shapes():
    assert gd.SUMMARY_COLUMNS == tuple(gait.summarize(np.zeros((10, 6)), DT))
    labels = {"wave", "tetrapod", "tripod", "irregular", "standing", "undefined"}
    assert set(gd.GAIT_CLASSES) == labels
    record, x = jax.ShapeDtypeStruct((T, 6), jnp.uint8), jax.ShapeDtypeStruct((T,), jnp.float32)
    plain = partial(gd.summarize, dt=DT, transient=TRANSIENT)
    for out in (
        jax.eval_shape(plain, record),
        jax.eval_shape(lambda s, b: plain(s, body_x=b, stability_margin=b, fell=True), record, x),
    ):
        assert set(out) == set(gd.SUMMARY_COLUMNS)  # (a traced dict comes back key-sorted)
        for k, v in out.items():
            want = bool if k in gd.BOOL_COLUMNS else np.int32 if k in gd.INT_COLUMNS else np.float32
            assert v.shape == () and v.dtype == want, k
    with pytest.raises(ValueError, match=r"shape \(T, 6\)"):
        gd.summarize(np.zeros((10, 5)), DT)


@pytest.mark.slow
def test_device_summary_equals_numpy_on_varied_records(records, reference, lossless):
    n = records["swinging"].shape[0]
    assert n >= 1000
    ref = _annotate(reference, records)
    bad, ties = mismatches(lossless, ref, range(n))
    assert not bad, f"{len(bad)} disagreements, first: {bad[:8]}"
    assert not lossless[gd.OVERFLOW].any()  # lossless buffers never overflow
    assert {r["gait_class"] for r in ref} >= {"wave", "tetrapod", "tripod", "irregular", "standing"}
    assert {r["gait_class_delay"] for r in ref} >= {"wave", "tetrapod", "tripod", "undefined"}
    assert sum(r["diverged"] for r in ref[: CHUNK * 5]) >= 3  # real diverged runs
    assert sum(np.isnan(r["period_s"]) for r in ref) >= 20  # standing / too short
    assert ties < n / 10  # mostly random trains whose periods are a few samples


def test_real_rollouts_walk_and_agree_in_gait_class(real, reference):
    n = real["swinging"].shape[0]
    walking = [r for r in reference[:n] if r["n_steps"] > 0 and not r["diverged"]]
    assert len(walking) >= 100 and {r["gait_class"] for r in walking} & {"tripod", "tetrapod"}


def test_default_capacity_engine_call_and_overflow(records, reference):
    """The engine's pattern (jit of vmap, default buffers, per-sample fell) agrees on the real
    rollouts; fast random trains overflow the default buffers: NaN in every event column, the
    flag set, the columns counted from the words still exact."""
    n_real = CHUNK * 4 + 8
    fast = np.random.default_rng(3).random((16, T, 6)) < 0.5  # ~150 onsets per leg
    sw = np.concatenate([records["swinging"][:n_real], fast.astype(np.uint8)])
    ref = reference[:n_real] + numpy_rows(
        {
            "swinging": sw[n_real:],
            "leg_mask": np.ones((16, 6)),
            "body_x": records["body_x"][-16:],
            "stability_margin": records["stability_margin"][-16:],
            "fell": np.zeros((16, T), bool),
            "diverged": np.zeros(16, bool),
        }
    )
    masks = np.concatenate([records["leg_mask"][:n_real], np.ones((16, 6), np.uint8)])
    fell = np.zeros((n_real + 16, T), bool)
    fell[:n_real] = records["fell"][:n_real, None]
    rows = np.r_[:n_real, len(reference) - 16 : len(reference)]
    f = jax.jit(jax.vmap(partial(gd.summarize_flagged, dt=DT, transient=TRANSIENT)))
    out = f(
        sw,
        leg_mask=masks,
        body_x=records["body_x"][rows],
        stability_margin=records["stability_margin"][rows],
        fell=fell,
        diverged=records["diverged"][rows] & (np.arange(rows.size) < n_real),
    )
    out = jax.tree.map(np.asarray, out)
    assert not out[gd.OVERFLOW][:n_real].any() and out[gd.OVERFLOW][n_real:].all()
    ref = _annotate(ref, {k: records[k][rows] for k in ("body_x", "stability_margin")})
    bad, _ = mismatches(out, ref, range(n_real))
    assert not bad, bad[:8]
    counted = ("n_steps", "frac_3down", "frac_5down", "legs_down_mean", "speed_mps")
    for i in range(n_real, n_real + 16):
        assert all(np.isnan(out[k][i]) for k in TIMES + PHASES + DISTANCES + ("tcs",))
        assert gd.GAIT_CLASSES[out["gait_class_delay"][i]] == "undefined"
        assert gd.GAIT_CLASSES[out["gait_class"][i]] == ref[i]["gait_class"]
        for k in counted:
            assert out[k][i] == pytest.approx(ref[i][k], rel=1e-6), k


def test_to_frame_matches_the_numpy_table(records, lossless):
    rows = np.r_[:5, 300:305]
    want = gait.summarize_batch(
        records["swinging"][rows],
        DT,
        leg_mask=records["leg_mask"][rows],
        diverged=records["diverged"][rows],
        transient=TRANSIENT,
        body_x=records["body_x"][rows],
        stability_margin=records["stability_margin"][rows],
        fell=records["fell"][rows],
    )
    got = gd.to_frame({k: v[rows] for k, v in lossless.items()})
    assert list(got.columns) == list(want.columns) and got.index.name == "run"
    assert (got.dtypes == want.dtypes).all()
    for col in ("gait_class", "gait_class_delay", "n_steps", "fell", "diverged"):
        assert got[col].tolist() == want[col].tolist(), col
    plain = [c for c in got.columns if got[c].dtype == float and not c.startswith("phase_")]
    pd.testing.assert_frame_equal(got[plain], want[plain], rtol=1e-5, atol=1e-6)


def test_record_shorter_than_the_transient():
    """No post-transient sample: every statistic NaN, gait classes undefined, flags kept."""
    n_t = FIRST - 50
    sw = np.stack([ideal(gait.TRIPOD_PATTERN, 20, 10)[:n_t], np.zeros((n_t, 6), np.uint8)])
    batch = {"swinging": sw, "leg_mask": np.ones((2, 6)), "fell": np.array([True, False])}
    out = gd.summarize_runs(
        sw, DT, transient=TRANSIENT, leg_mask=batch["leg_mask"], fell=batch["fell"]
    )
    ref = numpy_rows(batch)
    for i, r in enumerate(ref):
        for k in gd.SUMMARY_COLUMNS:
            if k.startswith("gait_class"):
                assert gd.GAIT_CLASSES[int(out[k][i])] == r[k] == "undefined"
            elif isinstance(r[k], float):
                assert np.isnan(r[k]) and np.isnan(out[k][i]), k
            else:
                assert out[k][i] == r[k], k
