"""The interface shared by the kinematic controllers (``preset``, ``clik``, ``mpc``)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..exceptions import (
    ConfigurationError,
    MeasurementError,
    NotResetError,
    check_finite,
    check_rotation,
)
from ..tracking.envelope import EPS_RATIO, Envelope


@dataclass(frozen=True)
class Measurement:
    """What a kinematic controller measures each period.

    Attributes:
        t: time since the task started [s].
        p_E: (3,) end-effector position [m], inertial frame.
        p_B: (3,) base position [m], inertial frame.
        R_B: (3, 3) attitude, body to inertial.
        omega: (3,) base angular velocity [rad/s], inertial frame.
        q: (3,) Delta joint angles [rad].
    """

    t: float
    p_E: np.ndarray
    p_B: np.ndarray
    R_B: np.ndarray
    omega: np.ndarray
    q: np.ndarray

    def validated(self, joint_range: tuple[float, float] | None = None) -> Measurement:
        """This measurement, checked: finite and of the right shapes, ``R_B`` a rotation
        (orthonormal within :data:`ATTITUDE_TOLERANCE` in every entry, determinant +1, as the
        generated step checks it), and, with ``joint_range`` ``(q_min, q_max)`` [rad], the
        joints within it but for :data:`JOINT_MARGIN`.

        Raises:
            MeasurementError: naming the first bad field and what was expected.
        """
        R_B = check_rotation("R_B", self.R_B)
        q = check_finite("q", self.q, (3,))
        if joint_range is not None:
            lo, hi = joint_range[0] - JOINT_MARGIN, joint_range[1] + JOINT_MARGIN
            if not (np.all(q >= lo) and np.all(q <= hi)):
                raise MeasurementError(
                    "q",
                    q,
                    f"is outside the joints' range [{joint_range[0]:g}, {joint_range[1]:g}] "
                    f"rad by more than {JOINT_MARGIN:g} rad: not an angle this arm reaches",
                )
        return Measurement(
            float(check_finite("t", self.t, ())),
            check_finite("p_E", self.p_E, (3,)),
            check_finite("p_B", self.p_B, (3,)),
            R_B,
            check_finite("omega", self.omega, (3,)),
            q,
        )


JOINT_MARGIN = 0.2
"""How far [rad] a measured joint angle may lie outside the arm's joint range (encoder
noise and a servo's overshoot are a few hundredths of a radian)."""


@dataclass(frozen=True)
class Task:
    """A point-to-point task for the end-effector.

    Attributes:
        target: (3,) target position ``p_O`` [m], inertial frame, at ``t = 0`` (the object
            moves at ``target_velocity``: :meth:`target_at`).
        t_p: preset time [s].
        rho0: (3,) initial envelope half-width [m].
        rho_inf: (3,) steady-state half-width [m].
        c: (3,) preset-trajectory parameter, or ``None`` for Lemma 1's value.
        eps_ratio: ``eps_p / ||rho_inf||``.
        target_velocity: (3,) ``pdot_O`` [m/s], constant: a moving object (a vehicle
            to meet, a conveyor); zero for a static target.
    """

    target: np.ndarray
    t_p: float
    rho0: np.ndarray
    rho_inf: np.ndarray
    c: np.ndarray | None = None
    eps_ratio: float = EPS_RATIO
    target_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def target_at(self, t: float) -> np.ndarray:
        """(3,) the target's position ``p_O(t) = target + target_velocity t`` [m] at ``t`` [s]
        since the task started."""
        return np.asarray(self.target + t * np.asarray(self.target_velocity), dtype=float)

    @property
    def moving(self) -> bool:
        """Whether the target moves (a ``target_velocity`` that is not zero)."""
        return bool(np.any(np.asarray(self.target_velocity) != 0))

    def envelope(self) -> Envelope:
        """The task's performance envelope (paper Section III-A), designed by the tracking
        layer from ``rho0``, ``rho_inf``, ``t_p`` and ``eps_ratio``.

        Raises:
            EnvelopeError: parameters no envelope can have.
        """
        return Envelope.design(self.rho0, self.rho_inf, self.t_p, self.eps_ratio)


@dataclass(frozen=True)
class ControlCommand:
    """What a kinematic controller commands each period.

    Attributes:
        p_B_d: (3,) base position reference [m] for the flight controller.
        v_B_ff: (3,) base velocity feed-forward [m/s].
        a_B_ff: (3,) base acceleration feed-forward [m/s^2].
        q_d: (3,) Delta joint reference [rad].
        pdot_Ed: (3,) desired end-effector velocity [m/s].
        fallback: the QP backend failed and the documented fallback was used.
        clamped: the arm reference was clamped into its box.
        resolved: the velocity box had conflicting limits on some axis.
        solve_time: wall time of the QP solve [s] (a timing).
        deadline_missed: the QP solve took at least its deadline
            (:attr:`~casadi_am.backends.SolverSettings.deadline`; a timing, false without one).
        extras: method-specific values (e.g. ``alpha`` for the preset method).
        sdot: (6,) the allocation's command ``sdot*`` [m/s], for methods that allocate.
        arm_plan: (3,) the allocation's arm state (the plan) [m], Delta frame.
        arm_unclipped: (3,) the plan plus the effector-centric correction [m].
        arm_reference: (3,) the arm reference sent, after the clip [m].
    """

    p_B_d: np.ndarray
    v_B_ff: np.ndarray
    a_B_ff: np.ndarray
    q_d: np.ndarray
    pdot_Ed: np.ndarray
    fallback: bool = False
    clamped: bool = False
    resolved: bool = False
    solve_time: float = 0.0
    extras: dict[str, Any] = field(default_factory=dict)
    sdot: np.ndarray | None = None
    arm_plan: np.ndarray | None = None
    arm_unclipped: np.ndarray | None = None
    arm_reference: np.ndarray | None = None
    deadline_missed: bool = False


class Controller(ABC):
    """A kinematic controller: measurements in, base and arm references out."""

    name: ClassVar[str]
    task: Task | None = None
    compiled_form: ClassVar[str | None] = None
    """How the compiled loop runs this controller (:mod:`casadi_am.controllers.compiled_form`):
    ``"law"``, ``"mpc"``, ``"mpc-c"``, or ``None`` (in Python only)."""

    def fingerprint(self) -> tuple[object, ...]:
        """What this controller's compiled form depends on (hashable; the compiled loop's
        cache key): its method, its gains or settings, its allocator's fingerprint.

        Raises:
            ConfigurationError: a controller without a compiled form.
        """
        raise ConfigurationError(
            f"the {self.name} controller has no compiled form: it runs in Python (on the "
            "compiled plant)"
        )

    def _require_task(self) -> Task:
        """The task of :meth:`reset`.

        Raises:
            NotResetError: :meth:`step` before :meth:`reset`.
        """
        if self.task is None:
            raise NotResetError(
                f"the {self.name} controller has no task: call reset(task, measurement) first"
            )
        return self.task

    @abstractmethod
    def reset(self, task: Task, meas: Measurement) -> None:
        """Start ``task`` from the measured state."""

    @abstractmethod
    def step(self, meas: Measurement) -> ControlCommand:
        """One control period."""


__all__ = ["ControlCommand", "Controller", "Measurement", "Task"]
