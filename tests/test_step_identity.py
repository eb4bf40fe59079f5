"""The controller's records are bit-identical to a stored reference (``tests/data/``).

A fixed batch (4 start postures × 2 velocities, 3 s, kinematic body) is run through each path
of ``controller.walknet_step`` that the presets and the gradient code compile:

- ``tuned`` and ``hector2021`` through ``rollout.rollout_batch`` (specialised Config: sparse
  coordination channels, gathered motivation weights; ``hector2021`` adds the swing starters and
  motor primitives);
- ``tuned`` with the unspecialised Config (dense ``(N_RULES, 6, 6)`` channels, rule 6, the swing
  reflexes and the PEP jitter compiled in at gain 0);
- ``tuned`` with rule 6, searching, the levator reflex and the PEP jitter on, forward and
  backward (dense and specialised);
- the soft relaxation (``Config(soft=True)``) and the straight-through rollout
  (``fit.straight.straight_config``).

Swing records, foot x and body x must equal the reference exactly (``np.array_equal``): a
reorganisation of the step that changes any bit of any path fails here. The reference is written
by ``python tests/test_step_identity.py --write`` from the code it is meant to pin; rewrite it
only for a change that alters the controller's results on purpose.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from walknet_jax import presets, rollout
from walknet_jax.fit import straight as fit_straight
from walknet_jax.types import Config

REFERENCE = Path(__file__).parent / "data" / "step_identity.npz"
DURATION = 3.0  # s
STRIDE = 3  # record every 3rd control step
PHASES = np.array(
    [
        [0.5, 0.0, 0.5, 0.0, 0.5, 0.0],
        [0.1, 0.4, 0.7, 0.9, 0.6, 0.3],
        [0.9, 0.2, 0.05, 0.5, 0.35, 0.8],
        [0.3, 0.75, 0.45, 0.15, 0.95, 0.6],
    ],
    np.float32,
)


def _batch(name: str, velocities, **changes):
    """(8 Params with a leading batch axis, 8 keys): 4 start postures × 2 velocities."""
    rows = []
    for v in velocities:
        p = presets.get_preset(name, v)
        for field, value in changes.items():
            p = p.replace(**{field: value(p)})
        rows += [p.replace(start_phase=jnp.asarray(ph)) for ph in PHASES]
    params = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *rows)
    keys = jax.random.split(jax.random.PRNGKey(7), len(rows))
    return params, keys


#: Params changes that switch on rule 6, searching, the levator reflex and the PEP jitter.
ALL_ON = {
    "rule6": lambda p: p.rule6.replace(gain=jnp.float32(1.0)),
    "swing_reflex": lambda p: p.swing_reflex.replace(
        search_gain=jnp.float32(1.0), levator_gain=jnp.float32(1.0)
    ),
    "rules": lambda p: p.rules.replace(pep_jitter=jnp.float32(0.005)),
}


@jax.jit
def _dense(params, keys):
    cfg = Config(duration=DURATION, record_stride=STRIDE)
    return jax.vmap(lambda p, k: rollout.simulate(p, cfg, k)[1])(params, keys)


@jax.jit
def _soft(params, keys):
    cfg = Config(duration=DURATION, record_stride=STRIDE, soft=True, tau_soft=1.0)
    return jax.vmap(lambda p, k: rollout.simulate(p, cfg, k)[1])(params, keys)


@jax.jit
def _straight(params, keys):
    cfg = fit_straight.straight_config()
    run = lambda p, k: fit_straight.simulate(p, cfg, k, warmup=0.0, window=DURATION)
    rec = jax.vmap(run)(params, keys)
    return rec.replace(
        swinging=rec.swinging[:, STRIDE - 1 :: STRIDE],
        foot_x=rec.foot_x[:, STRIDE - 1 :: STRIDE],
        x=rec.x[:, STRIDE - 1 :: STRIDE],
    )


def _specialised(params, keys):
    return rollout.rollout_batch(params, Config(duration=DURATION, record_stride=STRIDE), keys)


#: name → (runner, preset, velocities, Params changes).
CASES = {
    "tuned": (_specialised, "tuned", (0.2, 0.4), {}),
    "hector2021": (_specialised, "hector2021", (0.04, 0.06), {}),
    "tuned_dense": (_dense, "tuned", (0.2, 0.4), {}),
    "tuned_all_on_dense": (_dense, "tuned", (0.3, -0.3), ALL_ON),
    "tuned_all_on": (_specialised, "tuned", (0.3, -0.3), ALL_ON),
    "tuned_soft": (_soft, "tuned", (0.2, 0.4), {}),
    "tuned_straight": (_straight, "tuned", (0.2, 0.4), {}),
}


def records(case: str) -> dict[str, np.ndarray]:
    """Swing record (uint8 where hard, else float32), foot x (m) and body x (m) of one case."""
    runner, name, velocities, changes = CASES[case]
    rec = runner(*_batch(name, velocities, **changes))
    swinging = np.asarray(rec.swinging, np.float32)
    if np.all((swinging == 0) | (swinging == 1)):
        swinging = swinging.astype(np.uint8)
    return {
        "swinging": swinging,
        "foot_x": np.asarray(rec.foot_x, np.float32),
        "x": np.asarray(rec.x, np.float32),
    }


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("case", list(CASES))
def test_records_are_bit_identical_to_the_reference(case, reference):
    got = records(case)
    for field, value in got.items():
        want = reference[f"{case}/{field}"]
        assert value.dtype == want.dtype and value.shape == want.shape, (case, field)
        assert np.array_equal(value, want), f"{case}: {field} differs"


def test_reference_exercises_swings_in_every_case(reference):
    # A reference of legs that never swing would pin nothing of the step's logic: every run
    # steps, and nearly every leg (hector2021 at 0.04 m/s: one leg of one run waits > 3 s).
    for case in CASES:
        sw = reference[f"{case}/swinging"].astype(np.float32)
        assert sw.shape == (8, round(DURATION / 0.01) // STRIDE, 6)
        assert np.all(sw.max(axis=(1, 2)) > 0.5), case
        assert np.mean(sw.max(axis=1) > 0.5) >= 0.95, case


if __name__ == "__main__":
    if "--write" not in sys.argv:
        sys.exit("usage: python tests/test_step_identity.py --write")
    out = {f"{case}/{k}": v for case in CASES for k, v in records(case).items()}
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **out)
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size / 1e3:.0f} kB)")
