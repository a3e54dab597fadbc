"""Controllers by name, so the simulator, the CLI and the notebooks can run any method."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..allocation.allocator import ReferenceAllocator
from ..exceptions import ConfigurationError
from ..tracking.gains import TrackingGains
from .base import Controller
from .preset import PresetController

ControllerFactory = Callable[[ReferenceAllocator, TrackingGains, dict[str, Any]], Controller]

_FACTORIES: dict[str, ControllerFactory] = {
    "preset": lambda allocator, gains, _opts: PresetController(allocator, gains),
}


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Make ``factory(allocator, gains, options)`` available as method ``name``."""
    _FACTORIES[name] = factory


def available_methods() -> list[str]:
    """The registered method names."""
    return list(_FACTORIES)


def make_controller(
    method: str,
    allocator: ReferenceAllocator,
    gains: TrackingGains,
    options: dict[str, Any] | None = None,
) -> Controller:
    """A controller by method name.

    Raises:
        ConfigurationError: an unknown method (the error lists the available ones).
    """
    try:
        factory = _FACTORIES[method]
    except KeyError:
        raise ConfigurationError(
            f"unknown method {method!r}; available methods: {', '.join(_FACTORIES)}"
        ) from None
    return factory(allocator, gains, options or {})


__all__ = ["available_methods", "make_controller", "register_controller"]
