"""The disturbances of a simulation, by name: what a robustness grid sweeps.

Each disturbance is a plant or sensor parameter, zero (or one, for the noise multiplier) in
every shipped scenario, so that the scenarios are unchanged:

==========  ===================================================================  ==========
name        physical meaning                                                     unit
==========  ===================================================================  ==========
wind        steady wind along the inertial x axis (drag pushes the base)         m/s
gust        standard deviation of the gusts on each axis (Ornstein-Uhlenbeck,     m/s
            2 s correlation time)
payload     mass at the effector that neither the flight controller nor the      kg
            kinematic controllers know about (the vehicle took it on and has
            hovered with it: the flight controller's integrator holds its weight)
latency     control periods between a measurement and the controller's use of it  periods
noise       multiplier of every sensor noise of the paper (GPS, gyroscope,        -
            accelerometer)
dispersion  multiplier of the spreads of how flights differ (initial hover, the  -
            true vehicle's parameters, sensor biases:
            :class:`~casadi_am.sim.dispersion.Dispersion`); 0: none
==========  ===================================================================  ==========

Adding one is one entry of :data:`DISTURBANCES`: its meaning, unit, default grid and how it
changes the :class:`~casadi_am.sim.settings.SimulationSettings`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..exceptions import ConfigurationError
from .dispersion import Dispersion
from .sensors import Wind
from .settings import SimulationSettings

Apply = Callable[[SimulationSettings, float], SimulationSettings]


class Disturbance(NamedTuple):
    """One disturbance a study can vary.

    Attributes:
        meaning: what it is, for tables and axis labels.
        unit: its unit.
        grid: the default values of a robustness axis.
        apply: ``apply(settings, value)``: the settings with this disturbance at ``value``.
        whole: the values must be whole numbers (periods).
    """

    meaning: str
    unit: str
    grid: tuple[float, ...]
    apply: Apply
    whole: bool = False


def _wind(s: SimulationSettings, v: float) -> SimulationSettings:
    return replace(
        s, wind=Wind((v, s.wind.mean[1], s.wind.mean[2]), s.wind.gust_std, s.wind.gust_time)
    )


def _gust(s: SimulationSettings, v: float) -> SimulationSettings:
    return replace(s, wind=Wind(s.wind.mean, v, s.wind.gust_time))


DISTURBANCES: dict[str, Disturbance] = {
    "wind": Disturbance("steady wind along x", "m/s", (0.0, 1.0, 2.0, 3.0, 4.0), _wind),
    "gust": Disturbance("gust standard deviation", "m/s", (0.0, 0.5, 1.0, 1.5, 2.0), _gust),
    "payload": Disturbance(
        "unmodelled payload at the effector",
        "kg",
        (0.0, 0.1, 0.2, 0.3, 0.4),
        lambda s, v: replace(s, payload=v),
    ),
    "latency": Disturbance(
        "measurement latency",
        "periods",
        (0.0, 1.0, 2.0, 3.0, 4.0),
        lambda s, v: replace(s, latency=int(v)),
        whole=True,
    ),
    "noise": Disturbance(
        "sensor-noise multiplier",
        "x",
        (1.0, 5.0, 10.0, 20.0, 50.0),
        lambda s, v: replace(s, noise=s.noise.scaled(v)),
    ),
    "dispersion": Disturbance(
        "dispersion multiplier",
        "x",
        (0.0, 0.5, 1.0, 1.5, 2.0),
        lambda s, v: replace(s, dispersion=Dispersion().scaled(v)),
    ),
}
"""The disturbances by name; adding one is one entry here."""


def disturbance(name: str) -> Disturbance:
    """The disturbance ``name``.

    Raises:
        ConfigurationError: an unknown name (the known ones are listed).
    """
    if name not in DISTURBANCES:
        raise ConfigurationError(f"unknown disturbance {name!r}; known: {', '.join(DISTURBANCES)}")
    return DISTURBANCES[name]


def check_disturbance(name: str, values: Sequence[float]) -> tuple[float, ...]:
    """``values`` of disturbance ``name``, checked.

    Raises:
        ConfigurationError: an unknown name (the known ones are listed), a negative value,
            a whole-number disturbance (latency) given a fraction.
    """
    entry = disturbance(name)
    vals = tuple(float(v) for v in values)
    if not vals:
        raise ConfigurationError(f"{name}: give at least one value")
    if any(not np.isfinite(v) or v < 0 for v in vals):
        raise ConfigurationError(f"{name} values {list(vals)}: expected numbers >= 0")
    if entry.whole and any(v != int(v) for v in vals):
        raise ConfigurationError(f"{name} values {list(vals)}: expected whole {entry.unit}")
    return vals


def disturbed_settings(base: SimulationSettings, values: dict[str, float]) -> SimulationSettings:
    """``base`` with the disturbances ``values`` (names of :data:`DISTURBANCES`) applied.

    Raises:
        ConfigurationError: an unknown name.
    """
    settings = base
    for name, value in values.items():
        settings = disturbance(name).apply(settings, value)
    return settings


__all__ = [
    "DISTURBANCES",
    "Disturbance",
    "check_disturbance",
    "disturbance",
    "disturbed_settings",
]
