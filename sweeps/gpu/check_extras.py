"""Would ``pip install -e ".[EXTRA]"`` be satisfied by what is installed? (offline check)

For each extra of pyproject.toml named on the command line, every requirement of the extra, and
every requirement its own extras pull in (``jax[cuda12]`` → ``jax-cuda12-plugin[with-cuda]`` …),
is checked against the installed distributions; prints one line per requirement and exits 1 if
any is missing. Used by ``gpu_install_check.sh`` on machines without network.
"""

import importlib.metadata as md
import sys
from pathlib import Path

import tomllib

try:
    from packaging.requirements import Requirement
except ImportError:  # pip's own copy
    from pip._vendor.packaging.requirements import Requirement


def check(req: Requirement, seen: set, depth: int = 0) -> bool:
    key = (req.name.lower(), tuple(sorted(req.extras)))
    if key in seen:
        return True
    seen.add(key)
    try:
        version = md.version(req.name)
    except md.PackageNotFoundError:
        print(f"{'  ' * depth}MISSING {req}")
        return False
    ok = req.specifier.contains(version, prereleases=True)
    print(f"{'  ' * depth}{'ok     ' if ok else 'VERSION'} {req} (installed {version})")
    for extra in sorted(req.extras):
        for text in md.requires(req.name) or []:
            sub = Requirement(text)
            if sub.marker is not None and sub.marker.evaluate({"extra": extra}):
                ok = check(Requirement(str(sub).split(";")[0]), seen, depth + 1) and ok
    return ok


def main(extras: list[str]) -> int:
    optional = tomllib.loads(Path("pyproject.toml").read_text())["project"]["optional-dependencies"]
    status = 0
    for extra in extras:
        if extra not in optional:
            print(f"error: pyproject.toml has no extra {extra!r} (it has {', '.join(optional)})")
            return 2
        print(f"[{extra}]")
        results = [check(Requirement(r), set(), 1) for r in optional[extra]]
        print(f"[{extra}] {'satisfied' if all(results) else 'NOT satisfied'}")
        status |= not all(results)
    return status


if __name__ == "__main__":
    names = sys.argv[1:] or ["cuda", "cuda13"]
    if any(name in ("-h", "--help") for name in names):
        print(f"usage: python3 {sys.argv[0]} [EXTRA ...]  (default: cuda cuda13)\n\n{__doc__}")
        sys.exit(0)
    sys.exit(main(names))
