"""Reference gait continuum of each preset on the kinematic body (the README's continuum table).

For every preset: 16 velocities over its range × 4 start postures × 60 s (first 10 s discarded).
Writes ``results/continuum/<preset>/summary.csv`` and figures, and
``results/continuum/presets.md``: the acceptance numbers of all presets side by side.

Usage:
    python sweeps/research/continuum_reference.py [--presets seed2013,tuned,tuned_coupled,hector2021]
        [--out DIR]
    python sweeps/research/continuum_reference.py --summaries NAME=summary.csv,NAME=summary.csv \
        [--table FILE]     # only tabulate existing 16-velocity summaries (e.g. MJX runs)
"""

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from walknet_jax import cli, presets


def acceptance_row(s: pd.DataFrame, name: str) -> dict:
    """The continuum acceptance numbers of one 16-velocity summary (``summary.csv``)."""
    vs = np.sort(s["velocity"].unique())
    at = lambda i: s[s["velocity"] == vs[i]]
    fast = at(-1)
    contra = np.concatenate(
        [
            fast["phase_R1"],
            (fast["phase_R2"] - fast["phase_L2"]) % 1,
            (fast["phase_R3"] - fast["phase_L3"]) % 1,
        ]
    )
    by_v = s.groupby("velocity")
    period, swing = by_v["period_s"].median().to_numpy(), by_v["swing_s"].median().to_numpy()
    delay = by_v["delay31_chain_s"].median().to_numpy()
    mid = len(vs) // 2
    return {
        "preset": name,
        "velocities (m/s)": f"{vs[0]:.2g}–{vs[-1]:.2g}",
        "slowest frac_5down (min, ≥ 0.8)": at(0)["frac_5down"].min(),
        "middle frac_4down (min, ≥ 0.9)": min(
            at(mid - 1)["frac_4down"].min(), at(mid)["frac_4down"].min()
        ),
        "fastest tcs (min, ≥ 0.7)": fast["tcs"].min(),
        "fastest frac_3down (min, ≥ 0.95)": fast["frac_3down"].min(),
        "fastest contralateral phase error abs(φ − 0.5) (max, ≤ 0.15)": np.nanmax(
            np.abs(contra - 0.5)
        ),
        "period monotonic": bool(np.all(np.diff(period) < 0)),
        "swing CV (≤ 0.15)": swing.std() / swing.mean(),
        "swing (s)": f"{swing.min():.2f}–{swing.max():.2f}",
        "period (s)": f"{period.max():.2f}–{period.min():.2f}",
        "delay 3-1 / period, slowest third (max, ≤ 0.6)": float(np.max(delay[:5] / period[:5])),
        "delay 3-1 range / period range, slowest third (≤ 0.25)": float(
            np.ptp(delay[:5]) / np.ptp(period[:5])
        ),
        "delay 3-1 / period at fastest (≈ 1)": float(delay[-1] / period[-1]),
        "falls": int(s["fell"].sum()),
    }


def table(rows: list[dict]) -> str:
    """Markdown table, one column per row."""
    cell = lambda v: f"{v:.3f}" if isinstance(v, (float, np.floating)) else str(v)
    names = [r["preset"] for r in rows]
    lines = ["| quantity | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for key in rows[0]:
        if key != "preset":
            lines.append(f"| {key} | " + " | ".join(cell(r[key]) for r in rows) + " |")
    return "\n".join(lines)


def run_preset(name: str, out: Path) -> pd.DataFrame:
    lo, hi = presets.VELOCITY_RANGE[name]
    argv = ["sweep", "velocity", "--preset", name, "--velocities", f"{lo}:{hi}:16"]
    cli.main([*argv, "--seeds", "4", "--duration", "60", "--out", str(out), "--no-progress"])
    return pd.read_csv(out / "summary.csv")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", default="seed2013,tuned,tuned_coupled,hector2021")
    parser.add_argument("--out", default="results/continuum")
    parser.add_argument("--summaries", default="", help="NAME=CSV,…: tabulate these only")
    parser.add_argument("--table", default="", help="with --summaries: write the table here")
    args = parser.parse_args()
    if args.summaries:
        pairs = [item.split("=", 1) for item in args.summaries.split(",")]
        text = table([acceptance_row(pd.read_csv(csv), name) for name, csv in pairs])
        if args.table:
            Path(args.table).write_text(text + "\n")
        print(text)
        return
    rows = []
    for name in args.presets.split(","):
        rows.append(acceptance_row(run_preset(name, Path(args.out) / name), name))
    text = table(rows)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "presets.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
