"""Controllers by name, so the simulator, the CLI and the notebooks can run any method."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..allocation.allocator import ReferenceAllocator
from ..exceptions import ConfigurationError
from ..tracking.gains import TrackingGains
from .base import Controller
from .clik import ClikController, ClikSettings
from .mpc import MpcController, MpcSettings
from .mpc_generated import GeneratedMpcController, generated_solver
from .options import settings_from_options
from .preset import PresetController

ControllerFactory = Callable[[ReferenceAllocator, TrackingGains, dict[str, Any]], Controller]


_SETTINGS: dict[str, type | None] = {"preset": None, "clik": ClikSettings, "mpc": MpcSettings}
"""Each built-in method's settings dataclass (``None``: the method takes no options)."""


def check_options(method: str, options: dict[str, Any] | None, where: str) -> None:
    """Validate a ``[methods.<method>]`` table as the method's factory will read it.

    Raises:
        ConfigurationError: an unknown method, an unknown key or a value of the wrong type,
            naming ``where``.
    """
    if method not in _FACTORIES:
        raise ConfigurationError(
            f"{where}: unknown method {method!r}; available methods: {', '.join(_FACTORIES)}"
        )
    cls = _SETTINGS.get(method)
    if cls is None and options and method in _SETTINGS:
        raise ConfigurationError(
            f"{where}: the {method} method takes no options (its gains are the [gains] table)"
        )
    if cls is not None:
        settings_from_options(cls, options, where)


def _clik(allocator: ReferenceAllocator, _gains: TrackingGains, opts: dict[str, Any]) -> Controller:
    s = settings_from_options(ClikSettings, opts, "[methods.clik]")
    return ClikController(allocator, Kp=s.Kp, Kd=s.Kd, rate_filter=s.rate_filter)


def _mpc(allocator: ReferenceAllocator, _gains: TrackingGains, opts: dict[str, Any]) -> Controller:
    # The MPC's QP backend is the allocator's unless its options name one (c-daqp: the C step).
    opts = {"backend": allocator.backend.name, **opts}
    settings = settings_from_options(MpcSettings, opts, "[methods.mpc]")
    if generated_solver(settings.backend) is not None:  # c-daqp: the MPC's C step
        return GeneratedMpcController(allocator, settings)
    return MpcController(allocator, settings)


def _preset(
    allocator: ReferenceAllocator, gains: TrackingGains, opts: dict[str, Any]
) -> Controller:
    if opts:
        raise ConfigurationError(
            f"[methods.preset]: unknown keys {', '.join(sorted(opts))}; the preset method's "
            "gains are the [gains] table (Lambda, K, delta_E)"
        )
    return PresetController(allocator, gains)


_FACTORIES: dict[str, ControllerFactory] = {
    "preset": _preset,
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


__all__ = ["available_methods", "check_options", "make_controller", "register_controller"]
