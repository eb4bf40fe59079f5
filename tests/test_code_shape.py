"""Shape of the package: no function over 80 lines, no import cycle among its modules.

Both are read from the source with ``ast`` (nothing is imported):

- **Function length**: every ``def`` / ``async def`` in ``walknet_jax/`` — module functions,
  methods and nested functions alike — spans at most ``MAX_LINES`` lines, counted from its
  ``def`` line (decorators excluded) to its last line (``end_lineno − lineno + 1``, docstring
  and comments included). ``ALLOWED_LONG`` names the only exceptions, as ``path:qualname``;
  an entry that is no longer too long fails too, so the list only shrinks.
- **Import cycles**: the graph has an edge A → B for every import of a ``walknet_jax`` module B
  written anywhere in module A — at module level, inside functions (a function-local import
  that closes a cycle only hides it) and under ``if TYPE_CHECKING``. ``from walknet_jax.p
  import name`` is an edge to the module ``walknet_jax.p.name`` where that is a module, else
  to ``walknet_jax.p`` (a package's ``__init__``); relative imports are resolved against the
  importing module's package. A package is not taken to depend on its parent packages (Python
  runs the parent's ``__init__`` first, but a submodule importing a sibling through a
  partially initialised parent is no cycle). Modules loaded by name at run time
  (``importlib.import_module``, the package's lazy public API) are not import statements and
  are not counted. The graph must be acyclic.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "walknet_jax"
MAX_LINES = 80
#: Functions allowed over MAX_LINES (``path:qualname``, e.g. ``"walknet_jax/rollout.py:rollout"``):
#: none. An entry is a debt to pay, not a licence: the test fails once it is paid.
ALLOWED_LONG: frozenset[str] = frozenset()


def _sources() -> dict[str, Path]:
    """Dotted module name → file, for every module of the package."""
    modules = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


MODULES = _sources()


def _functions(tree: ast.AST, prefix: str = ""):
    """(qualname, node) of every function in ``tree``, nested ones included."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            name = f"{prefix}{node.name}"
            yield name, node
            yield from _functions(node, f"{name}.")
        elif isinstance(node, ast.ClassDef):
            yield from _functions(node, f"{prefix}{node.name}.")
        else:
            yield from _functions(node, prefix)


def long_functions(max_lines: int = MAX_LINES) -> dict[str, int]:
    """``path:qualname`` → length in lines of every function over ``max_lines``."""
    found = {}
    for path in MODULES.values():
        rel = path.relative_to(PACKAGE.parent).as_posix()
        for name, node in _functions(ast.parse(path.read_text(), str(path))):
            lines = node.end_lineno - node.lineno + 1
            if lines > max_lines:
                found[f"{rel}:{name}"] = lines
    return found


def _package_of(module: str) -> str:
    return module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]


def _imported(module: str, node: ast.AST) -> set[str]:
    """The ``walknet_jax`` modules that one import statement of ``module`` names."""
    if isinstance(node, ast.Import):
        return {a.name for a in node.names if a.name in MODULES}
    if not isinstance(node, ast.ImportFrom):
        return set()
    base = node.module or ""
    if node.level:
        package = _package_of(module).split(".")
        package = package[: len(package) - (node.level - 1)]
        base = ".".join(package + ([base] if base else []))
    if base not in MODULES:
        return set()
    return {f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names}


def import_graph() -> dict[str, set[str]]:
    """Module → the package modules it imports anywhere in its source (itself excluded)."""
    graph = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(), str(path))
        deps = set().union(*(_imported(module, n) for n in ast.walk(tree)))
        graph[module] = deps - {module}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_function_over_80_lines():
    offenders = {k: n for k, n in long_functions().items() if k not in ALLOWED_LONG}
    listed = "\n".join(f"  {k}: {n} lines" for k, n in sorted(offenders.items()))
    assert not offenders, f"functions over {MAX_LINES} lines (split them):\n{listed}"


def test_allow_list_holds_only_long_functions():
    stale = ALLOWED_LONG - set(long_functions())  # split, renamed or removed
    assert not stale, (
        f"not (or no longer) over {MAX_LINES} lines, remove from ALLOWED_LONG: {stale}"
    )


def test_no_import_cycles():
    found = cycles(import_graph())
    listed = "\n".join("  " + " ↔ ".join(c) for c in found)
    assert not found, f"import cycles among walknet_jax modules:\n{listed}"


def test_the_checks_see_what_they_claim():
    # The graph holds module-level and function-local imports, and the cycle finder finds a
    # cycle that passes through three modules.
    graph = import_graph()
    assert "walknet_jax.controller" in graph["walknet_jax.rollout"]
    assert (
        "walknet_jax.analysis.gait_device" in graph["walknet_jax.sweep.engine"]
    )  # inside a function
    assert "walknet_jax.bodies.terrain" in graph["walknet_jax.bodies.mjx_body"]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    # Nested functions and methods are measured; a 3-line function is not flagged at 2.
    src = "class A:\n    def f(self):\n        def g():\n            pass\n        return g\n"
    names = {name: n.end_lineno - n.lineno + 1 for name, n in _functions(ast.parse(src))}
    assert names == {"A.f": 4, "A.f.g": 2}
    assert long_functions(max_lines=10_000) == {}
