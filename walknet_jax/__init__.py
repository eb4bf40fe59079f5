"""walknet_jax: the Walknet stick-insect walking controller in pure JAX.

Run the default preset on the kinematic body for 20 simulated seconds and read its gait:

```python
import walknet_jax as wj

cfg = wj.Config(duration=20.0)  # kinematic body, 100 Hz control, 20 s simulated
record = wj.simulate(wj.get_preset("tuned", velocity=0.3), cfg)
summary = wj.summarize(record, cfg)  # statistics after a transient of min(10 s, 20 s / 3)
print(summary["gait_class"], round(summary["period_s"], 3), round(summary["speed_mps"], 3))
```

The public names, imported on first use (``import walknet_jax`` loads neither JAX nor MuJoCo):

- ``simulate`` — one hexapod, jitted (``rollout.rollout``) → ``Record``;
- ``summarize`` — gait statistics of one Record (``sweep.summarize``) → dict;
- ``sweep`` — velocity × amputation × start-posture sweep in memory (``sweep.sweep``) →
  (summary DataFrame, batched Record); the package ``walknet_jax.sweep`` itself is callable;
- ``fit`` — multi-start bounded optimisation of Params against a loss (``fit.fit``; its free
  parameters are ``fit.ParamSpec``, its settings ``fit.FitConfig``); the package
  ``walknet_jax.fit`` itself is callable;
- ``get_preset``, ``PRESETS`` — named parameter sets (``presets``);
- ``Params`` (every array, sweepable), ``Config`` (static), ``Record`` (``types``, ``rollout``).

``sweep`` and ``fit`` are also the names of the packages that hold them, which the package and
its scripts import (``from walknet_jax import sweep``); those packages are made callable
(``callable_module``), so ``walknet_jax.sweep(...)`` and ``walknet_jax.sweep.grid(...)`` both
work, however the package was first imported.

The layout follows the architecture (each package's docstring lists its modules):

- the vocabulary: ``types`` (Params, Config, states, sensors, commands), ``struct`` (the pytree
  dataclass), ``legs`` (leg names, geometry, masks), ``kinematics`` (and its hot path
  ``fastmath``); ``presets`` (named parameter sets); ``rollout`` (the closed loop, jitted and
  vmapped) with ``host_devices`` (the batch sharded over CPU devices);
- ``controller`` — Walknet itself, one module per box of the seed's Figs. 4–5;
- ``bodies`` — the kinematic body and MuJoCo MJX physics, terrain, the MJCF model, rendering;
- ``analysis`` — gait statistics, figures, datasets;
- ``sweep`` — in-memory sweeps and the chunked, resumable sweep engine;
- ``fit`` — fitting parameters to insect gait data;
- ``scenarios`` — the behaviours of the seed's Section 4, each with its verdict;
- ``cli`` — the ``walknet`` console script, one module per subcommand.
"""

# Underscored: a plain ``import types`` would shadow the submodule ``walknet_jax.types``.
import importlib as _importlib
import inspect as _inspect
import sys as _sys
from types import ModuleType as _ModuleType

__version__ = "0.1.0"

#: Public name → (module, attribute); attribute ``None``: the module itself.
_EXPORTS = {
    "simulate": ("walknet_jax.rollout", "rollout"),
    "summarize": ("walknet_jax.sweep", "summarize"),
    "sweep": ("walknet_jax.sweep", None),
    "fit": ("walknet_jax.fit", None),
    "get_preset": ("walknet_jax.presets", "get_preset"),
    "PRESETS": ("walknet_jax.presets", "PRESETS"),
    "Params": ("walknet_jax.types", "Params"),
    "Config": ("walknet_jax.types", "Config"),
    "Record": ("walknet_jax.rollout", "Record"),
}

__all__ = [
    "PRESETS",
    "Config",
    "Params",
    "Record",
    "__version__",
    "fit",
    "get_preset",
    "simulate",
    "summarize",
    "sweep",
]


def __getattr__(name: str):
    """Import a public name on first use (module ``__getattr__``, PEP 562)."""
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module_name, attr = _EXPORTS[name]
    module = _importlib.import_module(module_name)
    return module if attr is None else getattr(module, attr)


def __dir__() -> list[str]:
    return sorted(name for name in set(globals()) | set(__all__) if not name.startswith("_"))


class CallableModule(_ModuleType):
    """A module whose call is its function of the same name: ``walknet_jax.fit(...)`` is
    ``walknet_jax.fit.fit(...)``."""

    def __call__(self, *args, **kwargs):
        return getattr(self, self.__name__.rpartition(".")[2])(*args, **kwargs)


def callable_module(name: str) -> None:
    """Make the loaded module ``name`` callable as its function of the same last name.

    Called at the end of that module (a package: its ``__init__``), so that it holds however
    the module is first imported; ``inspect.signature`` and ``help`` of the module then show
    that function's signature.

    Args:
        name: the module's ``__name__``, e.g. ``"walknet_jax.sweep"``.
    """
    module = _sys.modules[name]
    module.__class__ = CallableModule
    module.__signature__ = _inspect.signature(getattr(module, name.rpartition(".")[2]))
