"""Rule 6, the treading-on-tarsus reflex, forward and backward (seed Sect. 4.2).

Seed Sect. 4.2 (Graham 1979; Schmitz and Hassfeld 1989): when a middle leg ends its swing on the
tarsus of the ipsilateral front leg, it "performs a short back step"; in backward walking the
same stimulus (front tarsus touched at the end of the middle leg's swing) elicits a forward step,
"a behaviorally/physiologically unreasonable reaction", since the brief swing always goes
opposite to the executed swing. Stimulating the hind leg's tarsus elicits nothing in the middle
leg. The reflex is ``walknet_jax/controller/rule6.py``; the presets have it off, this scenario
turns it on.

Setup (kinematic body, preset ``tuned``, Swing-net 2 — the net that "works backward too" and
lifts the foot independently of α; with Swing-net 1 the lift is crosstalk from α and a short
step barely leaves the ground), ``|v| = VELOCITY``, rule 6 with its default constants
(``rule6.default_params``: radius 0.04 m, step 0.10 m):

* forward, provoked: ``N_TRIALS`` runs from start postures with shifted phases; during L2's
  regular swings its α is steered to L1's current foot x (``guide_onto_tarsus``, the
  experimenter's hand), so L2 ends swings on L1's tarsus whenever L1 is still on the ground;
  rule 6 on, and the same trials with rule 6 off (control: L2 stays on L1's tarsus). The other
  legs are not provoked, but in ``tuned`` hind legs often land on the middle legs' tarsi
  unprovoked: every TOT step of every receiver must follow a touchdown on a tarsus;
* backward: ``v = −VELOCITY``; from ``STIM_START`` on an external tactile stimulus is on L1's
  tarsus (the experimenter's brush), and in a control run on L3's tarsus instead.

Measured per swing: the distance of the foot to the anterior leg's foot at touchdown (on the
tarsus: within the radius, anterior foot on the ground) and, for a TOT step (a swing starting
within ``MAX_GAP_S`` after a touchdown that elicited the reflex), its displacement relative to
the ground ``Δx`` (body-frame foot x plus body x), duration and end distance. Claim judged here:
forward, every touchdown on an anterior leg's tarsus (guided L2 on L1, and the unprovoked
ones of the other legs) is followed by a back step (``−Δx / step_length`` in ``STEP_RANGE``)
ending outside the radius, and no TOT step occurs without a touchdown on a tarsus or with the
rule off; backward, every stimulated touchdown of L2 is followed by a
forward step (``+Δx / step_length`` in ``STEP_RANGE``), none before the stimulus, none from the
hind tarsus, and L2's natural touchdowns are far (> radius) from L1. ``STEP_RANGE`` is
0.5–1.25: the Swing-net is a P controller, so it lags a ground point that moves back in the
body frame by about ``|v| / gain`` (0.02–0.03 m here) when the foot touches down.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.figure import Figure

from walknet_jax import controller, kinematics, legs, presets
from walknet_jax.analysis import gait
from walknet_jax.bodies import get_body
from walknet_jax.scenarios import ScenarioResult, scenario
from walknet_jax.types import Config

VELOCITY = 0.3  # m/s: mid gait continuum of `tuned` (tetrapod-like)
STIM_START = 2.0  # s: external stimulus on from here (backward runs); settles the start
MAX_GAP_S = 0.1  # s: a TOT swing starts within this time after the triggering touchdown
STEP_RANGE = (0.5, 1.25)  # achieved step / step_length (Swing-net lag: see module doc)
L1, L2, L3, R1, R2 = 0, 1, 2, 3, 4
N_TRIALS = {True: 3, False: 8}  # forward trials (start postures), quick / full


def scenario_params(n_trials: int, velocity: float = VELOCITY):
    """Batched Params: ``n_trials`` forward runs with rule 6 on, the same with it off, then the
    backward runs with L1's and with L3's tarsus stimulated (rule 6 on).

    Forward trial k starts from the preset's posture with every start phase advanced by
    ``k / n_trials`` (mod 1), so its guided touchdowns meet L1 at other phases.
    """
    base = presets.get_preset("tuned", velocity)
    on = base.replace(rule6=base.rule6.replace(gain=jnp.float32(1.0)))
    off = on.replace(rule6=on.rule6.replace(gain=jnp.float32(0.0)))
    phases = [(on.start_phase + k / n_trials) % 1.0 for k in range(n_trials)]
    window = jnp.array([STIM_START, 1e6], jnp.float32)

    def backward(leg):
        stim = jnp.zeros(6).at[leg].set(1.0)
        r6 = on.rule6.replace(stimulus=stim, stimulus_window=window)
        return on.replace(velocity=-on.velocity, rule6=r6)

    runs = [on.replace(start_phase=ph) for ph in phases]
    runs += [off.replace(start_phase=ph) for ph in phases]
    runs += [backward(L1), backward(L3)]
    return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *runs)


def guide_onto_tarsus(p, sensors, ctrl, commands, receiver: int = L2, sender: int = L1):
    """The provocation: in forward walking, during the receiver's regular swings (not its TOT
    steps) its α is steered toward the sender's current foot x, so the swing ends on the
    sender's tarsus (the Swing-net still lifts and lowers the leg through β and γ).

    Args:
        p: Params of one run (``p.velocity > 0``: guided; backward runs are left alone).
        sensors: this control step's sensors (``ctrl``: the new controller state;
            ``commands``: its commands).

    Returns:
        commands with the receiver's α velocity replaced while guided, rad/s.
    """
    feet = sensors.foot_positions
    aim = feet.at[receiver, 0].set(feet[sender, 0])
    alpha = kinematics.inverse_kinematics(aim)[0][receiver, 0]
    error = alpha - sensors.joint_angles[receiver, 0]
    qd = jnp.clip(p.swing.gain[0] * error, -p.swing.max_speed, p.swing.max_speed)
    guided = (
        (p.velocity > 0) & (ctrl.swinging[receiver] > 0.5) & (ctrl.rule6.active[receiver] < 0.5)
    )
    jv = commands.joint_velocities
    jv = jv.at[receiver, 0].set(jnp.where(guided, qd, jv[receiver, 0]))
    return commands.replace(joint_velocities=jv)


@functools.partial(jax.jit, static_argnames=("cfg",))
def trace(params, cfg: Config):
    """Closed-loop runs recording what rule 6 sees, vmapped over the leading axis of ``params``.

    Forward runs are provoked by ``guide_onto_tarsus``.

    Returns:
        dict of (B, T, …) arrays: ``time`` s, ``feet`` (6, 3) body-frame m, ``contact``,
        ``swinging`` and ``tot_active`` (6,) 0..1, ``body_x`` world m, sampled before each
        control step.
    """
    body = get_body(cfg.body)

    def one(p):
        carry = (controller.init_controller(p, cfg), body.init(p, cfg, jax.random.key(0)))

        def step(c, _):
            ctrl, bs = c
            sensors = body.sense(p, cfg, bs)
            ctrl, commands = controller.walknet_step(p, cfg, ctrl, sensors)
            commands = guide_onto_tarsus(p, sensors, ctrl, commands)
            rec = {
                "time": sensors.time,
                "feet": sensors.foot_positions,
                "contact": sensors.contact,
                "swinging": ctrl.swinging,
                "tot_active": ctrl.rule6.active,
                "body_x": body.diagnostics(p, cfg, bs)["x"],
            }
            return (ctrl, body.advance(p, cfg, bs, commands)), rec

        return jax.lax.scan(step, carry, None, length=cfg.n_steps)[1]

    return jax.vmap(one)(params)


def swings(swinging: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) sample indices of each complete swing in a (T,) 0/1 record."""
    d = np.diff((np.asarray(swinging) > 0.5).astype(int))
    starts, ends = np.where(d == 1)[0] + 1, np.where(d == -1)[0] + 1
    return [(s, ends[ends > s][0]) for s in starts if np.any(ends > s)]


def tot_events(rec: dict, receiver: int, sender: int, radius: float, dt: float) -> list[dict]:
    """Every swing of ``receiver`` with its touchdown distance to ``sender`` and TOT follow-up.

    Returns:
        one dict per regular swing (TOT swings are reported inside the preceding one's dict;
        a swing whose TOT step is cut off by the end of the run is left out):
        ``t_touchdown`` s, ``dist_m`` (horizontal foot distance to the sender at touchdown),
        ``on_tarsus`` (within ``radius`` of the sender's foot and the sender on the ground),
        ``tot`` (a TOT swing followed), ``tot_dx_m`` (its displacement relative to the ground,
        straight walking), ``tot_dx_body_m`` (in the body frame), ``tot_duration_s``,
        ``tot_dist_m`` (distance to the sender at its touchdown).
    """
    feet, active = rec["feet"], rec["tot_active"][:, receiver]
    sw = swings(rec["swinging"][:, receiver])
    out = []
    for i, (s, e) in enumerate(sw):
        if active[s] > 0.5:
            continue  # a TOT swing: belongs to the previous event
        dist = lambda k: float(np.linalg.norm(feet[k, receiver, :2] - feet[k, sender, :2]))
        ev = {
            "t_touchdown": float(rec["time"][e]),
            "dist_m": dist(e),
            "on_tarsus": bool(dist(e) < radius and rec["contact"][e, sender] > 0.5),
            "tot": False,
        }
        gap = round(MAX_GAP_S / dt)
        triggered = bool(np.any(active[e : e + gap + 1] > 0.5))
        nxt = sw[i + 1] if i + 1 < len(sw) else None
        if triggered and nxt is None:
            continue  # elicited, but the run ends before the TOT step does
        if nxt is not None and active[nxt[0]] > 0.5 and (nxt[0] - e) * dt <= MAX_GAP_S:
            ns, ne = nxt
            dx_body = float(feet[ne, receiver, 0] - feet[ns, receiver, 0])
            ev.update(
                tot=True,
                tot_dx_m=dx_body + float(rec["body_x"][ne] - rec["body_x"][ns]),
                tot_dx_body_m=dx_body,
                tot_duration_s=(ne - ns) * dt,
                tot_dist_m=dist(ne),
            )
        out.append(ev)
    return out


def _rec(traces: dict, b: int) -> dict:
    return {k: np.asarray(v[b]) for k, v in traces.items()}


def _panel(ax, rec, title, radius, t_span, stim=None):
    t = rec["time"]
    w = (t >= t_span[0]) & (t <= t_span[1])
    for leg, name, color in ((L1, "L1 (front)", "tab:blue"), (L2, "L2 (middle)", "tab:red")):
        x = rec["feet"][:, leg, 0]
        ax.plot(t[w], x[w], color=color, lw=1.4, label=f"{name} foot x")
        for s, e in swings(rec["swinging"][:, leg]):
            if t[e] >= t_span[0] and t[s] <= t_span[1]:
                tot = rec["tot_active"][s, leg] > 0.5
                ax.axvspan(t[s], t[e], color="k" if tot else color, alpha=0.35 if tot else 0.08)
    x1 = rec["feet"][:, L1, 0]
    ax.fill_between(t[w], x1[w] - radius, x1[w] + radius, color="tab:blue", alpha=0.15, lw=0)
    if stim is not None:
        ax.axvline(stim, color="tab:green", ls="--", lw=1, label="stimulus on L1 tarsus from")
    ax.set_title(title, fontsize=9)
    ax.set_ylabel("foot x, body frame (m)")
    ax.legend(fontsize=7, loc="upper right")


def figure(traces, radius: float, n_trials: int, path: Path) -> Path:
    """Foot x vs t of L1 and L2 in the three rule-6 situations (PNG): the first forward trial
    with a back step (rule on, and the same trial with the rule off) and the backward run."""
    fig = Figure(figsize=(8.0, 8.0))
    axes = fig.subplots(3, 1)
    b, ev = 0, []
    for k in range(n_trials):
        rec = _rec(traces, k)
        dt = float(rec["time"][1] - rec["time"][0])
        ev = [e for e in tot_events(rec, L2, L1, radius, dt) if e["tot"]]
        if ev:
            b = k
            break
    on, off, bw = _rec(traces, b), _rec(traces, n_trials + b), _rec(traces, 2 * n_trials)
    t0 = max(ev[0]["t_touchdown"] - 1.0, 0.0) if ev else 0.0
    span = (t0, t0 + 2.5)
    _panel(
        axes[0],
        off,
        "Forward, rule 6 off: L2 lands on L1's tarsus (band = radius), stays until L1 lifts",
        radius,
        span,
    )
    _panel(
        axes[1], on, "Forward, rule 6 on: a short back step (dark) leaves L1's tarsus", radius, span
    )
    _panel(
        axes[2],
        bw,
        "Backward, L1 tarsus stimulated: the 'unreasonable' forward step (dark)",
        radius,
        (STIM_START - 0.5, STIM_START + 3.0),
        stim=STIM_START,
    )
    axes[2].set_xlabel("time (s)")
    fig.suptitle("Rule 6 (treading-on-tarsus), tuned preset, Swing-net 2, |v| = 0.3 m/s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


#: Receiver ← sender pairs of rule 6 (ipsilateral anterior sender, types.Rule6Params.edges).
PAIRS = ((L2, L1), (L3, L2), (R2, R1), (R2 + 1, R2))


def on_tarsus_time(rec: dict, ev: dict, receiver: int, sender: int, radius: float) -> float:
    """How long (s) the receiver's foot stays within ``radius`` of the sender's after ``ev``."""
    t = rec["time"]
    k = int(np.searchsorted(t, ev["t_touchdown"] - 1e-9))
    d = np.linalg.norm(rec["feet"][k:, receiver, :2] - rec["feet"][k:, sender, :2], axis=-1)
    n = int(np.argmax(d >= radius)) if np.any(d >= radius) else len(d)
    return float(n * (t[1] - t[0]))


def measure(traces, params, dt: float, n_trials: int) -> dict:
    """The scenario's numbers from the runs of ``scenario_params`` (keys carry units)."""
    radius = float(params.rule6.radius[0])
    step = float(params.rule6.step_length[0])
    ons = [_rec(traces, k) for k in range(n_trials)]
    offs = [_rec(traces, n_trials + k) for k in range(n_trials)]
    bw1, bw3 = _rec(traces, 2 * n_trials), _rec(traces, 2 * n_trials + 1)
    fw = [e for rec in ons for e in tot_events(rec, L2, L1, radius, dt)]
    fw_hit = [e for e in fw if e["on_tarsus"]]
    fw_tot = [e for e in fw if e["tot"]]
    ctrl = [(r, e) for r in offs for e in tot_events(r, L2, L1, radius, dt) if e["on_tarsus"]]
    bw_all = tot_events(bw1, L2, L1, radius, dt)
    bw = [e for e in bw_all if e["t_touchdown"] >= STIM_START]
    bw_tot = [e for e in bw if e["tot"]]
    bw_dist = [e["dist_m"] for e in tot_events(bw3, L2, L1, radius, dt)]
    # Every receiver of the forward runs: a TOT step iff the touchdown was on the tarsus.
    pairs = {k: [e for r in ons for e in tot_events(r, k, s_, radius, dt)] for k, s_ in PAIRS}
    unprovoked = sum(e["tot"] and not e["on_tarsus"] for evs in pairs.values() for e in evs)
    missed = sum(e["on_tarsus"] and not e["tot"] for evs in pairs.values() for e in evs)

    def n_tot(rec):
        return sum(
            int(rec["tot_active"][s_, k] > 0.5)
            for k in range(6)
            for s_, _ in swings(rec["swinging"][:, k])
        )

    ratio = lambda evs, sign: [sign * e["tot_dx_m"] / step for e in evs]
    return {
        "radius_m": radius,
        "step_length_m": step,
        "fw_trials": n_trials,
        "fw_L2_touchdowns": len(fw),
        "fw_L2_touchdowns_on_L1_tarsus": len(fw_hit),
        "fw_back_steps": len(fw_tot),
        "fw_touchdown_dist_m": [e["dist_m"] for e in fw_tot],
        "fw_back_step_dx_m": [e["tot_dx_m"] for e in fw_tot],
        "fw_back_step_dx_body_m": [e["tot_dx_body_m"] for e in fw_tot],
        "fw_back_step_ratio": ratio(fw_tot, -1.0),
        "fw_back_step_duration_s": [e["tot_duration_s"] for e in fw_tot],
        "fw_after_step_dist_m": [e["tot_dist_m"] for e in fw_tot],
        "fw_tot_steps_per_receiver": {
            legs.LEG_NAMES[k]: sum(e["tot"] for e in evs) for k, evs in pairs.items()
        },
        "fw_all_tot_step_ratio": ratio([e for v in pairs.values() for e in v if e["tot"]], -1),
        "fw_all_after_step_dist_m": [
            e["tot_dist_m"] for v in pairs.values() for e in v if e["tot"]
        ],
        "fw_unprovoked_tot_steps": int(unprovoked),
        "fw_touchdowns_on_tarsus_without_tot": int(missed),
        "fw_off_touchdowns_on_tarsus": len(ctrl),
        "fw_off_time_on_tarsus_s": [on_tarsus_time(r, e, L2, L1, radius) for r, e in ctrl],
        "fw_off_tot_steps": sum(n_tot(r) for r in offs),
        "bw_stimulated_touchdowns": len(bw),
        "bw_forward_steps": len(bw_tot),
        "bw_forward_step_dx_m": [e["tot_dx_m"] for e in bw_tot],
        "bw_forward_step_ratio": ratio(bw_tot, 1.0),
        "bw_tot_steps_before_stimulus": sum(e["tot"] for e in bw_all if e not in bw),
        "bw_L2_L1_touchdown_dist_min_m": float(min(bw_dist)) if bw_dist else float("nan"),
        "bw_hind_stimulus_tot_steps": n_tot(bw3),
    }


def passed(m: dict) -> bool:
    """The claim of the module docstring on the numbers of ``measure``."""
    within = lambda rs: len(rs) > 0 and all(STEP_RANGE[0] <= r <= STEP_RANGE[1] for r in rs)
    return bool(
        m["fw_L2_touchdowns_on_L1_tarsus"] >= 1
        and m["fw_back_steps"] == m["fw_L2_touchdowns_on_L1_tarsus"]
        and within(m["fw_back_step_ratio"])
        and all(d > m["radius_m"] for d in m["fw_after_step_dist_m"])
        and within(m["fw_all_tot_step_ratio"])
        and all(d > m["radius_m"] for d in m["fw_all_after_step_dist_m"])
        and m["fw_unprovoked_tot_steps"] == 0
        and m["fw_touchdowns_on_tarsus_without_tot"] == 0
        and m["fw_off_touchdowns_on_tarsus"] >= 1
        and m["fw_off_tot_steps"] == 0
        and m["bw_stimulated_touchdowns"] >= 1
        and m["bw_forward_steps"] == m["bw_stimulated_touchdowns"]
        and within(m["bw_forward_step_ratio"])
        and m["bw_tot_steps_before_stimulus"] == 0
        and m["bw_L2_L1_touchdown_dist_min_m"] > m["radius_m"]
        and m["bw_hind_stimulus_tot_steps"] == 0
    )


#: Velocities (m/s) and duration (s) of the check whether rule 6 changes `tuned`'s continuum.
CONTINUUM_VELOCITIES, CONTINUUM_DURATION = (0.15, 0.3, 0.45, 0.6, 0.75), 20.0


def continuum_effect() -> dict:
    """Rule 6 on vs off in ``tuned`` as the presets walk (Swing-net 1, no provocation).

    Why the presets keep ``rule6.gain = 0``: with the rule on, TOT steps occur unprovoked (hind
    legs land within the radius of the middle feet, and at high speed middle legs on the front
    feet) and the gait changes. Returns per velocity the TOT steps, the regular touchdowns, and
    TCS / mean period with the rule off and on (``gait.summarize``, its default transient).
    """
    base = presets.get_preset("tuned")
    runs = [
        base.replace(velocity=jnp.float32(v), rule6=base.rule6.replace(gain=jnp.float32(g)))
        for g in (0.0, 1.0)
        for v in CONTINUUM_VELOCITIES
    ]
    batched = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *runs)
    cfg = Config(duration=CONTINUUM_DURATION)
    traces = trace(batched, cfg)
    n, radius = len(CONTINUUM_VELOCITIES), float(base.rule6.radius)
    out = {}
    for i, v in enumerate(CONTINUUM_VELOCITIES):
        off, on = _rec(traces, i), _rec(traces, n + i)
        evs = [e for k, s_ in PAIRS for e in tot_events(on, k, s_, radius, cfg.ctrl_dt)]
        s_off = gait.summarize(off["swinging"], cfg.ctrl_dt, body_x=off["body_x"])
        s_on = gait.summarize(on["swinging"], cfg.ctrl_dt, body_x=on["body_x"])
        out[f"{v:.2f}"] = {
            "tot_steps": int(sum(e["tot"] for e in evs)),
            "touchdowns": len(evs),
            "identical_to_off": bool(np.array_equal(off["swinging"], on["swinging"])),
            "tcs_off": float(s_off["tcs"]),
            "tcs_on": float(s_on["tcs"]),
            "period_off_s": float(s_off["period_s"]),
            "period_on_s": float(s_on["period_s"]),
        }
    return out


@scenario(
    "rule6",
    "Rule 6 (treading-on-tarsus): a middle leg landing on the front tarsus steps back; "
    "backward walking gives the seed's 'unreasonable' forward step",
)
def run(out: Path, quick: bool) -> ScenarioResult:
    cfg = Config(swing_net=2, duration=5.0 if quick else 10.0)
    n_trials = N_TRIALS[quick]
    params = scenario_params(n_trials)
    traces = trace(params, cfg)
    m = measure(traces, params, cfg.ctrl_dt, n_trials)
    if not quick:  # informative: why the presets keep rule 6 off
        m["tuned_rule6_on_vs_off"] = continuum_effect()
    fig = figure(traces, m["radius_m"], n_trials, Path(out) / "rule6_foot_x.png")
    claim = (
        "Seed Sect. 4.2: a middle leg ending its swing on the front leg's tarsus makes a short "
        "back step (here: after every such touchdown, 50-125 % of step_length rearward relative "
        "to the ground, ending outside the radius); in backward walking the same front-tarsus "
        "stimulus gives a forward step (same range); the hind tarsus elicits none."
    )
    return ScenarioResult("rule6", claim, passed(m), m, [fig])
