"""JAX's persistent compilation cache for the ``walknet`` console script.

A sweep compiles its chunk programs once (closed loop, then gait analysis): seconds on a GPU,
and on a 2-core CPU often longer than a small sweep's simulation. With the cache on disk the
next process that compiles the same programs (same static configuration, chunk size, devices
and code) loads them instead: on the 2-core development machine a 20-run sweep's compile went
from 47.9 s to 8.7 s (loaded machine; 2026-12-20). The cache key is XLA's own (the program,
its compile options, the device, the jaxlib version), so changed code never loads a stale
program.

``enable`` is called by the console script only (a library import changes nothing). The
directory is ``$WALKNET_COMPILE_CACHE``, else ``$XDG_CACHE_HOME/walknet_jax/xla`` (default
``~/.cache/walknet_jax/xla``); ``WALKNET_COMPILE_CACHE=off`` (or ``--no-compile-cache``) turns
it off, and a cache directory the user already gave JAX (``JAX_COMPILATION_CACHE_DIR``) stands.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

#: Environment variable: the cache directory, or ``off``.
ENV = "WALKNET_COMPILE_CACHE"
#: Programs that compile faster than this are not cached, s.
MIN_COMPILE_S = 1.0


def default_dir() -> Path:
    """``$XDG_CACHE_HOME/walknet_jax/xla`` (``~/.cache/walknet_jax/xla``)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "walknet_jax" / "xla"


def enable(directory: str | Path | None = None) -> Path | None:
    """Turn the persistent compilation cache on (see the module doc); call before compiling.

    Args:
        directory: cache directory (default ``$WALKNET_COMPILE_CACHE`` or :func:`default_dir`).

    Returns:
        the directory in use, or ``None`` where it is off or JAX already has one.
    """
    if os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir:
        return None
    setting = str(directory or os.environ.get(ENV) or default_dir())
    if setting.lower() in ("off", "0", "none", ""):
        return None
    path = Path(setting).expanduser()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:  # read-only home, …: compile as usual
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_S)
    return path
