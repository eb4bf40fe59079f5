"""``walknet info`` and ``walknet --version``: what is installed and which devices JAX finds.

``walknet --version`` prints the package version and the git commit of the source (when it runs
from a checkout). ``walknet info`` adds Python, JAX / jaxlib (and the CUDA plugin, if one is
installed), MuJoCo / MuJoCo MJX, the default backend and every device JAX finds with its memory:
on a GPU the memory XLA may use on that device, on the CPU the host's physical memory. It is the
first check after a GPU install (``docs/gpu.md``): the backend must read ``gpu`` and the devices
must name the card.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform

#: Distributions whose versions ``walknet info`` reports (absent ones are left out).
DISTRIBUTIONS = (
    "jax",
    "jaxlib",
    "jax-cuda12-plugin",
    "jax-cuda13-plugin",
    "mujoco",
    "mujoco-mjx",
)


def version_line() -> str:
    """``walknet_jax <version> (git <sha>)``, without the git part outside a checkout."""
    import walknet_jax
    from walknet_jax.analysis.io import git_sha

    sha = git_sha()
    return f"walknet_jax {walknet_jax.__version__}" + ("" if sha == "unknown" else f" (git {sha})")


class VersionAction(argparse.Action):
    """``--version``: print :func:`version_line` and exit (computed only when asked for)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kwargs):
        kwargs.setdefault("help", "print the package version and git commit, and exit")
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_line())
        parser.exit()


def _versions() -> dict:
    out = {}
    for name in DISTRIBUTIONS:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def _host_memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX hosts
        return None


def device_table() -> list[dict]:
    """One dict per JAX device: ``id, platform, kind, memory_bytes, memory_source``.

    ``memory_bytes`` is XLA's ``bytes_limit`` on an accelerator (what a program may allocate
    there) and the host's physical memory on a CPU device (shared by all CPU devices).
    """
    import jax

    rows = []
    for d in jax.devices():
        stats = d.memory_stats() if d.platform != "cpu" else None
        if stats and "bytes_limit" in stats:
            memory, source = int(stats["bytes_limit"]), "device, XLA limit"
        else:
            memory, source = _host_memory_bytes(), "host"
        rows.append(
            {
                "id": d.id,
                "platform": d.platform,
                "kind": str(d.device_kind),
                "memory_bytes": memory,
                "memory_source": source,
            }
        )
    return rows


def collect() -> dict:
    """Everything ``walknet info`` reports, as a JSON-ready dict."""
    import jax

    import walknet_jax
    from walknet_jax.analysis.io import git_sha

    return {
        "walknet_jax": walknet_jax.__version__,
        "git_sha": git_sha(),
        "python": platform.python_version(),
        "versions": _versions(),
        "backend": jax.default_backend(),
        "devices": device_table(),
    }


def _gib(n: int | None) -> str:
    return "unknown" if n is None else f"{n / 2**30:.1f} GiB"


def format_info(info: dict) -> str:
    """The human-readable report of :func:`collect`'s dict."""
    sha = "" if info["git_sha"] == "unknown" else f" (git {info['git_sha']})"
    lines = [f"walknet_jax {info['walknet_jax']}{sha}", f"python      {info['python']}"]
    lines += [f"{name:11s} {v}" for name, v in info["versions"].items()]
    devices = info["devices"]
    lines.append(f"backend     {info['backend']} ({len(devices)} device(s))")
    for d in devices:
        lines.append(
            f"device {d['id']:<4d} {d['kind']} [{d['platform']}], memory {_gib(d['memory_bytes'])}"
            f" ({d['memory_source']})"
        )
    return "\n".join(lines)


def cmd_info(args) -> int:
    info = collect()
    print(json.dumps(info) if args.json else format_info(info))
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``walknet info`` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "info",
        help="package, JAX, MuJoCo versions and the devices JAX finds",
        description="Print the walknet_jax version and git commit, Python, JAX / jaxlib (and "
        "its CUDA plugin), MuJoCo / MJX versions, the default backend and every device with "
        "its memory. After a GPU install the backend must read 'gpu'.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_info)
    return p
