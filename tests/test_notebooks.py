"""Notebooks: the widget callbacks of ``notebook_widgets`` called directly, then every
notebook in ``notebooks/`` executed top-to-bottom in smoke mode (jupytext → nbformat → nbclient
on a Jupyter kernel of this interpreter; as a plain script when no kernel can be had), checking
that it saved its figures and showed them inline.

The kernels share a persistent JAX compilation cache (a temporary folder), so programs that
several notebooks compile alike (the kinematic rollout of the interactive runs) compile once.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from queue import Empty

import numpy as np
import pandas as pd
import pytest

from walknet_jax import legs, presets
from walknet_jax.analysis import hexapod_view as hv
from walknet_jax.analysis import notebook_widgets as nw

pytestmark = pytest.mark.slow  # executes all four notebooks (about 3 min on 2 cores)

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
CFG = nw.run_config(nw.SMOKE)
TRANSIENT = nw.SMOKE.transient
#: Figures (PNG stems) each notebook must save in smoke mode.
FIGURES = {
    "01_gait_continuum": [
        "01_continuum_map",
        "01_delay31_vs_period",
        "01_gait_view_slow",
        "01_gait_view_medium",
        "01_gait_view_fast",
    ],
    "02_rules_and_amputation": [
        *(f"02_rule1_{s}_{k}" for s in ("on", "off") for k in ("footfall", "phases", "legs_down")),
        "02_knockout_legs_down_slow",
        "02_knockout_legs_down_fast",
        *(f"02_L2_middle_{s}_{k}" for s in ("on", "off") for k in ("footfall", "phases")),
    ],
    "03_fitting": ["03_fit_loss", "03_fit_footfalls", "03_fly_footfalls"],
    "04_mjx_walk": [
        "04_walk_filmstrip",
        "04_walk_footfall",
        "04_amputated_filmstrip",
        "04_amputated_footfall",
    ],
}


# ----------------------------------------------------------------- callbacks, called directly


def _bar_collections(ax):
    return [c for c in ax.collections if str(c.get_gid()).startswith("swing_")]


def test_sizes_follow_the_smoke_switch(monkeypatch):
    monkeypatch.setenv(nw.SMOKE_ENV, "1")
    assert nw.smoke_mode() and nw.sizes() is nw.SMOKE
    monkeypatch.setenv(nw.SMOKE_ENV, "0")
    assert not nw.smoke_mode() and nw.sizes() is nw.FULL
    assert nw.FULL.n_velocities == 512
    assert nw.SMOKE.duration < nw.FULL.duration


def test_rule_gains_toggle_and_scale():
    np.testing.assert_allclose(nw.rule_gains(), np.ones(6))
    off = nw.rule_gains(enabled=(True, False, True, True, True, True))
    np.testing.assert_allclose(off, [1, 0, 1, 1, 1, 1])
    scaled = nw.rule_gains(scale=(2, 1, 0.5, 1, 1, 1), base=[1, 1, 1, 0, 1, 1])
    np.testing.assert_allclose(scaled, [2, 1, 0.5, 0, 1, 1])
    with pytest.raises(ValueError, match="one entry per rule"):
        nw.rule_gains(enabled=(True,) * 5)


def test_amputation_spec():
    assert nw.amputation_spec(()) == ""
    assert nw.amputation_spec(("R3", "l2")) == "L2+R3"
    with pytest.raises(ValueError, match="unknown leg"):
        nw.amputation_spec(("L4",))


def test_gait_view_footfall_has_six_rows_and_marks_the_run():
    continuum = pd.DataFrame({"velocity": [0.2, 0.6], "period_s": [1.6, 0.8], nw.DELAY: [1, 0.7]})
    fig = nw.gait_view(0.5, cfg=CFG, transient=TRANSIENT, continuum=continuum)
    footfall, delay = fig.axes[0], fig.axes[1]
    assert [t.get_text() for t in footfall.get_yticklabels()] == list(legs.LEG_NAMES)
    bars = _bar_collections(footfall)
    assert sorted(c.get_gid() for c in bars) == sorted(f"swing_{n}" for n in legs.LEG_NAMES)
    assert all(len(c.get_paths()) > 0 for c in bars), "every leg swings at 0.5 m/s"
    assert "0.50 m/s" in footfall.get_title()
    star = [c for c in delay.collections if c.get_gid() == "current"]
    assert len(star) == 1 and np.isfinite(star[0].get_offsets()).all()
    assert len(delay.collections) >= 2  # the continuum background is drawn too


def test_rules_callback_passes_toggled_gains_on():
    base = np.asarray(presets.get_preset(presets.DEFAULT_PRESET).rules.gain)
    view = nw.rules_callback(0.3, cfg=CFG, transient=TRANSIENT, rule3=False, rule1_scale=0.5)
    expected = base * np.array([0.5, 1, 0, 1, 1, 1])
    np.testing.assert_allclose(np.asarray(view.params.rules.gain), expected)
    assert set(view.figures) == {"footfall", "phases", "legs_down"}
    assert len(view.figures["footfall"].axes[0].get_yticklabels()) == 6
    phase_axes = [ax for ax in view.figures["phases"].axes if ax.get_title() in legs.LEG_NAMES]
    assert [ax.get_title() for ax in phase_axes] == list(legs.LEG_NAMES)
    legs_down = view.figures["legs_down"].axes[0]
    heights = [p.get_height() for p in legs_down.patches]
    assert len(heights) == 7 and abs(sum(heights) - 1.0) < 1e-6
    with pytest.raises(TypeError, match="unknown rule controls"):
        nw.rules_callback(0.3, cfg=CFG, rule7=False)


def test_rules_callback_amputation_removes_the_leg():
    view = nw.rules_callback(0.3, ("L2",), cfg=CFG, transient=TRANSIENT, middle_leg=False)
    np.testing.assert_array_equal(np.asarray(view.params.leg_mask), legs.parse_mask("L2"))
    assert float(view.params.rules.gain[5]) == 0.0
    labels = [t.get_text() for t in view.figures["footfall"].axes[0].get_yticklabels()]
    assert labels[1] == "L2 (absent)"
    assert np.isnan(view.summary["phase_L2"])


def test_trajectory_stick_figure_and_frame_view():
    traj = hv.trajectory(nw.make_params(velocity=0.4), CFG)
    assert traj["qpos"].shape == (CFG.n_steps, 25) and traj["swinging"].shape == (CFG.n_steps, 6)
    ok, reason = hv.walk_check(traj, 0.4)
    assert ok, reason
    i = len(traj["time"]) // 2
    pts = hv.stick_points(traj["qpos"][i])
    assert pts.shape == (6, 3, 3)
    stance = traj["swinging"][i] < 0.5
    np.testing.assert_allclose(pts[stance, 2, 2], 0.0, atol=5e-3)  # stance feet on the ground
    fig = hv.frame_view(traj, float(traj["time"][i]))
    assert fig.axes[0].name == "3d" and "red: swing" in fig.axes[0].get_title()
    strip = hv.filmstrip(traj, 3)
    assert len(strip.axes) == 3


def test_footfall_stack_one_panel_per_run():
    sw = np.zeros((300, 6))
    sw[50:80, 0] = sw[120:150, 3] = 1.0
    fig = nw.footfall_stack([(sw, 0.01, "before"), (sw, 0.02, "after")], t_span=2.0)
    assert [ax.get_title() for ax in fig.axes] == ["before", "after"]
    assert all(len(ax.get_yticklabels()) == 6 for ax in fig.axes)
    assert fig.axes[0].get_xlim() == pytest.approx((1.0, 3.0))


# ------------------------------------------------------------ notebooks, top to bottom


@pytest.fixture(scope="module")
def kernel_env(tmp_path_factory):
    """Environment of the notebook kernels: smoke mode, Agg, a shared JAX compilation cache and
    a kernelspec that runs this very interpreter."""
    base = tmp_path_factory.mktemp("notebooks")
    spec_dir = base / "jupyter" / "kernels" / "walknet-test"
    spec_dir.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    spec = {"argv": argv, "display_name": "walknet test", "language": "python"}
    (spec_dir / "kernel.json").write_text(json.dumps(spec))
    return base, {
        nw.SMOKE_ENV: "1",
        "MPLBACKEND": "Agg",
        "JAX_PLATFORMS": "cpu",
        "JUPYTER_PATH": str(base / "jupyter"),
        "JAX_COMPILATION_CACHE_DIR": str(base / "jax_cache"),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0.5",
        "PYDEVD_DISABLE_FILE_VALIDATION": "1",
    }


def _sliced(get_msg, step: float = 0.5):
    """``get_msg`` that waits in short polls: a message that arrives while nbclient handles
    widget comm traffic is otherwise sometimes not woken up for, and the cell hangs until its
    timeout (jupyter/nbclient#312); a fresh poll finds it."""

    async def get(timeout=None):
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = step if deadline is None else max(0.0, min(step, deadline - time.monotonic()))
            try:
                return await get_msg(timeout=left)
            except Empty:
                if deadline is not None and time.monotonic() >= deadline:
                    raise

    return get


def _client_class():
    import nbclient

    class Client(nbclient.NotebookClient):
        async def async_start_new_kernel_client(self):
            kc = await super().async_start_new_kernel_client()
            for channel in (kc.shell_channel, kc.iopub_channel):
                channel.get_msg = _sliced(channel.get_msg)
            return kc

    return Client


def _execute(path: Path) -> int | None:
    """Run a py:percent notebook; return the number of inline PNG outputs (None: ran as script)."""
    try:
        import jupytext
        import nbclient
    except ImportError:
        nbclient = None
    if nbclient is not None:
        notebook = jupytext.read(path)
        client = _client_class()(
            notebook,
            timeout=240,
            kernel_name="walknet-test",
            resources={"metadata": {"path": str(path.parent)}},
        )
        client.execute()
        outputs = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs]
        assert not [o for o in outputs if o.output_type == "error"]
        return sum("image/png" in o.get("data", {}) for o in outputs)
    subprocess.run([sys.executable, path.name], cwd=path.parent, env=os.environ, check=True)
    return None


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_notebook_runs_in_smoke_mode(name, kernel_env, monkeypatch):
    base, env = kernel_env
    out = base / name
    for key, value in {**env, nw.OUT_ENV: str(out)}.items():
        monkeypatch.setenv(key, value)
    n_inline = _execute(NOTEBOOK_DIR / f"{name}.py")
    for stem in FIGURES[name]:
        png = out / f"{stem}.png"
        assert png.exists(), f"{name} did not save {png.name}"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    if n_inline is not None:
        assert n_inline >= 2, f"{name} showed {n_inline} figures inline"


def test_every_notebook_is_tested():
    assert sorted(p.stem for p in NOTEBOOK_DIR.glob("*.py")) == sorted(FIGURES)
    assert not list(NOTEBOOK_DIR.glob("*.ipynb")), "commit the py:percent sources only"
