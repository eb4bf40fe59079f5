"""Why an MJX hexapod falls: per-step physics diagnostics of a closed-loop run and their analysis.

:func:`probe` runs controller + MJX body like ``rollout.simulate`` and records, at every control
step, what a fall analysis needs: the trunk pose (height, roll, pitch), the centre of mass and the
feet in the world, the static stability margin (CoM to the support polygon of the loaded feet),
the foot loads and contacts, the swing states, the servo torques and the servo lag (target −
angle). :func:`analyse` reduces each run to numbers: did it fall, when did the unstable spell
that ended in the fall begin, which legs were swinging then, how far was the CoM outside the
support polygon, how large were torques (saturation), height error and tilt at that moment, and
how fast did it walk (propulsion). ``sweeps/research/mjx_amputation_analysis.py`` runs it for
intact and hind-leg amputees, with and without the posture adaptation of ``posture.py``.
"""

from __future__ import annotations

import functools

import jax
import numpy as np
import pandas as pd

from walknet_jax import controller, kinematics, legs, rollout
from walknet_jax.bodies import mjx_body
from walknet_jax.types import Config, Params

#: Servo torque limit of the model, N·m (``models/README.md``, ``forcerange``).
TORQUE_LIMIT = 60.0


def probe(params: Params, cfg: Config, key: jax.Array) -> dict[str, jax.Array]:
    """Closed-loop MJX run of one hexapod; per control step (T = ``cfg.n_steps``):

    ``qpos`` (T, 7) root position (m) and quaternion; ``com`` (T, 3) whole-body centre of mass,
    world, m; ``feet`` (T, 6, 3) foot soles, world, m; ``margin`` (T,) static stability margin,
    m; ``fell`` (T,); ``load`` (T, 6) N; ``contact``, ``swinging`` (T, 6); ``torque`` (T, 6, 3)
    servo torques, N·m; ``lag`` (T, 6, 3) servo target minus joint angle, rad.
    """
    info = mjx_body.model_info(cfg)
    carry = rollout.initial_state(params, cfg, key)
    prepared = controller.prepare(params, cfg)

    def step(c, _):
        c = rollout.closed_loop_step(params, cfg, mjx_body, c, None, prepared)
        ctrl, state = c
        d = state.data
        rot = mjx_body._rotation(d.qpos)
        q = d.qpos[7:].reshape(6, 3)
        diag = mjx_body.diagnostics(params, cfg, state)
        return c, {
            "qpos": d.qpos[:7],
            "com": d.subtree_com[info.torso],
            "feet": d.qpos[:3] + kinematics.forward_kinematics(q) @ rot.T,
            "margin": diag["stability_margin"],
            "fell": diag["fell"],
            "load": state.load,
            "contact": state.contact,
            "swinging": ctrl.swinging,
            "torque": d.actuator_force.reshape(6, 3),
            "lag": state.q_target - q,
        }

    return jax.lax.scan(step, carry, None, length=cfg.n_steps)[1]


@functools.partial(jax.jit, static_argnames=("cfg",))
def probe_batch(params: Params, cfg: Config, keys: jax.Array) -> dict[str, jax.Array]:
    """:func:`probe` vmapped over a leading batch axis of ``params`` and ``keys``."""
    return jax.vmap(lambda p, k: probe(p, cfg, k))(params, keys)


def roll_pitch(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll (> 0: left side up) and pitch (> 0: nose down) of root quaternions (…, 7), degrees."""
    w, x, y, z = (qpos[..., i] for i in range(3, 7))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return np.degrees(roll), np.degrees(pitch)


def fall_onset(margin: np.ndarray, fell: np.ndarray) -> tuple[int, int] | None:
    """(first unstable step of the spell that ends in the fall, fall step), or None (no fall).

    The spell runs back from the fall flag over consecutive steps with ``margin < 0``, bridging
    gaps of up to 10 control steps (a foot briefly touching down does not end the tipping)."""
    fell = np.asarray(fell) > 0.5
    if not fell.any():
        return None
    t_fall = int(np.argmax(fell))
    bad = np.flatnonzero(np.asarray(margin)[: t_fall + 1] < 0)
    if bad.size == 0:
        return t_fall, t_fall
    start = bad[-1]
    for i in bad[::-1]:
        if start - i > 10:
            break
        start = i
    return int(start), t_fall


def analyse(table: pd.DataFrame, out: dict, ctrl_dt: float, transient: float) -> pd.DataFrame:
    """One row per run of a :func:`probe_batch` (``table``: ``velocity``, ``amputated`` …).

    Columns: ``fell``, ``t_fall_s``, ``onset_s``, ``swinging_at_onset`` (legs swinging at the
    spell's start or in the 0.2 s before it, e.g. ``R2``), ``onset_margin_m`` (most negative
    margin in the spell), ``frac_unstable`` (fraction of steps with margin < 0 before the fall
    or the end), ``max_torque_ratio`` (largest |torque| / limit), ``frac_saturated`` (fraction
    of joint-steps within 1 % of the limit), ``height_error_at_onset_m``, ``max_roll_deg``,
    ``max_pitch_deg`` (largest |angle| before the fall), ``speed_ratio`` (mean forward speed
    after the transient, or before the spell, over the command).
    """
    rows = []
    i0 = round(transient / ctrl_dt)
    for i, run in enumerate(table.itertuples()):
        qpos, margin = out["qpos"][i], out["margin"][i]
        onset = fall_onset(margin, out["fell"][i])
        end = onset[1] if onset else len(margin)
        roll, pitch = roll_pitch(qpos[:end])
        torque = np.abs(out["torque"][i][:end]) / TORQUE_LIMIT
        present = legs.parse_mask(run.amputated) > 0.5
        row = {
            "fell": onset is not None,
            "t_fall_s": onset[1] * ctrl_dt if onset else np.nan,
            "onset_s": onset[0] * ctrl_dt if onset else np.nan,
            "frac_unstable": float(np.mean(margin[:end] < 0)),
            "max_torque_ratio": float(torque[:, present].max()),
            "frac_saturated": float(np.mean(torque[:, present] > 0.99)),
            "max_roll_deg": float(np.abs(roll).max()),
            "max_pitch_deg": float(np.abs(pitch).max()),
        }
        if onset:
            s = onset[0]
            window = out["swinging"][i][max(s - 20, 0) : s + 1].max(axis=0) > 0.5
            row["swinging_at_onset"] = "+".join(n for n, w in zip(legs.LEG_NAMES, window) if w)
            row["onset_margin_m"] = float(margin[s : onset[1] + 1].min())
            row["height_error_at_onset_m"] = float(qpos[s, 2] - float(run.body_height))
            a, b = max(s - 200, 0), s
        else:
            row |= {"swinging_at_onset": "", "onset_margin_m": np.nan}
            row["height_error_at_onset_m"] = np.nan
            a, b = i0, len(margin) - 1
        dist = qpos[b, 0] - qpos[a, 0]
        row["speed_ratio"] = float(dist / max((b - a) * ctrl_dt, ctrl_dt) / run.velocity)
        rows.append(row)
    return pd.concat([table.reset_index(drop=True), pd.DataFrame(rows)], axis=1)


def margin_while_swinging(out: dict, leg: int, until: np.ndarray, skip: int) -> np.ndarray:
    """Stability margins (m) of all runs at the steps where ``leg`` swings, after ``skip`` steps
    and before each run's ``until`` step (its fall, or its end)."""
    values = [
        out["margin"][i][skip : until[i]][out["swinging"][i][skip : until[i], leg] > 0.5]
        for i in range(len(until))
    ]
    return np.concatenate(values) if values else np.zeros(0)
