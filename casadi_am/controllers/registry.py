"""Controllers by name, so the simulator, the CLI and the notebooks can run any method."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..allocation.allocator import ReferenceAllocator
from ..exceptions import ConfigurationError
from ..tracking.gains import TrackingGains
from .base import Controller
from .clik import ClikController
from .mpc import MpcController, MpcSettings
from .preset import PresetController

ControllerFactory = Callable[[ReferenceAllocator, TrackingGains, dict[str, Any]], Controller]


def _clik(allocator: ReferenceAllocator, _gains: TrackingGains, opts: dict[str, Any]) -> Controller:
    return ClikController(allocator, Kp=opts.get("Kp", 1.0), Kd=opts.get("Kd", 0.0))


def _mpc(allocator: ReferenceAllocator, _gains: TrackingGains, opts: dict[str, Any]) -> Controller:
    settings = MpcSettings(
        horizon=int(opts.get("horizon", MpcSettings.horizon)),
        tracking_weight=float(opts.get("tracking_weight", MpcSettings.tracking_weight)),
        backend=str(opts.get("backend", MpcSettings.backend)),
    )
    return MpcController(allocator, settings)


_FACTORIES: dict[str, ControllerFactory] = {
    "preset": lambda allocator, gains, _opts: PresetController(allocator, gains),
    "clik": _clik,
    "mpc": _mpc,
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
