"""Pickling a model as its parameters: its cached CasADi Functions are rebuilt on demand."""

from __future__ import annotations

from functools import cached_property
from typing import Any


class ParametersPickle:
    """Mixin: pickle without the values of the class's ``cached_property`` attributes.

    The model classes cache their CasADi Functions (SWIG objects, which do not pickle); a
    model is its parameters, so a copy in another process (a study's worker) rebuilds them
    the first time they are asked for. Works with frozen dataclasses too (``__setstate__``
    writes the instance dictionary directly).
    """

    def __getstate__(self) -> dict[str, Any]:
        cached = {
            name
            for cls in type(self).__mro__
            for name, attr in vars(cls).items()
            if isinstance(attr, cached_property)
        }
        return {k: v for k, v in self.__dict__.items() if k not in cached}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
