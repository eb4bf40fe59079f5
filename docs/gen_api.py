"""Write one API reference page per module of walknet_jax (run by mkdocs-gen-files at build).

Pages go to ``API/`` in the site (``API/index.md`` for the package, ``API/controller/rules.md``,
``API/bodies/index.md`` …), so a module added, moved or renamed is documented without editing
the docs; each page renders the module's docstrings with mkdocstrings.
"""

from pathlib import Path

import mkdocs_gen_files

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "walknet_jax"

for path in sorted(PACKAGE.rglob("*.py")):
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[-1] == "__main__":
        continue
    if parts[-1] == "__init__":
        parts = parts[:-1]
        page = Path("API", *parts[1:], "index.md")
    else:
        page = Path("API", *parts[1:]).with_suffix(".md")
    module = ".".join(parts)
    with mkdocs_gen_files.open(page, "w") as f:
        f.write(f"# `{module}`\n\n::: {module}\n")
    mkdocs_gen_files.set_edit_path(page, path.relative_to(ROOT))
