"""Frozen pytree dataclasses: the one container type of the package.

A field declared with ``static_field()`` is part of the tree structure (hashable,
not traced); every other field is a leaf (a jax or numpy array) that ``jit``,
``vmap`` and ``grad`` see. Update with ``.replace(**changes)``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import jax

T = TypeVar("T")


def static_field(**kwargs: Any) -> Any:
  """A dataclass field that is static metadata, not a pytree leaf."""
  return dataclasses.field(metadata={"static": True}, **kwargs)


def dataclass(cls: type[T]) -> type[T]:
  """Makes ``cls`` a frozen dataclass registered as a jax pytree."""
  cls = dataclasses.dataclass(frozen=True)(cls)
  fields = dataclasses.fields(cls)
  meta = [f.name for f in fields if f.metadata.get("static", False)]
  data = [f.name for f in fields if not f.metadata.get("static", False)]
  jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)

  def replace(self: T, **changes: Any) -> T:
    return dataclasses.replace(self, **changes)

  cls.replace = replace  # type: ignore[attr-defined]
  return cls
