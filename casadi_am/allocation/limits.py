"""Physical limits of the aerial manipulator, in SI units, for the allocation state
``s = [p_B; p_E^D]`` (base position, inertial frame; effector position, Delta frame).

Defaults (the paper gives none; these fit its platform and the default Delta arm):

- flight volume: |x|, |y| <= 5 m, and 0.3 m to 5 m above the ground (z is down:
  ``-5 <= z <= -0.3``);
- Delta box: |x|, |y| <= 0.08 m, 0.20 <= z <= 0.28 m, inside the default arm's workspace
  (which holds |x|, |y| <= 0.09 m, 0.19 <= z <= 0.29 m) with a 1 cm margin;
- base speed 1.5 m/s laterally, 1.0 m/s vertically (PX4's manual-position limits for a
  careful manipulation flight); base acceleration 2.0 m/s^2 on x and on y, 2.5 m/s^2 on z
  (about a quarter g). The bound is per axis, so a diagonal start may ask 2.8 m/s^2
  horizontally; the flight controller's velocity loop adds to what it asks, and at 2.5 m/s^2
  on x and y static point's diagonal start peaked at 32-34 deg of tilt, next to the flight
  controller's 35 deg, leaving no tilt for an unmodelled payload. The horizontal value is
  the choice of a two-plant protocol (static point under wind and payload, tuning seeds
  1000-1002, the anchor share's rule: the most runs inside the envelope; 2.0 kept 54 of 54,
  2.5 kept 51, 1.5 and 1.75 kept 52: ``docs/robustness.md``); z keeps 2.5 (the tilt does
  not depend on it, and 1.5 on z makes the designer refuse peg-in-hole);
- arm effector speed 0.5 m/s and acceleration 5 m/s^2 (hobby servos at 0.1 s/60 deg on
  0.12 m upper arms reach about 1 m/s; half of it leaves room for the lag);
- approach times of the position limits (how the allocation's velocity box stands in for
  them, :mod:`casadi_am.allocation.box`): one control period for the base (the cited
  paper's bound; the flight volume is never near), 4 s for the arm. With the one-period
  bound the arm runs into its box at full speed, its velocity collapses within one period,
  and the QP hands the motion to the base at the base's acceleration limit: the base's
  acceleration feed-forward jumps by 2.5 m/s^2 and the base tilts by up to 7 deg
  (peg-in-hole, measured). Approached with a time constant the arm slows down as it nears
  its box and the base takes over smoothly; the value was chosen by the allocation's tuning
  protocol (:func:`casadi_am.studies.tuning.tune_allocation`; its criterion differs by less
  than 1 % between 2 and 4 s, and is 10 % worse at 0.3 s).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import LimitsError, UnreachableError
from ..model._cache import value_key
from ..model.delta import DeltaArm
from ..model.platform import FLIGHT_CONTROLLER_TILT, PlatformParameters
from ..tracking.feasibility import ARM_MARGIN, BASE_MARGIN, Capacity


def _vec(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or np.any(np.isnan(arr)):
        raise LimitsError(name, arr, arr, f"{name} = {arr!r}: expected 3 numbers (no NaN)")
    return arr


@dataclass(frozen=True)
class Limits:
    """Position, velocity and acceleration limits.

    Attributes:
        base_lower, base_upper: (3,) flight volume for ``p_B`` [m], inertial frame.
        arm_lower, arm_upper: (3,) box for ``p_E^D`` [m], Delta frame; must lie inside the
            arm's workspace.
        base_velocity: (3,) ``|pdot_B|`` limit per axis [m/s].
        arm_velocity: (3,) ``|pdot_E^D|`` limit per axis [m/s].
        base_acceleration: (3,) ``|pddot_B|`` limit per axis [m/s^2].
        arm_acceleration: (3,) ``|pddot_E^D|`` limit per axis [m/s^2].
        base_approach_time: (3,) time constant with which the base's position limits are
            approached [s]; values below the control period mean one period.
        arm_approach_time: (3,) the same for the arm's box [s]; the default, 2 s, is the
            allocation protocol's choice (4 s on the plant before its two-body coupling).
    """

    base_lower: Any = field(default_factory=lambda: np.array([-5.0, -5.0, -5.0]))
    base_upper: Any = field(default_factory=lambda: np.array([5.0, 5.0, -0.3]))
    arm_lower: Any = field(default_factory=lambda: np.array([-0.08, -0.08, 0.20]))
    arm_upper: Any = field(default_factory=lambda: np.array([0.08, 0.08, 0.28]))
    base_velocity: Any = field(default_factory=lambda: np.array([1.5, 1.5, 1.0]))
    arm_velocity: Any = 0.5
    base_acceleration: Any = field(default_factory=lambda: np.array([2.0, 2.0, 2.5]))
    arm_acceleration: Any = 5.0
    base_approach_time: Any = 0.0
    arm_approach_time: Any = 2.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            object.__setattr__(self, name, _vec(name, getattr(self, name)))
        for name, lo, hi in (
            ("base position", self.base_lower, self.base_upper),
            ("arm position", self.arm_lower, self.arm_upper),
        ):
            if np.any(lo > hi):
                raise LimitsError(name, lo, hi)
        for name in ("base_velocity", "arm_velocity", "base_acceleration", "arm_acceleration"):
            val = getattr(self, name)
            if np.any(val <= 0) or not np.all(np.isfinite(val)):
                raise LimitsError(
                    name, -val, val, f"{name} = {val}: every rate limit must be positive, finite"
                )
        for name in ("base_approach_time", "arm_approach_time"):
            val = getattr(self, name)
            if np.any(val < 0) or not np.all(np.isfinite(val)):
                raise LimitsError(
                    name, val, val, f"{name} = {val}: approach times must be >= 0 s, finite"
                )

    @property
    def s_min(self) -> np.ndarray:
        """(6,) lower position bound of ``s`` [m]."""
        return np.concatenate([self.base_lower, self.arm_lower])

    @property
    def s_max(self) -> np.ndarray:
        """(6,) upper position bound of ``s`` [m]."""
        return np.concatenate([self.base_upper, self.arm_upper])

    @property
    def v_max(self) -> np.ndarray:
        """(6,) velocity limit of ``sdot`` [m/s]."""
        return np.concatenate([self.base_velocity, self.arm_velocity])

    @property
    def approach_time(self) -> np.ndarray:
        """(6,) approach time of the position bounds of ``s`` [s]."""
        return np.concatenate([self.base_approach_time, self.arm_approach_time])

    @property
    def a_max(self) -> np.ndarray:
        """(6,) acceleration limit of ``sddot`` [m/s^2]."""
        return np.concatenate([self.base_acceleration, self.arm_acceleration])

    def check_arm_box(self, arm: DeltaArm, n: int = 5) -> None:
        """Check that the arm box lies in the workspace (on an ``n``-point grid per axis).

        Raises:
            UnreachableError: a grid point of the box is outside the workspace.
        """
        box = ("arm_box", n, value_key(self.arm_lower), value_key(self.arm_upper))
        arm.memo(box, lambda: self._check_arm_box(arm, n))  # once per arm and box

    def _check_arm_box(self, arm: DeltaArm, n: int) -> bool:
        """:meth:`check_arm_box`'s check (``True`` where it passes)."""
        axes = [
            np.linspace(lo, hi, n) for lo, hi in zip(self.arm_lower, self.arm_upper, strict=True)
        ]
        for x in axes[0]:
            for y in axes[1]:
                for z in axes[2]:
                    p = np.array([x, y, z])
                    if not arm.contains(p):
                        raise UnreachableError(
                            p,
                            arm.nearest_depth(p[:2], z),
                            "the allocator's arm box must lie inside the Delta workspace",
                        )
        return True

    def contains(self, s: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether the allocation state ``s`` (6,) is within the position limits."""
        return bool(np.all(s >= self.s_min - tol) and np.all(s <= self.s_max + tol))


def capacity(
    limits: Limits | None = None,
    platform: PlatformParameters | None = None,
    tilt: float = FLIGHT_CONTROLLER_TILT,
    steady_error: Any = None,
    tilt_coupling: float | None = None,
) -> Capacity:
    """What a vehicle with the allocation's ``limits``, the ``platform``'s gravity and the
    flight controller's ``tilt`` limit [rad] delivers at the effector
    (:class:`~casadi_am.tracking.feasibility.Capacity`): the base's speed and acceleration
    (horizontally within ``g tan(tilt)``) derated by ``BASE_MARGIN``, the arm's speed, and
    half its box derated by ``ARM_MARGIN``; with the closed loop's ``steady_error`` (3,) [m]
    and ``tilt_coupling`` [s^2] measured on the plant flown (the default plant's by default;
    :func:`casadi_am.sim.plants.plant_capacity` gives each plant's)."""
    limits = limits or Limits()
    g = (platform or PlatformParameters()).gravity
    tilt_acc = np.array([g * np.tan(tilt), g * np.tan(tilt), np.inf])
    measured: dict[str, Any] = {}
    if steady_error is not None:
        measured["steady_error"] = np.asarray(steady_error, dtype=float).copy()
    if tilt_coupling is not None:
        measured["tilt_coupling"] = float(tilt_coupling)
    return Capacity(
        BASE_MARGIN * limits.base_velocity,
        BASE_MARGIN * np.minimum(limits.base_acceleration, tilt_acc),
        limits.arm_velocity.copy(),
        ARM_MARGIN * 0.5 * (limits.arm_upper - limits.arm_lower),
        **measured,
    )


__all__ = ["Limits", "capacity"]
