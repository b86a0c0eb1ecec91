"""Frozen dataclasses that are also JAX PyTrees.

``@pytree_dataclass`` makes a frozen dataclass whose fields are PyTree children,
except fields declared with ``static_field()``: those are hashable metadata (model
kinds, names) that select code paths at trace time and must not be traced.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, TypeVar, cast, dataclass_transform

import jax

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

_D = TypeVar("_D", bound="DataclassInstance")
_T = TypeVar("_T")


def static_field(**kwargs: Any) -> Any:
    """A dataclass field that is PyTree metadata (static under ``jit``)."""
    metadata = dict(kwargs.pop("metadata", {}) or {})
    metadata["static"] = True
    return dataclasses.field(metadata=metadata, **kwargs)


# the decorator makes a frozen dataclass: say so to type checkers (fields, __init__, frozen)
@dataclass_transform(frozen_default=True, field_specifiers=(dataclasses.field, static_field))
def pytree_dataclass(cls: type[_T]) -> type[_T]:
    """Decorate ``cls`` as a frozen dataclass registered as a JAX PyTree."""
    made = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cast("type[DataclassInstance]", made))  # a dataclass now
    meta = [f.name for f in fields if f.metadata.get("static", False)]
    data = [f.name for f in fields if not f.metadata.get("static", False)]
    return jax.tree_util.register_dataclass(made, data_fields=data, meta_fields=meta)


def replace(obj: _D, **changes: Any) -> _D:
    """``dataclasses.replace`` re-exported for PyTree dataclasses."""
    return dataclasses.replace(obj, **changes)


def is_traced(*trees: Any) -> bool:
    """Whether any leaf of ``trees`` is a JAX tracer (the value is being traced: jit, vmap,
    grad, or a tuned field of a controller's section)."""
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(trees))


def tree_where(cond: Any, a: _T, b: _T) -> _T:
    """``jnp.where(cond, a, b)`` leaf by leaf of two PyTrees of one structure."""
    import jax.numpy as jnp

    chosen: _T = jax.tree_util.tree_map(lambda ai, bi: jnp.where(cond, ai, bi), a, b)
    return chosen
