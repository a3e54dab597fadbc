r"""The reference allocator: QP data, solve, fallback, integration, Delta inverse kinematics.

Each control period: build the QP from the measured attitude, angular velocity and joints,
the reference state ``s_d`` and the previous command; solve it with the chosen backend (warm
started from the previous solution); clip the solution into the box (solvers stop within
their tolerance, the integration must not leave the limits); integrate
``s_d <- s_d + dt sdot*``; and convert the arm reference to joint angles.

Fallback: when the backend reports failure or returns non-finite values, the command is the
box projection of the unconstrained minimiser, ``clip(-H^{-1} g, lb, ub)`` (``H`` is positive
definite because ``W`` is): it is finite, inside every limit, and equal to the QP solution
whenever no bound is active. The step reports ``fallback=True`` and the allocator counts it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..backends.base import Backend, QPProblem, Solution
from ..backends.registry import make_backend
from ..backends.settings import SolverSettings
from ..exceptions import CasadiAmError, LimitsError, check_finite
from ..fastfn import FastFunction
from ..model.chain import AerialManipulator
from .limits import Limits
from .qp import allocation_qp_function
from .weights import AllocationWeights


@dataclass
class AllocationQP(QPProblem):
    """The QP data of one step plus how the velocity box was resolved.

    Attributes:
        resolved: (6,) 0 where the limits agreed, 1 where position and velocity conflicted,
            2 where the acceleration limit was relaxed (see :mod:`casadi_am.allocation.box`).
    """

    resolved: np.ndarray | None = None


def fallback_command(qp: QPProblem) -> np.ndarray:
    """The documented fallback: the box projection of the unconstrained minimiser,
    ``clip(-H^{-1} g, lb, ub)`` (``H`` is positive definite). Rows of ``A`` are ignored."""
    return np.clip(np.linalg.solve(qp.H, -qp.g), qp.lb, qp.ub)


@dataclass(frozen=True)
class AllocationStep:
    """Result of one allocation step.

    Attributes:
        p_B_d: (3,) base position reference [m], inertial frame.
        p_E_D_d: (3,) arm effector reference [m], Delta frame.
        q_d: (3,) joint reference from Delta inverse kinematics [rad].
        sdot: (6,) the applied command ``sdot*`` [m/s].
        solution: what the backend returned.
        fallback: the backend failed and the documented fallback was used.
        clamped: the arm reference was clamped into the box before inverse kinematics.
        resolved: (6,) codes of the velocity-box resolution.
    """

    p_B_d: np.ndarray
    p_E_D_d: np.ndarray
    q_d: np.ndarray
    sdot: np.ndarray
    solution: Solution
    fallback: bool
    clamped: bool
    resolved: np.ndarray


class ReferenceAllocator:
    """Allocates ``pdot_E,d`` to base and arm references within the physical limits.

    Args:
        robot: the aerial manipulator model.
        limits: the physical limits; the documented defaults when ``None``.
        weights: the cost weights; defaults when ``None``.
        dt: control period [s].
        backend: a backend name (see :func:`casadi_am.available_backends`) or an instance.
        settings: solver settings for a backend given by name.
        rotation_compensation: include the paper's ``[R_B p_E^B]_x omega`` term, which asks
            base and arm to cancel the effector velocity the base's rotation causes. It is
            exact kinematics, but the base share of it is integrated into ``p_B,d`` and the
            flight controller answers by tilting further; in our closed-loop simulator this
            feedback through the attitude loop makes the loop oscillate (see the scenario
            files and the issue notes), so the shipped scenarios turn it off.

    Raises:
        UnreachableError: the arm box is not inside the Delta workspace.
        UnknownBackendError, BackendNotInstalledError: a bad backend name.
    """

    def __init__(
        self,
        robot: AerialManipulator | None = None,
        limits: Limits | None = None,
        weights: AllocationWeights | None = None,
        dt: float = 0.01,
        backend: str | Backend = "osqp",
        settings: SolverSettings | None = None,
        rotation_compensation: bool = True,
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise CasadiAmError(f"dt = {dt!r} s: the control period must be positive")
        self.robot = robot or AerialManipulator()
        self.limits = limits or Limits()
        self.weights = weights or AllocationWeights()
        self.dt = float(dt)
        self.limits.check_arm_box(self.robot.arm)
        self.backend = make_backend(backend, settings) if isinstance(backend, str) else backend
        self.rotation_compensation = rotation_compensation
        self.qp_function = allocation_qp_function(
            self.robot, self.limits, self.weights, self.dt, rotation_compensation
        )
        self._qp = FastFunction(self.qp_function)
        self.s_d = np.concatenate(
            [np.zeros(3), 0.5 * (self.limits.arm_lower + self.limits.arm_upper)]
        )
        self.sdot_prev = np.zeros(6)
        self._warm: tuple[np.ndarray, np.ndarray | None] | None = None
        self.fallbacks = 0
        self.clamps = 0
        self.resolutions = 0
        self.steps = 0

    def reset(self, p_B: np.ndarray, p_E_D: np.ndarray, sdot: np.ndarray | None = None) -> None:
        """Start from the measured state: ``s_d = [p_B; p_E^D]``, previous command ``sdot``.

        Raises:
            LimitsError: the state is outside the position limits.
            MeasurementError: a non-finite input.
        """
        s = np.concatenate([check_finite("p_B", p_B, (3,)), check_finite("p_E_D", p_E_D, (3,))])
        if not self.limits.contains(s):
            raise LimitsError(
                "initial state",
                self.limits.s_min,
                self.limits.s_max,
                f"initial state s = {np.array2string(s, precision=4)} m is outside the "
                f"position limits [{self.limits.s_min}, {self.limits.s_max}]",
            )
        self.s_d = s
        self.sdot_prev = np.zeros(6) if sdot is None else check_finite("sdot", sdot, (6,))
        self._warm = None
        self.backend.reset()
        self.fallbacks = self.clamps = self.resolutions = self.steps = 0

    def build_qp(
        self, R_B: np.ndarray, omega: np.ndarray, q: np.ndarray, pdot_Ed: np.ndarray
    ) -> AllocationQP:
        """QP data for the current reference state and previous command.

        Args:
            R_B: (3, 3) measured attitude, body to inertial.
            omega: (3,) measured angular velocity [rad/s], inertial frame.
            q: (3,) measured Delta joint angles [rad].
            pdot_Ed: (3,) desired end-effector velocity [m/s].

        Raises:
            MeasurementError: a non-finite input (before any solver is called).
        """
        args = (
            check_finite("R_B", R_B, (3, 3)),
            check_finite("omega", omega, (3,)),
            check_finite("q", q, (3,)),
            self.s_d,
            self.sdot_prev,
            check_finite("pdot_Ed", pdot_Ed, (3,)),
        )
        H, g, lb, ub, code = self._qp(*args)
        return AllocationQP(H, g, lb, ub, resolved=code.astype(int))

    def solve(self, qp: AllocationQP) -> tuple[np.ndarray, Solution, bool]:
        """Solve ``qp`` with the backend, falling back as documented. Returns
        ``(sdot, solution, fallback)`` with ``sdot`` inside ``[lb, ub]``."""
        x0, y0 = self._warm if self._warm is not None else (None, None)
        sol = self.backend.solve(qp, x0=x0, y0=y0)
        if sol.found:
            sdot = np.clip(sol.x, qp.lb, qp.ub)
            self._warm = (sol.x, sol.z)
            return sdot, sol, False
        self._warm = None
        return fallback_command(qp), sol, True

    def step(
        self, R_B: np.ndarray, omega: np.ndarray, q: np.ndarray, pdot_Ed: np.ndarray
    ) -> AllocationStep:
        """One allocation period (see :meth:`build_qp` for the arguments)."""
        qp = self.build_qp(R_B, omega, q, pdot_Ed)
        sdot, sol, fallback = self.solve(qp)
        assert qp.resolved is not None
        return self.apply(sdot, sol, fallback, qp.resolved)

    def apply(
        self, sdot: np.ndarray, sol: Solution, fallback: bool, resolved: np.ndarray
    ) -> AllocationStep:
        """Integrate a command ``sdot`` (6,) [m/s] into the references and convert the arm
        reference to joint angles; used by :meth:`step` and by controllers that compute
        ``sdot`` themselves (the MPC)."""
        self.s_d = self.s_d + self.dt * sdot
        self.sdot_prev = sdot
        lo, hi = self.limits.arm_lower, self.limits.arm_upper
        arm_ref = np.clip(self.s_d[3:], lo, hi)
        clamped = bool(np.any(np.abs(arm_ref - self.s_d[3:]) > 1e-12))
        q_d = self.robot.arm.ik(arm_ref)
        self.steps += 1
        self.fallbacks += int(fallback)
        self.clamps += int(clamped)
        self.resolutions += int(np.any(resolved))
        return AllocationStep(
            self.s_d[:3].copy(), arm_ref, q_d, sdot, sol, fallback, clamped, resolved
        )


__all__ = ["AllocationQP", "AllocationStep", "ReferenceAllocator", "fallback_command"]
