"""OSQP through its native API: set up once, updated and warm started every call.

qpsolvers rebuilds OSQP on every call, which is fine for one-off problems and too slow for a
100 Hz to 1 kHz allocator; here the problem's sparsity (a dense upper-triangular Hessian, the
identity for the bounds, then the rows of ``A``) is fixed at the first call and only the
numbers change afterwards. A problem of another shape triggers a new setup.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from .base import Backend, Capabilities, QPProblem, Solution
from .settings import SolverSettings, solver_options

_INF = 1e30  # OSQP treats magnitudes >= 1e30 as infinite


class OsqpBackend(Backend):
    """Persistent OSQP (``osqp``)."""

    name = "osqp"
    capabilities = Capabilities(warm_start=True, duals=True, codegen=True, persistent=True)
    package = "osqp"
    extra = ""
    silence_c_stdout = True

    def __init__(self, settings: SolverSettings | None = None) -> None:
        super().__init__(settings)
        self._solver: Any = None
        self._shape: tuple[int, int] | None = None
        self._triu: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        self._solver = None
        self._shape = None

    def _setup(self, p: QPProblem) -> None:
        import osqp

        n, m = p.n, p.m
        # Column-major (CSC) order of the upper triangle, so that P's data is H[rows, cols].
        cols, rows = np.triu_indices(n)
        order = np.lexsort((cols, rows))
        rows_cs, cols_cs = cols[order], rows[order]
        self._triu = (rows_cs, cols_cs)
        P = sp.csc_matrix((np.ones(rows_cs.size), (rows_cs, cols_cs)), shape=(n, n))
        dense_A = np.vstack([np.eye(n), np.ones((m, n))]) if m else np.eye(n)
        A = sp.csc_matrix(dense_A)
        self._a_nnz_order = np.nonzero(dense_A.T)  # (col, row) pairs in CSC order
        solver = osqp.OSQP()
        solver.setup(
            P,
            np.zeros(n),
            A,
            -np.full(n + m, _INF),
            np.full(n + m, _INF),
            **solver_options("osqp", self.settings),
        )
        self._solver = solver
        self._shape = (n, m)
        self.setups += 1

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        n, m = problem.n, problem.m
        if self._shape != (n, m):
            self._setup(problem)
        assert self._triu is not None and self._solver is not None
        rows, cols = self._triu
        lower = np.clip(problem.lb, -_INF, _INF)
        upper = np.clip(problem.ub, -_INF, _INF)
        update: dict[str, np.ndarray] = {"Px": problem.H[rows, cols], "q": problem.g}
        if m:
            assert problem.A is not None and problem.l is not None and problem.u is not None
            full_A = np.vstack([np.eye(n), problem.A])
            c_idx, r_idx = self._a_nnz_order
            update["Ax"] = full_A[r_idx, c_idx]
            lower = np.concatenate([lower, np.clip(problem.l, -_INF, _INF)])
            upper = np.concatenate([upper, np.clip(problem.u, -_INF, _INF)])
        self._solver.update(l=lower, u=upper, **update)
        if x0 is not None or y0 is not None:
            self._solver.warm_start(x=x0, y=y0)
        res = self._solver.solve(raise_error=False)  # failures go in the Solution
        info = res.info
        found = info.status_val == 1  # OSQP_SOLVED
        y = np.asarray(res.y, dtype=float)
        return Solution(
            x=np.asarray(res.x, dtype=float).copy(),
            found=bool(found),
            status=str(info.status),
            iterations=int(info.iter),
            solver_time=float(info.solve_time),
            z=y[:n].copy(),
            y=y[n:].copy() if m else None,
        )
