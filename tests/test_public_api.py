"""The public API of ``walknet_jax/__init__.py``: the README's Python example runs and gives the
seed's gait at 0.3 m/s, every public name resolves lazily and is documented."""

import contextlib
import inspect
import io
import re
import subprocess
import sys
from pathlib import Path

import pytest

import walknet_jax

README = Path(__file__).resolve().parent.parent / "README.md"


def readme_example() -> str:
    """The first ```python block after the README's ``## Python API`` heading."""
    text = README.read_text()
    section = text[text.index("## Python API") :]
    return re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)


@pytest.fixture(scope="module")
def example_run():
    """(namespace, stdout) of the README example, run once."""
    namespace, out = {}, io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(readme_example(), "README.md", "exec"), namespace)  # noqa: S102
    return namespace, out.getvalue()


def test_readme_example_is_five_lines_and_the_package_docstring_s():
    lines = [ln for ln in readme_example().splitlines() if ln.strip()]
    assert len(lines) == 5
    assert f"```python\n{readme_example()}```" in walknet_jax.__doc__


def test_readme_example_walks_a_tetrapod(example_run):
    """At 0.3 m/s the tuned preset walks between wave and tripod (seed Sect. 4.1, Fig. 2): a
    tetrapod gait, a step period near 1.5 s, a body close to the commanded speed."""
    ns, out = example_run
    summary = ns["summary"]
    assert summary["gait_class"] == "tetrapod"
    assert summary["period_s"] == pytest.approx(1.47, abs=0.05)
    assert summary["speed_mps"] == pytest.approx(0.249, abs=0.02)
    assert not summary["fell"] and not summary["diverged"]
    assert summary["n_steps"] >= 40  # 6 legs × ≥ 7 cycles in the 13.3 s after the transient
    printed = out.split()
    assert printed[0] == "tetrapod"
    assert float(printed[1]) == pytest.approx(summary["period_s"], abs=1e-3)
    assert float(printed[2]) == pytest.approx(summary["speed_mps"], abs=1e-3)
    assert ns["record"].swinging.shape == (2000, 6)  # 20 s at 100 Hz


def test_summarize_matches_the_batched_summary(example_run):
    """``summarize`` of one Record is the row ``sweep.summarize_record`` gives it."""
    import jax

    from walknet_jax import sweep

    ns, _ = example_run
    record, cfg = ns["record"], ns["cfg"]
    batch = jax.tree_util.tree_map(lambda x: jax.device_get(x)[None], record)
    table = sweep.grid(walknet_jax.get_preset("tuned"), [0.3], 1)[1]
    row = sweep.summarize_record(batch, cfg, table, "tuned", 20.0 / 3).iloc[0]
    assert row["period_s"] == ns["summary"]["period_s"]
    assert row["gait_class"] == ns["summary"]["gait_class"]
    with pytest.raises(ValueError, match=r"shape \(T, 6\)"):
        walknet_jax.summarize(batch, cfg)


@pytest.mark.parametrize("name", walknet_jax.__all__)
def test_public_name_resolves_with_docstring(name):
    obj = getattr(walknet_jax, name)
    if name in ("__version__", "PRESETS"):
        assert obj
        return
    assert inspect.getdoc(obj), f"walknet_jax.{name} has no docstring"
    assert name in dir(walknet_jax)


def test_sweep_and_fit_are_modules_and_functions():
    """``from walknet_jax import sweep`` still gives the module; calling it runs the sweep."""
    from walknet_jax import fit, sweep

    assert walknet_jax.sweep is sweep and walknet_jax.fit is fit
    assert callable(sweep) and callable(fit)
    assert list(inspect.signature(sweep).parameters)[:3] == ["params", "cfg", "velocities"]
    assert list(inspect.signature(fit).parameters)[:3] == ["loss_fn", "specs", "init_theta"]
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        walknet_jax.nope  # noqa: B018


def test_import_is_light():
    """``import walknet_jax`` loads neither JAX nor MuJoCo (the names load on first use)."""
    code = "import sys, walknet_jax; print('jax' in sys.modules, 'mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_sweep_runs_a_preset_by_name():
    """``walknet_jax.sweep`` by preset name: one row per velocity × start posture."""
    cfg = walknet_jax.Config(duration=1.0)
    summary, record = walknet_jax.sweep("tuned", cfg, [0.2, 0.4], seeds=2, progress=False)
    assert list(summary["velocity"]) == [0.2, 0.2, 0.4, 0.4]
    assert set(summary["preset"]) == {"tuned"}
    assert record.swinging.shape == (4, 100, 6)
    assert summary["seed"].tolist() == [0, 1, 0, 1]
