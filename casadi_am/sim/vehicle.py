"""The vehicle a scenario flies: robot, platform, limits, servos and flight controller.

A scenario file describes its own vehicle in five optional tables, each key a field of the
dataclass it fills (a key left out keeps the default robot's value):

- ``[robot]``: ``p_C_B`` (the Delta base in the body frame [m]) and ``four_bar`` (``false``:
  the servos drive the joints directly); ``[robot.delta]``: the
  :class:`~casadi_am.model.delta.DeltaGeometry` (radii, arm lengths [m], joint range
  [rad]); ``[robot.four_bar]``: the :class:`~casadi_am.model.fourbar.FourBar` (link
  lengths [m], offsets [rad], ``branch``).
- ``[platform]``: :class:`~casadi_am.model.platform.PlatformParameters` (masses [kg],
  inertia [kg m^2], rotor spacing [m], thrust [N], motor time constant [s], drag, gravity).
- ``[limits]``: :class:`~casadi_am.allocation.limits.Limits` (flight volume, arm box [m],
  velocities [m/s], accelerations [m/s^2], approach times [s]).
- ``[servo]``: :class:`~casadi_am.sim.plant.ServoParameters` (time constants [s], rate
  limit [rad/s]).
- ``[flight_controller]``: :class:`~casadi_am.sim.flight_controller.FlightControllerGains`
  (its gains and ``tilt_max`` [rad]).

Each value is checked as the dataclass checks it, and an error names the file, the table
and the key. ``docs/vehicles.md`` has a second robot written this way.

Beside them, ``[calibration.<plant>]`` (:mod:`casadi_am.sim.calibration_table`) holds the
closed-loop numbers measured for the vehicle on a plant (``casadi-am calibrate``), which the
designer then judges it with.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..allocation.limits import Limits
from ..exceptions import CasadiAmError, ConfigurationError, is_real
from ..model.chain import AerialManipulator, default_robot
from ..model.delta import DeltaArm, DeltaGeometry
from ..model.fourbar import FourBar
from ..model.platform import PlatformParameters
from ..tracking.feasibility import Capacity
from .calibration_table import Calibration, parse_calibration
from .flight_controller import FlightControllerGains
from .plant import ServoParameters
from .plants import DEFAULT_PLANT, plant_capacity

TABLES = ("robot", "platform", "limits", "servo", "flight_controller")
"""The scenario file's vehicle tables."""
CALIBRATION = "calibration"
"""The scenario file's table of the closed-loop numbers measured for its vehicle."""


@dataclass(frozen=True)
class Vehicle:
    """What a scenario flies (the default robot of the shipped experiments by default).

    Attributes:
        robot: the kinematic model (Delta arm, four-bar linkages, mount).
        platform: mass properties and rotors.
        limits: the allocation's position, velocity and acceleration limits.
        servo: the arm's servos.
        flight_controller: the cascaded flight controller's gains and tilt limit.
        tables: the scenario file's vehicle tables as read (``{}`` for the default
            vehicle): two vehicles with the same tables are the same vehicle.
        calibration: per plant, the closed-loop numbers measured for this vehicle
            (``[calibration.<plant>]``, :mod:`casadi_am.sim.calibration_table`), which the
            designer uses in place of the plant's; not part of the vehicle's identity (they
            change no flight).
    """

    robot: AerialManipulator = field(default_factory=default_robot)
    platform: PlatformParameters = field(default_factory=PlatformParameters)
    limits: Limits = field(default_factory=Limits)
    servo: ServoParameters = field(default_factory=ServoParameters)
    flight_controller: FlightControllerGains = field(default_factory=FlightControllerGains)
    tables: dict[str, Any] = field(default_factory=dict, compare=False)
    calibration: dict[str, Calibration] = field(default_factory=dict, compare=False)

    @property
    def key(self) -> str:
        """A key naming this vehicle (its tables, canonically): ``""`` for the default."""
        return json.dumps(self.tables, sort_keys=True) if self.tables else ""

    def capacity(self, plant: str = DEFAULT_PLANT, limits: Limits | None = None) -> Capacity:
        """What this vehicle delivers, as the designer judges it
        (:func:`~casadi_am.sim.plants.plant_capacity`): its allocation's limits (or
        ``limits``), its platform and its flight controller's tilt limit, with the closed-loop
        errors measured on ``plant`` (this vehicle's own, where its ``calibration`` has
        them for ``plant``; the plant's, measured with the default robot, otherwise).

        Raises:
            UnknownPlantError: ``plant`` is not registered.
        """
        tilt = self.flight_controller.tilt_max
        cap = plant_capacity(plant, limits or self.limits, self.platform, tilt)
        own = self.calibration.get(plant)
        return cap if own is None else own.applied(cap)

    def with_flight_controller(self, **overrides: Any) -> Vehicle:
        """A copy whose flight controller has ``overrides`` (fields of
        :class:`~casadi_am.sim.flight_controller.FlightControllerGains`), recorded in its
        ``[flight_controller]`` table so that its :attr:`key` tells the two apart.

        Raises:
            ConfigurationError: an unknown field or a value the gains refuse.
        """
        known = {f.name for f in dataclasses.fields(FlightControllerGains)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ConfigurationError(
                f"flight controller: unknown key(s) {', '.join(unknown)}; known keys: "
                f"{', '.join(sorted(known))}"
            )
        table = {**self.tables.get("flight_controller", {}), **overrides}
        return dataclasses.replace(
            self,
            flight_controller=dataclasses.replace(self.flight_controller, **overrides),
            tables={**self.tables, "flight_controller": table},
        )

    def simulator_parts(self) -> dict[str, Any]:
        """The keyword arguments of :class:`~casadi_am.sim.simulator.Simulator` for it."""
        return {
            "robot": self.robot,
            "platform": self.platform,
            "limits": self.limits,
            "servo": self.servo,
            "gains": self.flight_controller,
        }


def _value(default: Any, value: Any, where: str, key: str) -> Any:
    """``value`` in the type of the field's ``default``: a number, a string, a flag, or a list
    of numbers as long as the default's (a tuple or an array)."""
    if isinstance(default, bool) or isinstance(value, bool):
        if isinstance(default, bool) and isinstance(value, bool):
            return value
    elif isinstance(default, str):
        if isinstance(value, str):
            return value
    elif isinstance(default, int | float):
        if is_real(value):
            return float(value)
    elif (
        isinstance(value, list)
        and len(value) == np.size(default)
        and all(is_real(v) for v in value)
    ):
        floats = [float(v) for v in value]
        return tuple(floats) if isinstance(default, tuple) else np.array(floats)
    raise ConfigurationError(
        f"{where}: {key} = {value!r}: expected {_kind(default)} (default {_shown(default)})"
    )


def _per_axis(value: Any, where: str, key: str, default: Any) -> Any:
    """A limit: one number for every axis, or a list of three (``Limits`` broadcasts)."""
    items = value if isinstance(value, list) else [value]
    if len(items) in (1, 3) and all(is_real(v) for v in items):
        return float(value) if not isinstance(value, list) else np.array(value, dtype=float)
    raise ConfigurationError(
        f"{where}: {key} = {value!r}: expected a finite number (every axis) or a list of 3 "
        f"(x, y, z) (default {_shown(default)})"
    )


def _kind(default: Any) -> str:
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, str):
        return "a string"
    if isinstance(default, int | float):
        return "a finite number"
    return f"a list of {np.size(default)} finite numbers"


def _shown(default: Any) -> str:
    return json.dumps(np.asarray(default).tolist() if not isinstance(default, str) else default)


def _default(f: dataclasses.Field[Any]) -> Any:
    """A field's default as declared (a scalar where the class broadcasts one)."""
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


def _check_keys(table: Any, known: Sequence[str], where: str) -> None:
    """``table`` a table of ``known`` keys only.

    Raises:
        ConfigurationError: not a table, or a key it does not know (listing the known ones).
    """
    if not isinstance(table, dict):
        raise ConfigurationError(f"{where}: expected a table, got {table!r}")
    for key in table:
        if key not in known:
            raise ConfigurationError(
                f"{where}: unknown key {key!r}; known keys: {', '.join(known)}"
            )


def build_table(cls: type, table: Any, where: str, per_axis: bool = False) -> Any:
    """``cls`` from ``table``: each key a field (every other field its default), checked by
    type here (``per_axis``: every field one number or three, as ``Limits`` takes them) and
    by ``cls`` itself."""
    defaults = {f.name: _default(f) for f in dataclasses.fields(cls)}
    _check_keys(table, sorted(defaults), where)
    kwargs = {}
    for key, value in table.items():
        if per_axis:
            kwargs[key] = _per_axis(value, where, key, defaults[key])
        else:
            kwargs[key] = _value(defaults[key], value, where, key)
    try:
        return cls(**kwargs)
    except (CasadiAmError, ValueError, TypeError) as err:
        raise ConfigurationError(f"{where}: {err}") from err


def _robot(table: Any, source: str) -> AerialManipulator:
    """``[robot]``, with ``[robot.delta]`` and ``[robot.four_bar]`` (or ``four_bar = false``)."""
    where = f"{source} [robot]"
    _check_keys(table, ("delta", "four_bar", "p_C_B"), where)
    geometry = build_table(DeltaGeometry, table.get("delta", {}), f"{source} [robot.delta]")
    four_bar = table.get("four_bar", {})
    if four_bar is False:
        linkage = None
    elif isinstance(four_bar, dict):
        linkage = build_table(FourBar, four_bar, f"{source} [robot.four_bar]")
    else:
        raise ConfigurationError(
            f"{where}: four_bar = {four_bar!r}: expected a table ([robot.four_bar]) or false "
            "(servos on the joints)"
        )
    mount = default_robot().p_C_B
    if "p_C_B" in table:
        mount = _value(mount, table["p_C_B"], where, "p_C_B")
    try:
        return AerialManipulator(arm=DeltaArm(geometry, linkage), p_C_B=mount)
    except (CasadiAmError, ValueError) as err:
        raise ConfigurationError(f"{where}: {err}") from err


def parse_vehicle(data: dict[str, Any], source: str) -> Vehicle:
    """The :class:`Vehicle` of a parsed scenario file (its :data:`TABLES`; the default
    vehicle where it has none).

    Raises:
        ConfigurationError: a table that is not one, an unknown key, a value of the wrong
            kind or one its dataclass refuses (a negative length, crossing limits, an arm box
            outside the workspace, too little thrust to hover), naming file, table and key.
    """
    tables = {name: data[name] for name in TABLES if name in data}
    calibration = parse_calibration(data.get(CALIBRATION, {}), source)
    if not tables:
        return Vehicle(calibration=calibration)
    robot = _robot(tables.get("robot", {}), source)
    limits = build_table(Limits, tables.get("limits", {}), f"{source} [limits]", per_axis=True)
    try:
        limits.check_arm_box(robot.arm)
    except CasadiAmError as err:
        raise ConfigurationError(f"{source} [limits]: {err}") from err
    return Vehicle(
        robot=robot,
        platform=build_table(
            PlatformParameters, tables.get("platform", {}), f"{source} [platform]"
        ),
        limits=limits,
        servo=build_table(ServoParameters, tables.get("servo", {}), f"{source} [servo]"),
        flight_controller=build_table(
            FlightControllerGains,
            tables.get("flight_controller", {}),
            f"{source} [flight_controller]",
        ),
        tables=tables,
        calibration=calibration,
    )


__all__ = ["CALIBRATION", "TABLES", "Vehicle", "parse_vehicle"]
