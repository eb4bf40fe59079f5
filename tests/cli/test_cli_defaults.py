"""CLI defaults: every option's default in ``--help``, a transient valid for any duration, and
``walknet --version`` / ``walknet info``."""

import argparse
import json

import pytest

import walknet_jax
from walknet_jax import cli
from walknet_jax.cli import common as cli_common
from walknet_jax.cli import info


def all_parsers(parser, name="walknet"):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from all_parsers(sub, f"{name} {sub_name}")


PARSERS = dict(all_parsers(cli.build_parser()))


def test_every_subcommand_is_covered():
    expected = {"run", "sweep velocity", "sweep amputation", "sweep spec", "bench", "fit"}
    expected |= {"scenario", "info", "plot"}
    assert {f"walknet {n}" for n in expected} <= set(PARSERS)


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_help_states_every_default(name):
    parser = PARSERS[name]
    formatter = parser._get_formatter()
    for action in parser._actions:
        takes_value = action.option_strings and action.nargs != 0
        if not takes_value or action.required or isinstance(action, argparse._HelpAction):
            continue
        text = formatter._expand_help(action)
        assert "default" in text, f"{name} {action.option_strings[0]}: {text!r}"
        if action.default is not None and "(default: " in text:  # appended by the formatter
            assert f"(default: {action.default})" in text
    parser.format_help()  # renders


def test_run_help_prints_defaults_and_the_transient_rule():
    flat = " ".join(PARSERS["walknet run"].format_help().split())
    assert "body model (default: kinematic)" in flat
    assert "seconds discarded before statistics (default: min(10 s, duration / 3))" in flat
    assert "start-posture seed (default: 0)" in flat


@pytest.mark.parametrize("body, duration, transient", [("mjx", 10, 10 / 3), ("kinematic", 60, 10)])
def test_default_transient_fits_any_duration(body, duration, transient):
    args = cli.build_parser().parse_args(["run", "--body", body, "--duration", str(duration)])
    cfg = cli_common.config(args)
    assert cfg.body == body and args.transient == pytest.approx(transient)
    args = cli.build_parser().parse_args(["run", "--duration", "5", "--transient", "6"])
    with pytest.raises(SystemExit, match="--transient must lie in"):
        cli_common.config(args)


def test_run_with_defaults_and_a_short_duration(tmp_path, capsys):
    assert cli.main(["run", "--duration", "5", "--out", str(tmp_path), "--no-progress"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    # 5 s at the default 0.3 m/s, statistics after 5/3 s: steps were counted, the body walked.
    assert summary["n_steps"] >= 6 and summary["period_s"] > 0
    assert summary["speed_mps"] == pytest.approx(0.3, rel=0.35)
    assert (tmp_path / "footfall.png").exists()
    # walknet plot reads the run's store (run.zarr) too.
    assert cli.main(["plot", str(tmp_path), "--kind", "footfall"]) == 0
    assert (tmp_path / "plot_footfall.png").stat().st_size > 5_000
    assert cli.main(["plot", str(tmp_path), "--kind", "map", "--color", "duty"]) == 0


def test_version_and_info(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.startswith(f"walknet_jax {walknet_jax.__version__}")
    assert cli.main(["info", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    import jax

    assert report["versions"]["jax"] == jax.__version__
    assert report["versions"]["mujoco"] == "3.17.0" and report["backend"] == jax.default_backend()
    assert len(report["devices"]) == len(jax.devices())
    assert all(d["memory_bytes"] > 2**30 for d in report["devices"])
    text = info.format_info(report)
    assert f"jax         {jax.__version__}" in text and "device 0" in text
