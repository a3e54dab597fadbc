r"""The reference allocator: QP data, solve, fallback, reference update, inverse kinematics.

Each control period: build the QP from the measured attitude, angular velocity and joints,
the reference state ``s_d`` and the previous command; solve it with the chosen backend (warm
started from the previous solution); clip the solution into the box (solvers stop within
their tolerance, the integration must not leave the limits); then the reference update of
:mod:`casadi_am.allocation.update`: integrate ``s_d <- s_d + dt sdot*``, keep the base
reference within a band of the measured base, let the arm absorb at position level what the
base's position error and tilt cost the end-effector, clip into the arm box and convert to
joint angles. Both symbolic pieces are named CasADi Functions (``allocation_qp``,
``reference_update``), the same ones the C generator emits.

Fallback: when the backend reports failure or returns non-finite values, the command is the
box projection of the unconstrained minimiser, ``clip(-H^{-1} g, lb, ub)`` (``H`` is positive
definite because ``W`` is): it is finite, inside every limit, and equal to the QP solution
whenever no bound is active. The step reports ``fallback=True`` and the allocator counts it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..backends.base import (
    Backend,
    QPProblem,
    Solution,
    acceptance,
    guarded_solve,
    reject_infeasible,
    reject_wrong_multipliers,
)
from ..backends.casadi_conic import GENERATED_SOLVERS, CasadiConicBackend
from ..backends.generated import QP_LIBRARIES
from ..backends.generated import compiler_available as generated_available
from ..backends.registry import DEFAULT_BACKEND, make_backend
from ..backends.settings import SolverSettings
from ..compiled import compile_functions
from ..exceptions import ConfigurationError, LimitsError, NotResetError, check_finite
from ..fastfn import FastFunction
from ..model._cache import value_key
from ..model.chain import AerialManipulator
from ..model.platform import CONTROL_PERIOD
from .limits import Limits
from .qp import allocation_qp_function
from .step import (
    allocation_step_function,
    fallback_command,
    finish_function,
)
from .update import EffectorCentric, reference_update_function
from .weights import AllocationWeights


@dataclass
class AllocationQP(QPProblem):
    """The QP data of one step plus how the velocity box was resolved.

    Attributes:
        resolved: (6,) 0 where the limits agreed, 1 where position and velocity conflicted,
            2 where the acceleration limit was relaxed (see :mod:`casadi_am.allocation.box`).
        offset: (6,) added to the QP's solution to make the command [m/s] (the rotation
            term's arm share, see :mod:`casadi_am.allocation.qp`; zero by default).
    """

    resolved: np.ndarray | None = None
    offset: np.ndarray | None = None


_MEASUREMENTS = (("R_B", (3, 3)), ("omega", (3,)), ("q", (3,)), ("pdot_Ed", (3,)))


def _shaped(R_B: object, omega: object, q: object, pdot_Ed: object, p_B: object = None) -> bool:
    """Whether the measurements are NumPy arrays of their shapes (the fast path; ``p_B``
    where given)."""
    try:
        return (
            R_B.shape == (3, 3)  # type: ignore[attr-defined]
            and omega.shape == q.shape == pdot_Ed.shape == (3,)  # type: ignore[attr-defined]
            and (p_B is None or p_B.shape == (3,))  # type: ignore[attr-defined]
            and type(R_B) is type(omega) is type(q) is type(pdot_Ed) is np.ndarray
        )
    except AttributeError:  # not arrays
        return False


def compiled_solver(backend: Backend) -> str | None:
    """The solver a compiled allocator builds into its whole step: the plugin of a
    ``casadi-<solver>`` backend that CasADi generates and this machine can build, else
    ``None`` (the step then calls the backend between two compiled pieces)."""
    plugin = getattr(backend, "plugin", None)
    if isinstance(backend, CasadiConicBackend) and plugin in GENERATED_SOLVERS:
        return plugin if generated_available(plugin) else None
    return None


def _check_measurements(*values: object) -> list[np.ndarray]:
    """The measurements as float arrays, or :class:`MeasurementError` naming the one that is
    not finite or not of its shape."""
    return [
        check_finite(name, v, shape) for v, (name, shape) in zip(values, _MEASUREMENTS, strict=True)
    ]


@dataclass(slots=True)
class AllocationStep:
    """Result of one allocation step.

    Attributes:
        p_B_d: (3,) base position reference [m], inertial frame.
        p_E_D_d: (3,) arm effector reference sent to the arm [m], Delta frame.
        q_d: (3,) joint reference from Delta inverse kinematics [rad].
        sdot: (6,) the applied command ``sdot*`` [m/s].
        solution: what the backend returned.
        fallback: the backend failed and the documented fallback was used.
        clamped: the corrected arm reference was clipped into the box before inverse
            kinematics.
        resolved: (6,) codes of the velocity-box resolution.
        p_E_D_plan: (3,) the QP's arm state (the plan) [m], Delta frame.
        p_E_D_unclipped: (3,) the plan plus the effector-centric correction, before the
            clip [m], Delta frame.
    """

    p_B_d: np.ndarray
    p_E_D_d: np.ndarray
    q_d: np.ndarray
    sdot: np.ndarray
    solution: Solution
    fallback: bool
    clamped: bool
    resolved: np.ndarray
    p_E_D_plan: np.ndarray
    p_E_D_unclipped: np.ndarray


class ReferenceAllocator:
    """Allocates ``pdot_E,d`` to base and arm references within the physical limits.

    Args:
        robot: the aerial manipulator model.
        limits: the physical limits; the documented defaults when ``None``.
        weights: the cost weights; defaults when ``None``.
        dt: control period [s].
        backend: a backend name (see :func:`casadi_am.available_backends`) or an instance.
        settings: solver settings for a backend given by name.
        rotation_compensation: include the paper's ``[R_B p_E^B]_x omega`` term in the QP.
            Off by default: the tilt's effect is compensated at position level by the
            reference update (``centric``); with the term on as well, the base share of it
            is differentiated into the base's acceleration feed-forward and reaches the
            attitude set-point (positive feedback through the attitude loop).
        centric: the end-effector-centric reference update; :class:`EffectorCentric`
            defaults when ``None``; ``EffectorCentric(enabled=False)`` is the paper's
            free-running integration.
        compiled: evaluate ``allocation_qp`` and ``reference_update`` as generated C
            (:mod:`casadi_am.compiled`; the same expressions, built once and cached; needs
            gcc). Controllers built on the allocator follow it (the MPC's cost). With a
            ``casadi-<solver>`` backend of a solver CasADi generates (``casadi-daqp``,
            ``casadi-qrqp``, ``casadi-osqp``) the whole :meth:`step` is one compiled call,
            the solver, its acceptance check and the fallback included
            (``allocation_step``; no warm start between periods, the solver starts cold).

    Raises:
        UnreachableError: the arm box is not inside the Delta workspace.
        ConfigurationError: ``compiled`` without a C compiler.
        UnknownBackendError, BackendNotInstalledError: a bad backend name.
    """

    def __init__(
        self,
        robot: AerialManipulator | None = None,
        limits: Limits | None = None,
        weights: AllocationWeights | None = None,
        dt: float = CONTROL_PERIOD,
        backend: str | Backend = DEFAULT_BACKEND,
        settings: SolverSettings | None = None,
        rotation_compensation: bool = False,
        centric: EffectorCentric | None = None,
        compiled: bool = False,
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ConfigurationError(f"dt = {dt!r} s: the control period must be positive")
        self.robot = robot or AerialManipulator()
        self.limits = limits or Limits()
        self.weights = weights or AllocationWeights()
        self.dt = float(dt)
        self.limits.check_arm_box(self.robot.arm)
        self.backend = make_backend(backend, settings) if isinstance(backend, str) else backend
        self.rotation_compensation = rotation_compensation
        self.centric = centric or EffectorCentric()
        self.compiled = compiled
        # The symbolic (and compiled) pieces, built once per robot and configuration in this
        # process (ParametersPickle.memo): a study builds an allocator per run.
        key = self.fingerprint()[1:]
        self.qp_function = self.robot.memo(
            ("allocation_qp", *key),
            lambda: allocation_qp_function(
                self.robot, self.limits, self.weights, self.dt, rotation_compensation
            ),
        )
        self.update_function = self.robot.memo(
            ("reference_update", *key),
            lambda: reference_update_function(self.robot, self.limits, self.centric, self.dt),
        )
        fns = {
            "qp": self.qp_function,
            "finish": self.robot.memo(
                ("allocation_finish", *key), lambda: finish_function(self.update_function)
            ),
        }
        solver = compiled_solver(self.backend) if compiled else None
        if compiled:
            tol = self.backend.settings.tolerance
            fns = self.robot.memo(
                ("allocation_compiled", solver, tol, *key), lambda: self._compiled(fns, solver)
            )
        self._whole: FastFunction | None = FastFunction(fns["whole"]) if "whole" in fns else None
        """The compiled whole step (``allocation_step``), with a ``casadi-<solver>``
        backend of a generated solver and ``compiled``."""
        self._qp = FastFunction(fns["qp"])
        self._finish = FastFunction(fns["finish"])
        self._unbounded = (np.full(6, -np.inf), np.full(6, np.inf), np.zeros(6))
        self._s_d: np.ndarray | None = None
        self.sdot_prev = np.zeros(6)
        self.last_qp: AllocationQP | None = None
        """The QP data of the latest :meth:`build_qp` (what the solver was handed)."""
        self._warm: tuple[np.ndarray, np.ndarray | None] | None = None
        self.fallbacks = 0
        self.clamps = 0
        self.resolutions = 0
        self.steps = 0

    @property
    def s_d(self) -> np.ndarray:
        """(6,) the reference state ``[p_B,d; p_E,d^D]`` [m] (the plan).

        Raises:
            NotResetError: before :meth:`reset` (or an assignment) gave it a value.
        """
        if self._s_d is None:
            raise NotResetError(
                "the allocator has no reference state yet: call reset(p_B, p_E_D) with the "
                "measured base and arm positions before stepping it"
            )
        return self._s_d

    @s_d.setter
    def s_d(self, value: np.ndarray) -> None:
        self._s_d = check_finite("s_d", value, (6,)).copy()

    def _compiled(self, fns: dict[str, ca.Function], solver: str | None) -> dict[str, ca.Function]:
        """``fns`` (``qp``, ``finish``) as generated C, with the whole step (``whole``)
        where ``solver`` is a generated solver's."""
        todo = list(fns.values())
        if solver is not None:
            todo.append(self.step_function(solver, self.backend.settings.tolerance))
        link = [QP_LIBRARIES[solver]] if solver in QP_LIBRARIES else []
        built = compile_functions("cam_allocation", todo, link)
        out = {k: built[f.name()] for k, f in fns.items()}
        if solver is not None:
            out["whole"] = built["allocation_step"]
        return out

    def step_function(self, solver: str, tolerance: float) -> ca.Function:
        """This allocator's whole period as one symbolic Function, ``allocation_step``
        (:func:`allocation_step_function`: the QP data, CasADi's ``conic`` for ``solver``,
        the acceptance check and fallback, the clip and offset, the reference update), for
        callers that compose it into a larger Function (the compiled loop)."""
        return allocation_step_function(
            self.qp_function, finish_function(self.update_function), solver, tolerance
        )

    def fingerprint(self) -> tuple[object, ...]:
        """What a compiled form of this allocator depends on (hashable): the model (by
        identity), the limits, weights and effector-centric update (by value, exactly: to
        the bit, not as printed), the rotation term and the period; the
        backend is not in it (the compiled loop solves with its own)."""
        return (
            id(self.robot),
            value_key(self.limits),
            value_key(self.weights),
            value_key(self.centric),
            self.rotation_compensation,
            self.dt,
        )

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
        fn = self._qp
        if _shaped(R_B, omega, q, pdot_Ed):
            fn.load(R_B, omega, q, self.s_d, self.sdot_prev, pdot_Ed)
            if not fn.inputs_finite():  # the state is finite: name the measurement that is not
                _check_measurements(R_B, omega, q, pdot_Ed)
        else:  # not arrays of the right shapes: convert, or say what was expected
            R_B, omega, q, pdot_Ed = _check_measurements(R_B, omega, q, pdot_Ed)
            fn.load(R_B, omega, q, self.s_d, self.sdot_prev, pdot_Ed)
        H, g, lb, ub, code, offset = fn.run()
        self.last_qp = AllocationQP(H, g, lb, ub, resolved=code.astype(int), offset=offset)
        return self.last_qp

    @property
    def joint_range(self) -> tuple[float, float]:
        """The arm's joint range ``(q_min, q_max)`` [rad], the same for every joint: what a
        controller holds its joint measurements to (``Measurement.validated``)."""
        geometry = self.robot.arm.geometry
        return (geometry.q_min, geometry.q_max)

    def solve(self, qp: AllocationQP) -> tuple[np.ndarray, Solution, bool]:
        """Solve ``qp`` with the backend, falling back as documented. Returns
        ``(sdot, solution, fallback)``: ``sdot`` is the solution clipped into ``[lb, ub]``
        plus ``qp.offset``."""
        offset = 0.0 if qp.offset is None else qp.offset
        sol = self._backend_solve(qp)
        self._remember(sol)
        if sol.found:
            return np.minimum(np.maximum(sol.x, qp.lb), qp.ub) + offset, sol, False
        return fallback_command(qp) + offset, sol, True

    def _backend_solve(self, qp: AllocationQP, check: bool = True) -> Solution:
        """The backend's solve, warm started from the previous solution. A backend that
        raises (a bug in a user's backend, a solver library's internal error) fails the
        solve, not the loop: the period takes the documented fallback, and the solution's
        status names the backend, the period and the error (the run counts the fallback)."""
        x0, y0 = self._warm if self._warm is not None else (None, None)
        return guarded_solve(self.backend, qp, self.steps, x0=x0, y0=y0, check=check)

    def _remember(self, sol: Solution) -> None:
        """The next warm start: ``sol`` where it was accepted, none after a failure."""
        self._warm = (sol.x, sol.z) if sol.found else None

    def step(
        self,
        R_B: np.ndarray,
        omega: np.ndarray,
        q: np.ndarray,
        pdot_Ed: np.ndarray,
        p_B: np.ndarray | None = None,
    ) -> AllocationStep:
        """One allocation period (see :meth:`build_qp` for the first four arguments;
        ``p_B`` (3,) is the measured base position [m], see :meth:`apply`)."""
        if self._whole is not None:
            return self._compiled_step(R_B, omega, q, pdot_Ed, p_B)
        qp = self.build_qp(R_B, omega, q, pdot_Ed)
        assert qp.resolved is not None and qp.offset is not None
        # R_B and omega were checked by build_qp (and are in its input buffer as loaded).
        R_B, omega = self._qp.inputs[0], self._qp.inputs[1]
        s_d = self.s_d
        p_B = s_d[:3] if p_B is None else check_finite("p_B", p_B, (3,))
        sol = self._backend_solve(qp, check=False)
        outs = self._finish_accepted(sol, qp, s_d, p_B, R_B, omega)
        if not sol.found:  # the backend's second attempt, where it has one (Backend.retry)
            sol = guarded_solve(self.backend, qp, self.steps, failed=sol, check=False)
            outs = self._finish_accepted(sol, qp, s_d, p_B, R_B, omega)
        self._remember(sol)
        if not sol.found:
            self._finish.load(fallback_command(qp), qp.lb, qp.ub, qp.offset, s_d, p_B, R_B, omega)
            *outs, _ = self._finish.run()
        return self._record(outs, sol, not sol.found, qp.resolved)

    def _finish_accepted(
        self,
        sol: Solution,
        qp: AllocationQP,
        s_d: np.ndarray,
        p_B: np.ndarray,
        R_B: np.ndarray,
        omega: np.ndarray,
    ) -> list[np.ndarray]:
        """``allocation_finish``'s outputs for a found ``sol``, which it then judges by the
        acceptance rule (its violation output, and the multipliers): the same rule, in the
        same call as the update. ``[]`` for a ``sol`` not found."""
        if not sol.found:
            return []
        assert qp.offset is not None
        self._finish.load(sol.x, qp.lb, qp.ub, qp.offset, s_d, p_B, R_B, omega)
        *outs, viol = self._finish.run()
        accept = acceptance(self.backend.settings.tolerance, qp.g)
        reject_infeasible(sol, float(viol[0]), accept)
        if sol.found:
            reject_wrong_multipliers(sol, qp, accept)
        return outs

    def _compiled_step(
        self,
        R_B: np.ndarray,
        omega: np.ndarray,
        q: np.ndarray,
        pdot_Ed: np.ndarray,
        p_B: np.ndarray | None,
    ) -> AllocationStep:
        """:meth:`step` as one call of the compiled ``allocation_step``."""
        fn = self._whole
        assert fn is not None
        s_d = self.s_d
        p_B = s_d[:3] if p_B is None else p_B
        if _shaped(R_B, omega, q, pdot_Ed, p_B) and type(p_B) is np.ndarray:
            fn.load(R_B, omega, q, s_d, self.sdot_prev, pdot_Ed, p_B)
            if not fn.inputs_finite():  # name the measurement that is not finite
                _check_measurements(R_B, omega, q, pdot_Ed)
                check_finite("p_B", p_B, (3,))
        else:
            R_B, omega, q, pdot_Ed = _check_measurements(R_B, omega, q, pdot_Ed)
            fn.load(R_B, omega, q, s_d, self.sdot_prev, pdot_Ed, check_finite("p_B", p_B, (3,)))
        t0 = time.perf_counter()
        *outs, _, x, failed, code = fn.run()
        fallback = bool(failed[0])
        status = "compiled step: fallback" if fallback else "compiled step"
        sol = Solution(x, not fallback, status, solve_time=time.perf_counter() - t0)
        sol.deadline_missed = self.backend.settings.missed(sol.solve_time)
        return self._record(outs, sol, fallback, code.astype(int))

    def apply(
        self,
        sdot: np.ndarray,
        sol: Solution,
        fallback: bool,
        resolved: np.ndarray,
        R_B: np.ndarray,
        omega: np.ndarray,
        p_B: np.ndarray | None = None,
    ) -> AllocationStep:
        """The reference update for a command ``sdot`` (6,) [m/s] (see
        :mod:`casadi_am.allocation.update`); used by :meth:`step` and by controllers that
        compute ``sdot`` themselves (the MPC).

        Args:
            R_B: (3, 3) measured attitude, body to inertial.
            omega: (3,) measured angular velocity [rad/s], inertial frame.
            p_B: (3,) measured base position [m], inertial frame; ``None`` takes the base
                where its reference is (no base-error correction).

        Raises:
            MeasurementError: a non-finite ``R_B``, ``omega``, ``p_B`` or ``sdot``.
        """
        R_B = check_finite("R_B", R_B, (3, 3))
        omega = check_finite("omega", omega, (3,))
        sdot = check_finite("sdot", sdot, (6,))
        s_d = self.s_d
        p_B = s_d[:3] if p_B is None else check_finite("p_B", p_B, (3,))
        lb, ub, zero = self._unbounded
        self._finish.load(sdot, lb, ub, zero, s_d, p_B, R_B, omega)
        *outs, _ = self._finish.run()
        return self._record(outs, sol, fallback, resolved)

    def _record(
        self, outs: list[np.ndarray], sol: Solution, fallback: bool, resolved: np.ndarray
    ) -> AllocationStep:
        """The step from ``allocation_finish``'s outputs: the new reference state, the
        counters."""
        sdot, s_next, p_B_d, plan, unclipped, arm_ref, q_d, clamped = outs
        self._s_d = s_next  # the update's own output: finite by construction
        self.sdot_prev = sdot
        was_clamped = bool(clamped[0])
        self.steps += 1
        self.fallbacks += fallback
        self.clamps += was_clamped
        self.resolutions += any(resolved.tolist())
        return AllocationStep(
            p_B_d, arm_ref, q_d, sdot, sol, fallback, was_clamped, resolved, plan, unclipped
        )


__all__ = ["AllocationQP", "AllocationStep", "ReferenceAllocator", "compiled_solver"]
