"""The error-based MPC baseline as a controller: its QP (:mod:`casadi_am.allocation.mpc_qp`)
built every period from the measurement and solved by a QP backend.

Fallback when the backend fails: the allocator's rule on the first move,
``clip((-H^{-1} g)[:6], box_0)``.
"""

from __future__ import annotations

import numpy as np

from ..allocation.allocator import ReferenceAllocator
from ..allocation.mpc_qp import MpcSettings, mpc_qp_function, mpc_rows
from ..allocation.step import fallback_command
from ..backends.base import Backend, QPProblem, Solution, guarded_solve
from ..backends.registry import make_backend
from ..backends.settings import SolverSettings
from ..fastfn import FastFunction
from .allocated import command_from_step
from .base import ControlCommand, Controller, Measurement, Task


class MpcController(Controller):
    """Error-based MPC over the allocator's model, state and limits.

    Args:
        allocator: supplies the model, limits, weights, period and the reference state.
        settings: horizon, tracking weight, backend.
    """

    name = "mpc"
    compiled_form = "mpc"

    def __init__(self, allocator: ReferenceAllocator, settings: MpcSettings | None = None) -> None:
        self.allocator = allocator
        self.settings = settings or MpcSettings()
        # The allocator's deadline (SolverSettings.deadline): the MPC's QP is the solve of
        # its control period.
        self.backend: Backend = make_backend(
            self.settings.backend,
            SolverSettings(
                tolerance=self.settings.tolerance, deadline=allocator.backend.settings.deadline
            ),
        )
        # Not compiled with a compiled allocator: the compiled MPC loop
        # (casadi_am.sim.compiled_loop) builds these expressions into its own library.
        self.qp_function = mpc_qp_function(allocator, self.settings)
        self._qp = FastFunction(self.qp_function)
        self.A = mpc_rows(allocator, self.settings)
        self.task: Task | None = None
        self.last_qp: QPProblem | None = None
        """The QP of the latest :meth:`build_qp` (what the solver was handed)."""
        self._X: np.ndarray | None = None

    def fingerprint(self) -> tuple[object, ...]:
        return (self.name, repr(self.settings), self.allocator.fingerprint())

    def reset(self, task: Task, meas: Measurement) -> None:
        meas = meas.validated(self.allocator.joint_range)
        self.task = task
        self.allocator.reset(meas.p_B, self.allocator.robot.arm.fk(meas.q))
        self._X = None
        self.backend.reset()

    def build_qp(self, meas: Measurement) -> tuple[QPProblem, np.ndarray, np.ndarray | None]:
        """The MPC's QP for the current state, the per-axis flags of relaxed position bounds
        (see the module docstring), and the QP's solution when its unconstrained minimiser
        is feasible (else ``None``; see ``MpcSettings.unconstrained_check``)."""
        task = self._require_task()
        al = self.allocator
        H, g, lb, ub, l_rows, u_rows, relaxed, free, free_ok = self._qp(
            meas.R_B, meas.p_E - task.target_at(meas.t), al.s_d, al.sdot_prev
        )
        self.last_qp = QPProblem(H, g, lb, ub, self.A, l_rows, u_rows)
        return self.last_qp, relaxed > 0.5, free if free_ok > 0.5 else None

    def solve(
        self, qp: QPProblem, free: np.ndarray | None = None
    ) -> tuple[np.ndarray, Solution, bool]:
        """The first move of ``qp``'s solution: ``free`` (its unconstrained minimiser, known
        to be feasible) when given and ``MpcSettings.unconstrained_check`` is on, else the
        backend's, warm started from the previous solution shifted by a stage, or the
        fallback: ``(sdot, solution, fallback)``."""
        if free is not None and self.settings.unconstrained_check:
            self._X = free
            sol = Solution(free, True, "unconstrained minimum (backend not called)", 0)
            return free[:6].copy(), sol, False
        x0 = None
        if self._X is not None:
            x0 = np.concatenate([self._X[6:], self._X[-6:]])
        # A backend that raises fails this solve (the fallback below), not the run.
        sol = guarded_solve(self.backend, qp, self.allocator.steps, x0=x0)
        if sol.found:
            self._X = sol.x
            return np.clip(sol.x[:6], qp.lb[:6], qp.ub[:6]), sol, False
        self._X = None
        return fallback_command(qp)[:6], sol, True

    def step(self, meas: Measurement) -> ControlCommand:
        meas = meas.validated(self.allocator.joint_range)
        qp, relaxed, free = self.build_qp(meas)
        sdot, sol, fallback = self.solve(qp, free)
        prev = self.allocator.sdot_prev[:3].copy()
        st = self.allocator.apply(
            sdot, sol, fallback, relaxed.astype(int), meas.R_B, meas.omega, meas.p_B
        )
        J = self.allocator.robot.jacobian(meas.R_B)
        return command_from_step(st, prev, self.allocator.dt, J @ sdot, {})


__all__ = ["MpcController", "MpcSettings"]
