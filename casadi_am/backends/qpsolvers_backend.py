"""The qpsolvers adapter shared by the backends that go through qpsolvers.

Each solver has its own small module declaring its name and capabilities; this adapter turns
the common :class:`~casadi_am.backends.base.QPProblem` into a :class:`qpsolvers.Problem`
(rows of ``A`` with ``l == u`` become equalities, the others two-sided inequalities) and back.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .base import Backend, QPProblem, Solution
from .settings import solver_options


class QpsolversBackend(Backend):
    """A solver reached through :func:`qpsolvers.solve_problem` (rebuilt every call)."""

    solver: str = ""
    """qpsolvers' name for the solver."""
    fixed_as_rows: bool = True
    """Pass variables with ``lb == ub`` as equality rows (see :meth:`_solve`)."""

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        import qpsolvers

        n = problem.n
        rows_A = problem.A if problem.m else np.zeros((0, n))
        rows_l = problem.l if problem.m else np.zeros(0)
        rows_u = problem.u if problem.m else np.zeros(0)
        assert rows_A is not None and rows_l is not None and rows_u is not None
        # A variable with lb == ub (a collapsed velocity box) goes in as an equality row:
        # as two opposing inequalities it is degenerate, and active-set solvers fail on it.
        fixed = (problem.lb == problem.ub) & self.fixed_as_rows
        lb, ub = problem.lb.copy(), problem.ub.copy()
        if fixed.any():
            rows_A = np.vstack([rows_A, np.eye(n)[fixed]])
            rows_l = np.concatenate([rows_l, problem.lb[fixed]])
            rows_u = np.concatenate([rows_u, problem.ub[fixed]])
            lb[fixed], ub[fixed] = -np.inf, np.inf
        G: np.ndarray | None = None
        h: np.ndarray | None = None
        A_eq: np.ndarray | None = None
        b_eq: np.ndarray | None = None
        eq_rows = rows_l == rows_u
        ineq_up = ~eq_rows & np.isfinite(rows_u)
        ineq_lo = ~eq_rows & np.isfinite(rows_l)
        if eq_rows.any():
            A_eq, b_eq = rows_A[eq_rows], rows_u[eq_rows]
        if ineq_up.any() or ineq_lo.any():
            G = np.vstack([rows_A[ineq_up], -rows_A[ineq_lo]])
            h = np.concatenate([rows_u[ineq_up], -rows_l[ineq_lo]])
        H = problem.H
        if self.solver in qpsolvers.sparse_solvers and self.solver not in qpsolvers.dense_solvers:
            # Solvers that only take sparse matrices get them in CSC form, as they expect.
            H = sp.csc_matrix(H)
            G = None if G is None else sp.csc_matrix(G)
            A_eq = None if A_eq is None else sp.csc_matrix(A_eq)
        qp = qpsolvers.Problem(H, problem.g, G, h, A_eq, b_eq, lb, ub)
        kwargs = solver_options(self.solver, self.settings)
        try:
            initvals = x0 if self.capabilities.warm_start else None
            sol = qpsolvers.solve_problem(qp, solver=self.solver, initvals=initvals, **kwargs)
        except (ValueError, ArithmeticError, qpsolvers.SolverError) as err:
            # A solver that refuses the data is reported as a failed solve, with its reason.
            return Solution(
                x=np.full(problem.n, np.nan), found=False, status=f"{type(err).__name__}: {err}"
            )
        found = bool(sol.found) and sol.x is not None
        x = np.asarray(sol.x, dtype=float) if sol.x is not None else np.full(n, np.nan)
        rows_y = np.zeros(len(rows_l))
        if sol.x is not None:
            if sol.y is not None and eq_rows.any():
                rows_y[eq_rows] = sol.y
            if sol.z is not None and (ineq_up.any() or ineq_lo.any()):
                k = int(ineq_up.sum())
                rows_y[ineq_up] += sol.z[:k]
                rows_y[ineq_lo] -= sol.z[k:]
        z: np.ndarray | None = (
            np.zeros(n) if sol.z_box is None else np.asarray(sol.z_box, dtype=float).copy()
        )
        assert z is not None
        z[fixed] = rows_y[problem.m :]
        y = rows_y[: problem.m] if problem.m else None
        if sol.z_box is None and not fixed.any():
            z = None
        return Solution(
            x=x,
            found=found,
            status="found" if found else "not found",
            iterations=_iterations(sol.extras),
            z=z,
            y=y,
        )


def _iterations(extras: dict[str, object]) -> int | None:
    for key in ("iter", "iterations", "iter_count", "niter"):
        val = extras.get(key)
        if isinstance(val, int | np.integer):
            return int(val)
    info = extras.get("info")
    for key in ("iter", "iterations"):
        val = getattr(info, key, None)
        if isinstance(val, int | np.integer):
            return int(val)
    return None
