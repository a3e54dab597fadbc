"""DAQP through its native API (a dual active-set method, exact on small dense QPs)."""

from __future__ import annotations

import numpy as np

from .base import Backend, Capabilities, QPProblem, Solution
from .settings import SolverSettings, solver_options

_INF = 1e30
_EQUALITY = 5  # DAQP's sense flag for an equality constraint


class DaqpBackend(Backend):
    """DAQP (``daqp``), warm started with the previous primal solution."""

    name = "daqp"
    capabilities = Capabilities(warm_start=True, duals=True, codegen=True)
    package = "daqp"
    extra = ""

    def __init__(self, settings: SolverSettings | None = None) -> None:
        super().__init__(settings)
        self._options = solver_options("daqp", self.settings)
        self._no_rows = np.zeros((0, 0))

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        import daqp

        n, m = problem.n, problem.m
        if m:
            assert problem.A is not None and problem.l is not None and problem.u is not None
            A = problem.A
            upper = np.concatenate([problem.ub, problem.u])
            lower = np.concatenate([problem.lb, problem.l])
        else:
            if self._no_rows.shape[1] != n:
                self._no_rows = np.zeros((0, n))
            A, upper, lower = self._no_rows, problem.ub, problem.lb
        # One pass: an infinite bound on either side makes the sum non-finite.
        if not np.isfinite(upper + lower).all():
            upper, lower = np.clip(upper, -_INF, _INF), np.clip(lower, -_INF, _INF)
        sense = (upper == lower).astype(np.intc) * _EQUALITY
        kwargs = self._options
        # A primal start only where there are rows: on box QPs it changes nothing measurable
        # (bench-qp: 18 us warm and cold) and takes DAQP's slower warm-start path (+1.3 us).
        if x0 is not None and m:
            kwargs = {**kwargs, "primal_start": np.asarray(x0, dtype=float)}
        x, _, flag, info = daqp.solve(
            np.ascontiguousarray(problem.H, dtype=float),
            np.asarray(problem.g, dtype=float),
            np.ascontiguousarray(A, dtype=float),
            upper,
            lower,
            sense,
            **kwargs,
        )
        lam = info["lam"]
        return Solution(
            x=x,
            found=flag == 1,
            status=f"exitflag {flag}",
            iterations=int(info["iterations"]),
            # DAQP's "solve_time" leaves out its set-up (the factorisation): the solver's own
            # time is both.
            solver_time=float(info["solve_time"]) + float(info["setup_time"]),
            z=lam[:n],
            y=lam[n:] if m else None,
        )
