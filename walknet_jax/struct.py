"""Registered dataclass pytrees: the one container type of walknet_jax.

Every Params / State / Sensors / Commands object is a frozen dataclass registered with
``jax.tree_util.register_dataclass``. Array fields are pytree leaves (they are traced, vmapped and
differentiated); fields declared with ``static_field()`` are metadata (hashable, part of the
treedef) and never traced.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import jax
from typing_extensions import Self

T = TypeVar("T")


def static_field(**kwargs: Any) -> Any:
    """A dataclass field that is pytree metadata (static, hashable), not a leaf."""
    metadata = dict(kwargs.pop("metadata", {}) or {})
    metadata["static"] = True
    return dataclasses.field(metadata=metadata, **kwargs)


class PyTreeNode:
    """Base class: subclasses become frozen dataclasses registered as JAX pytrees.

    Example:
        >>> class Point(PyTreeNode):
        ...     x: jax.Array
        ...     y: jax.Array
        >>> jax.tree_util.tree_leaves(Point(1.0, 2.0))
        [1.0, 2.0]
    """

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        dataclasses.dataclass(frozen=True)(cls)
        fields = dataclasses.fields(cls)
        data = [f.name for f in fields if not f.metadata.get("static", False)]
        meta = [f.name for f in fields if f.metadata.get("static", False)]
        jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)

    def replace(self, **changes: Any) -> Self:
        """Return a copy with the given fields replaced (dataclasses.replace)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def get_path(tree: Any, path: str) -> Any:
    """Read a nested field by dotted path, e.g. ``get_path(params, "rules.r3_ipsi_slope")``.

    Raises:
        KeyError: naming the first unknown component and the fields that exist there.
    """
    node = tree
    for part in path.split("."):
        if not dataclasses.is_dataclass(node) or part not in {
            f.name for f in dataclasses.fields(node)
        }:
            names = (
                sorted(f.name for f in dataclasses.fields(node))
                if dataclasses.is_dataclass(node)
                else []
            )
            raise KeyError(f"unknown parameter path {path!r}: no field {part!r}; have {names}")
        node = getattr(node, part)
    return node


def set_path(tree: T, path: str, value: Any) -> T:
    """Return a copy of ``tree`` with the field at dotted ``path`` replaced by ``value``."""
    head, _, rest = path.partition(".")
    get_path(tree, path)  # validates the whole path with a clear error
    if not rest:
        return dataclasses.replace(tree, **{head: value})  # type: ignore[type-var]
    return dataclasses.replace(tree, **{head: set_path(getattr(tree, head), rest, value)})  # type: ignore[type-var]
