"""``walknet plot``: figures from an existing sweep store, for any swept axis and metric.

Examples::

    walknet plot results/spec --kind map --x velocity --y rules_gain_2 --color tcs
    walknet plot results/amputation --kind amputation --x velocity
    walknet plot results/spec --kind delay31 --where 'amputated == "L2"' --color velocity
    walknet plot results/spec --kind footfall --run 12 --time 10:20

The figure functions are in :mod:`walknet_jax.analysis.dataset_plots`; every axis is labelled with
the unit the store gives the variable. Bad input (an unknown axis or metric, a ``--where`` that
selects nothing, a run without a swing record) gets a one-line error before anything is drawn.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from walknet_jax.analysis import dataset_plots as dp

KINDS = ("map", "footfall", "delay31", "amputation")
#: What ``--color`` shows when it is not given, per kind.
DEFAULT_COLOR = {"map": "tcs", "delay31": "velocity", "amputation": "walks"}


def _time_window(text: str | None) -> tuple[float | None, float | None]:
    if not text:
        return None, None
    try:
        start, end = (float(v) for v in text.split(":"))
    except ValueError:
        raise dp.PlotError(f"--time must be START:END in s, got {text!r}") from None
    if not end > start >= 0:
        raise dp.PlotError(f"--time needs 0 ≤ START < END, got {text!r}")
    return start, end


def _footfall(args, ds, table):
    run = args.run if args.run is not None else int(table.index[0])
    if args.run is not None and args.where and run not in table.index:
        raise dp.PlotError(f"--run {run} is not among the runs --where {args.where!r} selects")
    start, end = _time_window(args.time)
    return dp.footfall_figure(ds, run, t_start=start, t_end=end, title=args.title)


def figure(args):
    """The Figure ``args`` asks for (``walknet plot``'s parsed arguments)."""
    ds = dp.open_store(args.dir)
    table = dp.run_table(ds)
    if table.empty:
        raise dp.PlotError(f"{args.dir}: the store holds no finished run")
    color = args.color or DEFAULT_COLOR.get(args.kind)
    dp.check_columns(ds, table, x=args.x, y=args.y, color=color)
    table = dp.select(table, args.where)
    if args.kind == "footfall":
        return _footfall(args, ds, table)
    if color == "walks":
        missing = [c for c in ("fell", "speed_mps", "velocity") if c not in table]
        if missing:
            raise dp.PlotError(f"--color walks needs the columns {', '.join(missing)}")
        table = dp.with_walks(table)
    if args.kind == "map":
        return dp.map_figure(ds, table, args.x, color, y=args.y, title=args.title)
    if args.kind == "amputation":
        return dp.amputation_figure(ds, table, args.x, color, title=args.title)
    return dp.delay31_figure(ds, table, color, delay=args.y, title=args.title)


def cmd_plot(args) -> int:
    try:
        fig = figure(args)
    except dp.PlotError as err:
        raise SystemExit(f"error: {err}") from None
    out = Path(args.out) if args.out else _default_out(args)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=150)
    print(f"wrote {out}")
    return 0


def _default_out(args) -> Path:
    folder = Path(args.dir)
    folder = folder.parent if folder.suffix == ".zarr" else folder
    return folder / f"plot_{args.kind}.png"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``walknet plot`` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "plot",
        help="figures from an existing sweep store: maps, footfall, delay 3-1, amputation",
        description="Draw a figure from the store a sweep or run wrote (DIR/dataset.zarr or "
        "DIR/run.zarr), for any swept axis and summary metric, with units from the store. "
        "Kinds: map (--color over --x, or a heat map over --x and --y), footfall (one run, "
        "--run), delay31 (delay 3-1 vs period; --y picks the delay column), amputation "
        "(amputation mask x --x).",
    )
    p.add_argument("dir", help="sweep directory (or the .zarr store itself)")
    p.add_argument("--kind", default="map", choices=KINDS, help="figure kind")
    p.add_argument("--x", default="velocity", help="axis along x (any per-run column)")
    p.add_argument(
        "--y",
        default=None,
        help="map: second axis (a heat map; default: none, --color is drawn against --x); "
        "delay31: the delay column (default delay31_chain_s, else delay31_s)",
    )
    p.add_argument(
        "--color",
        default=None,
        help="metric shown (default: tcs for map, velocity for delay31, for amputation 'walks', "
        "the fraction of runs without a fall at more than half the commanded speed)",
    )
    p.add_argument(
        "--where",
        default=None,
        help="pandas query selecting runs, e.g. 'amputated == \"\"' or 'velocity > 0.3' "
        "(default: every finished run)",
    )
    p.add_argument(
        "--run", type=int, default=None, help="footfall: run index (default: first selected run)"
    )
    p.add_argument(
        "--time", default=None, help="footfall: START:END in s (default: 10 s after the transient)"
    )
    p.add_argument("--title", default=None, help="figure title (default: what is shown)")
    p.add_argument(
        "--out", default=None, help="image file, .png/.pdf/.svg (default DIR/plot_KIND.png)"
    )
    p.set_defaults(func=cmd_plot)
    return p
