"""Physical parameters of the paper's platform (Section V), in one object the simulator uses.

The paper gives the motor-to-motor distance (0.65 m), the quadcopter's mass with battery
(3.60 kg), and the Delta arm's masses (mounting base 0.56 kg, moving arm 0.44 kg). What it
does not give (inertia, thrust limits, motor time constant) is taken from typical values for a
quadcopter of this class and stated in each field's docstring; none of it is tuned to match a
result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError

CONTROL_PERIOD = 0.01
"""The kinematic controller's period [s]: 100 Hz, as in the paper's experiments."""
FLIGHT_CONTROLLER_TILT = float(np.deg2rad(35.0))
"""The flight controller's tilt limit [rad] (PX4's ``MPC_TILTMAX_AIR`` default, 35 deg): the
horizontal acceleration it can command is at most ``g tan(tilt)``."""
FLIGHT_CONTROLLER_TILT_DEG = float(np.rad2deg(FLIGHT_CONTROLLER_TILT))
"""The same limit [deg], as the studies report tilts."""


def _require(name: str, value: float, positive: bool) -> None:
    """``value`` finite and positive (or, with ``positive`` false, not negative).

    Raises:
        ConfigurationError: it is not, naming it.
    """
    ok = np.isfinite(value) and (value > 0 if positive else value >= 0)
    if not ok:
        what = "positive" if positive else "zero or more"
        raise ConfigurationError(f"{name} = {value!r}: expected a finite number, {what}")


def check_payload(payload: float) -> None:
    """A payload [kg] is a finite mass >= 0 (what a vehicle can lift of it:
    :meth:`PlatformParameters.check_lift`).

    Raises:
        ConfigurationError: it is not, naming the value.
    """
    if not (np.isfinite(payload) and payload >= 0.0):
        raise ConfigurationError(f"payload = {payload!r} kg: expected a mass >= 0")


@dataclass(frozen=True)
class PlatformParameters:
    """Mass properties and actuator limits of the aerial manipulator.

    Attributes:
        motor_to_motor: diagonal motor-to-motor distance [m] (paper: 0.65).
        quad_mass: quadcopter mass including the battery [kg] (paper: 3.60).
        arm_base_mass: Delta arm mounting base, fixed to the body [kg] (paper: 0.56).
        arm_moving_mass: Delta arm moving parts, lumped at the effector [kg] (paper: 0.44).
        inertia_diag: body inertia of quadcopter plus arm base about the CoG [kg m^2];
            from a 3.6 kg frame with four 0.33 m arms (a standard estimate for 650-class
            frames: about 0.06, 0.06, 0.11).
        max_thrust_per_motor: [N]; a 650-class frame with 15-inch propellers, about 2.2 times
            hover thrust in total.
        motor_time_constant: first-order motor (thrust) lag [s]; 0.03 s is typical.
        drag_coefficient: linear translational drag [N s/m].
        gravity: [m/s^2].
    """

    motor_to_motor: float = 0.65
    quad_mass: float = 3.60
    arm_base_mass: float = 0.56
    arm_moving_mass: float = 0.44
    inertia_diag: tuple[float, float, float] = (0.06, 0.06, 0.11)
    max_thrust_per_motor: float = 25.0
    motor_time_constant: float = 0.03
    drag_coefficient: float = 0.3
    gravity: float = 9.81

    def __post_init__(self) -> None:
        for name in (
            "motor_to_motor",
            "quad_mass",
            "arm_moving_mass",
            "max_thrust_per_motor",
            "motor_time_constant",
            "gravity",
        ):
            _require(name, getattr(self, name), positive=True)
        _require("arm_base_mass", self.arm_base_mass, positive=False)
        _require("drag_coefficient", self.drag_coefficient, positive=False)
        inertia = np.asarray(self.inertia_diag, dtype=float)
        if inertia.shape != (3,) or not np.all(np.isfinite(inertia) & (inertia > 0)):
            raise ConfigurationError(
                f"inertia_diag = {self.inertia_diag!r}: expected 3 positive moments [kg m^2]"
            )
        weight = self.total_mass * self.gravity
        if 4 * self.max_thrust_per_motor <= weight:
            raise ConfigurationError(
                f"max_thrust_per_motor = {self.max_thrust_per_motor:g} N: four rotors give "
                f"{4 * self.max_thrust_per_motor:g} N, not more than the vehicle's weight "
                f"{weight:.1f} N ({self.total_mass:g} kg); it cannot hover"
            )

    @property
    def total_mass(self) -> float:
        """Quadcopter plus both parts of the arm [kg]."""
        return self.quad_mass + self.arm_base_mass + self.arm_moving_mass

    @property
    def lift_capacity(self) -> float:
        """The payload [kg] whose weight, with the vehicle's, the four rotors just hold at
        full thrust: ``4 max_thrust_per_motor / gravity - total_mass`` (5.59 kg here). A
        heavier one cannot hover; one near it hovers with no thrust left to manoeuvre."""
        return 4 * self.max_thrust_per_motor / self.gravity - self.total_mass

    def check_lift(self, payload: float) -> None:
        """A payload [kg] this vehicle can hover with: a mass >= 0 below
        :attr:`lift_capacity`.

        Raises:
            ConfigurationError: it is not, naming the weight, the rotors' thrust and the
                largest payload accepted.
        """
        check_payload(payload)
        if payload >= self.lift_capacity:
            weight = (self.total_mass + payload) * self.gravity
            raise ConfigurationError(
                f"payload = {payload:g} kg: with it the vehicle weighs {weight:.1f} N, and its "
                f"four rotors give at most {4 * self.max_thrust_per_motor:g} N, so it cannot "
                f"hover; expected a payload below {self.lift_capacity:.2f} kg (the platform's "
                "max_thrust_per_motor and masses)"
            )

    @property
    def arm_length(self) -> float:
        """Distance from the CoG to each motor [m]."""
        return self.motor_to_motor / 2.0

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) body inertia [kg m^2]."""
        return np.diag(self.inertia_diag)


__all__ = [
    "CONTROL_PERIOD",
    "FLIGHT_CONTROLLER_TILT",
    "FLIGHT_CONTROLLER_TILT_DEG",
    "PlatformParameters",
]
