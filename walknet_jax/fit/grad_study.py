"""How good are derivatives of steady-state gait statistics? Estimators vs window length.

``python -m walknet_jax.fit.grad_study --out results/fit/gradients`` measures, on the fly problem's
base (``tuned`` at 0.7 m/s) with a 1 cm PEP jitter (so the expected statistic is smooth in the
parameters), the derivative of the expected statistics ``E_z[S_W(θ, z)]`` of windows of
``WINDOWS`` s (after a 5 s hard warm-up at θ) with respect to four parameters — a rule gain
(rule 1), a rule gain acting through the stance position (rule 3), a timing (start of rule 2's
window) and a geometry (every PEP shifted) — for every estimator of ``grad_estimators``:

- the **reference** is central finite differences with common random numbers over
  ``n_fd`` seeds (its standard error is reported);
- for every estimator and window: the mean of ``n_est`` per-seed samples, its error against the
  reference (relative error and cosine of the fly-loss gradient; median relative error of the
  Jacobian entries the reference resolves, |FD| > 3 SE), the per-seed standard deviation
  (gradient variance) and the wall time per sample.

Writes ``gradients.json`` (everything, with provenance) and ``error_vs_window.png``.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from walknet_jax import presets
from walknet_jax.fit import fly, optimize, soft_gait, stride_map, tangent_growth
from walknet_jax.fit import targets as fit_targets
from walknet_jax.fit.grad_estimators import Estimator, Rollout, samples
from walknet_jax.types import Config

WINDOWS = (0.5, 2.0, 5.0, 10.0, 30.0)
WARMUP = 5.0
JITTER = 0.01
SPECS = (
    optimize.ParamSpec("rule1_gain", "rules.gain", 0.3, 2.0, "1", "set", 0),
    optimize.ParamSpec("rule3_gain", "rules.gain", 0.3, 2.0, "1", "set", 2),
    optimize.ParamSpec("r2_start", "rules.r2_start", 0.15, 0.35, "s"),
    optimize.ParamSpec("pep_shift", "swing.pep_x_fw", -0.04, 0.04, "m", "shift"),
)
THETA0 = (1.0, 1.0, 0.25, 0.0)
#: Finite-difference steps (and the ES perturbation scale) per parameter.
STEPS = (0.03, 0.03, 0.005, 0.003)
STATS = ("period_s", "duty", "phase_L2", "phase_R1", "delay31_s", "tcs")
STATS += ("eff_rule1_ipsi", "eff_rule23_ipsi", "loss")
DEFAULT_ESTIMATORS = (
    Estimator("es", sigma=1.0),
    Estimator("relaxed", tau=0.1),
    Estimator("relaxed", tau=1.0),
    Estimator("straight", tau=0.7),
    Estimator("straight", tau=0.7, horizon=0.5),
)
#: Loops whose derivative growth is measured (kind, tau).
GROWTH = (("relaxed", 0.1), ("relaxed", 1.0), ("straight", 0.7))


def study_rollout(windows=WINDOWS, warmup=WARMUP) -> Rollout:
    """The study's rollout: fly base with jitter; statistics of every window prefix."""
    base = presets.get_preset("tuned", fly.FLY_VELOCITY)
    base = base.replace(rules=base.rules.replace(pep_jitter=jnp.float32(JITTER)))
    targets = fly.model_targets()
    dt = 0.01

    def observe(sw):
        out = []
        for w in windows:
            s = sw[: round(w / dt)]
            st = soft_gait.soft_summary(s, dt) | fit_targets.duerr_groups(s, dt)
            st["loss"] = fit_targets.stat_loss(st, targets, fit_targets.FLY_SCALES)
            out.append(jnp.stack([st[k] for k in STATS]))
        return jnp.stack(out)  # (n_windows, n_stats)

    params_of = lambda th: optimize.apply_specs(base, SPECS, th)
    return Rollout(params_of=params_of, observe=observe, warmup=warmup, window=max(windows))


def _timed_samples(est: Estimator, rollout: Rollout, keys, scale) -> tuple[np.ndarray, dict]:
    theta = jnp.asarray(THETA0, jnp.float32)
    t0 = time.perf_counter()
    out = np.asarray(samples(est, rollout, theta, keys, scale))
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(samples(est, rollout, theta, keys, scale))
    again = time.perf_counter() - t0
    return out, {"first_call_s": first, "wall_s": again, "per_sample_s": again / len(keys)}


def compare(ref: np.ndarray, ref_se: np.ndarray, est: np.ndarray) -> dict:
    """Error measures of per-seed samples ``est`` (N, W, S, P) against the reference mean
    ``ref`` (W, S, P) with standard errors ``ref_se``, per window."""
    mean, sd = est.mean(0), est.std(0, ddof=1)
    out = []
    for w in range(ref.shape[0]):
        g, g_ref = mean[w, -1], ref[w, -1]
        ok = np.abs(ref[w, :-1]) > 3 * ref_se[w, :-1]
        rel = np.abs(mean[w, :-1] - ref[w, :-1]) / np.abs(ref[w, :-1])
        out.append(
            {
                "loss_grad_rel_error": float(np.linalg.norm(g - g_ref) / np.linalg.norm(g_ref)),
                "loss_grad_cosine": float(g @ g_ref / (np.linalg.norm(g) * np.linalg.norm(g_ref))),
                "jacobian_median_rel_error": float(np.median(rel[ok])) if ok.any() else None,
                "jacobian_entries_resolved": int(ok.sum()),
                "loss_grad_sd_per_seed": float(np.linalg.norm(sd[w, -1])),
                "loss_grad_sd_rel": float(np.linalg.norm(sd[w, -1]) / np.linalg.norm(g_ref)),
                "jacobian_sd_rel_median": float(np.median(sd[w, :-1][ok] / np.abs(ref[w, :-1][ok])))
                if ok.any()
                else None,
            }
        )
    return out


def _provenance() -> dict:
    try:
        commit = subprocess.check_output(["git", "rev-parse", "--short", "HEAD"], text=True).strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {
        "commit": commit,
        "jax": jax.__version__,
        "device": str(jax.devices()[0]),
        "host": platform.node(),
        "date": time.strftime("%Y-%m-%d %H:%M %Z"),
    }


def growth(rollout: Rollout, n_seeds: int = 4, span: float = 10.0) -> dict:
    """How the state's derivative along the PEP shift grows through each loop of ``GROWTH``,
    with the coordination rules on (the study's base) and off (six uncoupled legs)."""
    theta = jnp.asarray(THETA0, jnp.float32)
    direction = jnp.zeros(len(SPECS)).at[3].set(1.0)
    keys = jax.random.split(jax.random.key(2), n_seeds)
    isolated = lambda th: _uncoupled(rollout.params_of(th))
    out = {}
    for kind, tau in GROWTH:
        for label, params_of in (("coupled", rollout.params_of), ("uncoupled", isolated)):
            fn = jax.jit(lambda k, po=params_of, kd=kind, t=tau: tangent_growth.tangent_norms(
                kd, t, po, theta, direction, k, WARMUP, span))  # fmt: skip
            norms = np.stack([np.asarray(fn(k)) for k in keys])
            med = np.median(norms, axis=0)
            out[f"{kind} τ={tau:g} {label}"] = {
                "norm_at_s": {f"{t:g}": float(med[round(t / 0.01) - 1]) for t in (0.5, 2, 5, 10)},
                "growth_per_s": [tangent_growth.growth_rate(n) for n in norms],
            }
    return out


def _uncoupled(params):
    return params.replace(rules=params.rules.replace(gain=0.0 * params.rules.gain))


def implicit(rollout: Rollout, taus=(1.0, 0.1)) -> dict:
    """d period / dθ of the relaxed (deterministic) gait by implicit differentiation of its
    periodic orbit against finite differences of its steady-state period (``stride_map``)."""
    base_of = lambda th: rollout.params_of(th).replace(
        rules=rollout.params_of(th).rules.replace(pep_jitter=jnp.float32(0.0))
    )
    out = {}
    for tau in taus:
        cfg = Config(soft=True, tau_soft=tau)
        key = jax.random.key(0)
        t0 = time.perf_counter()
        try:
            res = stride_map.implicit_period(base_of, THETA0, cfg, key)
        except ValueError as err:
            out[f"τ={tau:g}"] = {"error": str(err)}
            continue
        res["wall_s"] = time.perf_counter() - t0
        res["fd"] = stride_map.fd_period(base_of, THETA0, STEPS, cfg, key)["dperiod_dtheta"]
        out[f"τ={tau:g}"] = res
    return out


def run(out, n_fd: int = 512, n_est: int = 32, estimators=DEFAULT_ESTIMATORS, windows=WINDOWS):
    """Run the study; write ``gradients.json`` and ``error_vs_window.png`` to ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rollout = study_rollout(windows)
    scale = jnp.asarray(STEPS, jnp.float32)
    keys = jax.random.split(jax.random.key(1), max(n_fd, n_est))
    fd, fd_time = _timed_samples(Estimator("fd"), rollout, keys[:n_fd], scale)
    ref, ref_se = fd.mean(0), fd.std(0, ddof=1) / np.sqrt(n_fd)
    doc = {
        "provenance": _provenance(),
        "setting": {
            "base": f"tuned at {fly.FLY_VELOCITY} m/s, PEP jitter {JITTER} m",
            "params": [s.to_dict() for s in SPECS],
            "theta0": list(THETA0),
            "fd_steps": list(STEPS),
            "windows_s": list(windows),
            "warmup_s": WARMUP,
            "stats": list(STATS),
            "n_fd": n_fd,
            "n_est": n_est,
        },
        "reference": {"mean": ref.tolist(), "se": ref_se.tolist(), "timing": fd_time},
        "estimators": {},
    }
    for est in estimators:
        print(f"{est.name} …", flush=True)
        val, timing = _timed_samples(est, rollout, keys[:n_est], scale)
        doc["estimators"][est.name] = {
            "settings": {
                "kind": est.kind,
                "tau": est.tau,
                "horizon": est.horizon,
                "sigma": est.sigma,
            },
            "mean": val.mean(0).tolist(),
            "sd_per_seed": val.std(0, ddof=1).tolist(),
            "timing": timing,
            "per_window": compare(ref, ref_se, val),
        }
        (out / "gradients.json").write_text(json.dumps(doc, indent=1))
    print("tangent growth …", flush=True)
    doc["growth"] = growth(rollout)
    print("implicit differentiation of the relaxed orbit …", flush=True)
    doc["implicit"] = implicit(rollout)
    (out / "gradients.json").write_text(json.dumps(doc, indent=1))
    plot(doc, out / "error_vs_window.png")
    return doc


def plot(doc: dict, path: Path) -> None:
    """Loss-gradient error, Jacobian error and per-seed spread against window length."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = doc["setting"]["windows_s"]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    panels = (
        ("loss_grad_rel_error", "‖ĝ − g_FD‖ / ‖g_FD‖ (fly loss)"),
        ("jacobian_median_rel_error", "median |Ĵ − J_FD| / |J_FD| (resolved entries)"),
        ("loss_grad_sd_rel", "per-seed SD of ĝ / ‖g_FD‖"),
    )
    for a, (key, label) in zip(ax, panels):
        for name, e in doc["estimators"].items():
            y = [np.nan if r[key] is None else r[key] for r in e["per_window"]]
            a.loglog(w, y, "o-", label=name, lw=1.2, ms=4)
        a.axhline(1.0, color="k", lw=0.8, ls=":")
        a.set(xlabel="window (s simulated)", ylabel=label)
        a.grid(alpha=0.3, which="both")
    ax[0].legend(fontsize=7)
    fig.suptitle(f"derivatives of expected gait statistics vs finite differences "
                 f"({doc['setting']['n_fd']} seeds); {doc['provenance']['device']}")  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/fit/gradients")
    ap.add_argument("--n-fd", type=int, default=512, help="seeds of the FD reference")
    ap.add_argument("--n-est", type=int, default=32, help="seeds per estimator")
    ap.add_argument("--small", action="store_true", help="64 / 8 seeds, windows 0.5 and 2 s")
    a = ap.parse_args(argv)
    if a.small:
        run(a.out, 64, 8, DEFAULT_ESTIMATORS[:2], windows=(0.5, 2.0))
    else:
        run(a.out, a.n_fd, a.n_est)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
