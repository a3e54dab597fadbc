"""Pickling a model as its parameters: its cached CasADi Functions are rebuilt on demand."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Hashable
from functools import cached_property
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

_MEMO = "_memo"
"""The instance attribute of :meth:`ParametersPickle.memo`'s values."""


class ParametersPickle:
    """Mixin: pickle without the values of the class's ``cached_property`` attributes.

    The model classes cache their CasADi Functions (SWIG objects, which do not pickle); a
    model is its parameters, so a copy in another process (a study's worker) rebuilds them
    the first time they are asked for. Works with frozen dataclasses too (``__setstate__``
    writes the instance dictionary directly).
    """

    def memo(self, key: Hashable, make: Callable[[], T]) -> T:
        """``make()``, computed once per ``key`` for this model object and kept with it
        (not pickled): what is built from the model and a few settings (an allocator's
        symbolic Functions, a workspace check) is built once per process, not once per run.
        ``key`` must name everything ``make`` reads besides the model."""
        store: dict[Hashable, Any] = self.__dict__.setdefault(_MEMO, {})
        if key not in store:
            store[key] = make()
        return store[key]  # type: ignore[no-any-return]

    def __getstate__(self) -> dict[str, Any]:
        cached = {
            name
            for cls in type(self).__mro__
            for name, attr in vars(cls).items()
            if isinstance(attr, cached_property)
        } | {_MEMO}
        return {k: v for k, v in self.__dict__.items() if k not in cached}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)


def value_key(value: Any) -> Hashable:
    """An exact, hashable key of a settings value: a dataclass by its type and fields, an
    array by its shape, type and bytes, a sequence by its items (``repr`` would round an
    array's entries to 8 digits, and takes a millisecond for a dataclass of arrays)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (
            type(value).__qualname__,
            *(value_key(getattr(value, f.name)) for f in dataclasses.fields(value)),
        )
    if isinstance(value, np.ndarray):
        return (value.shape, value.dtype.str, value.tobytes())
    if isinstance(value, list | tuple):
        return tuple(value_key(v) for v in value)
    return value  # type: ignore[no-any-return]
