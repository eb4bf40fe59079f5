"""Bad ``walknet`` input ends with one line on stderr naming the flag and exit status 2, before
anything is compiled; an ``--out`` that is an existing file is refused at parse time."""

import ast
import subprocess
import sys
from pathlib import Path

import jax
import pytest

from walknet_jax import cli

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def compiles():
    """A list that grows by one for every XLA compilation while the test runs."""
    seen = []

    def listener(name, _duration, **_kw):
        if "backend_compile" in name:
            seen.append(name)

    jax.monitoring.register_event_duration_secs_listener(listener)
    yield seen
    jax.monitoring.unregister_event_duration_listener(listener)


@pytest.fixture
def a_file(tmp_path):
    path = tmp_path / "not_a_dir.txt"
    path.write_text("keep me\n")
    return path


BAD = [
    (["bench", "--batch", "0"], "--batch"),
    (["bench", "--batch", "-4"], "--batch"),
    (["bench", "--batch", "1.5"], "--batch"),
    (["bench", "--batch", "64,x"], "--batch"),
    (["bench", "--duration", "0"], "--duration"),
    (["bench", "--duration", "nan"], "--duration"),
    (["run", "--duration", "-1"], "--duration"),
    (["run", "--velocity", "nan"], "--velocity"),
    (["run", "--velocity", "5"], "--velocity"),
    (["run", "--duration", "5", "--transient", "6"], "--transient"),
    (["sweep", "velocity", "--transient", "nan"], "--transient"),
    (["sweep", "velocity", "--seeds", "0"], "--seeds"),
    (["sweep", "velocity", "--chunk", "0"], "--chunk"),
    (["sweep", "velocity", "--velocities", "0.1,nan"], "--velocities"),
    (["sweep", "velocity", "--velocities", "0.1:0.3"], "--velocities"),
    (["sweep", "amputation", "--masks", "L2,X9"], "--masks"),
    (["sweep", "spec", "no_such_spec.json"], "argument file"),
    (["fit", "--target", "fly", "--steps", "0"], "--steps"),
    (["fit", "--target", "fly", "--noise-seeds", "16"], "--noise-seeds"),
    (["fit", "--target", "stick", "--hard-duration", "-3"], "--hard-duration"),
    (["--cpu-devices", "0", "info"], "--cpu-devices"),
    (["run", "--preset", "unknown"], "--preset"),
]


def _one_line_usage_error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as stop:
        cli.main(argv)
    assert stop.value.code == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("walknet") and ": error: " in lines[0]
    assert captured.out == ""
    return lines[0]


@pytest.mark.parametrize("argv, flag", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_value_is_one_line_naming_the_flag(argv, flag, capsys, compiles, tmp_path):
    out = ["--out", str(tmp_path / "out")] if argv[0] in ("run", "sweep", "fit") else []
    line = _one_line_usage_error(capsys, argv + (out if "--cpu-devices" not in argv else []))
    assert flag in line
    assert compiles == []
    assert not (tmp_path / "out").exists()


OUT_COMMANDS = [
    ["run"],
    ["sweep", "velocity"],
    ["sweep", "amputation"],
    ["sweep", "spec", "spec.json"],
    ["fit", "--target", "fly"],
    ["scenario", "backward"],
]


@pytest.mark.parametrize("argv", OUT_COMMANDS, ids=[" ".join(a) for a in OUT_COMMANDS])
def test_out_naming_a_file_is_refused(argv, a_file, capsys, compiles):
    line = _one_line_usage_error(capsys, [*argv, "--out", str(a_file)])
    assert "argument --out" in line and "is an existing file" in line
    line = _one_line_usage_error(capsys, [*argv, "--out", str(a_file / "sub")])
    assert "lies under" in line and str(a_file) in line
    assert a_file.read_text() == "keep me\n"
    assert compiles == []


def test_unknown_scenario_before_it_runs(capsys, monkeypatch):
    """The name is checked against the registry (whose modules build small constants at
    import, hence no zero-compile check here) before any scenario is set up."""
    from walknet_jax import scenarios

    def never(*_args, **_kw):
        raise AssertionError("scenarios.run called for an unknown name")

    monkeypatch.setattr(scenarios, "run", never)
    line = _one_line_usage_error(capsys, ["scenario", "nope"])
    assert "argument name: unknown scenario 'nope'; known: backward" in line


def test_console_script_exit_status_and_one_line():
    """As a process (the ``walknet`` script's path through ``main``): status 2, one line."""
    for argv, flag in ((["bench", "--batch", "0"], "--batch"), (["scenario", "nope"], "name")):
        proc = subprocess.run(
            [sys.executable, "-m", "walknet_jax.cli", *argv],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
            env={"JAX_PLATFORMS": "cpu", "PATH": "/usr/bin:/bin"},
        )
        assert proc.returncode == 2, proc.stderr[-2000:]
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and flag in lines[0], proc.stderr[-2000:]


def test_no_function_in_the_cli_over_80_lines():
    for path in sorted((ROOT / "walknet_jax" / "cli").glob("*.py")):
        module = path.relative_to(ROOT / "walknet_jax").as_posix()
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                assert length <= 80, f"{module}:{node.name} has {length} lines"
