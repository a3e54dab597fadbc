"""DAQP through its native API (a dual active-set method, exact on small dense QPs)."""

from __future__ import annotations

import math

import numpy as np

from .base import Backend, Capabilities, QPProblem, Solution
from .settings import SolverSettings, solver_options

_INF = 1e30
_EQUALITY = 5  # DAQP's sense flag for an equality constraint
_STATUS = {1: "exitflag 1"}
"""Status texts formed once (the common case, on every call)."""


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

        A = problem.A
        if A is None:
            n = problem.g.shape[0]
            if self._no_rows.shape[1] != n:
                self._no_rows = np.zeros((0, n))
            A, upper, lower = self._no_rows, problem.ub, problem.lb
        else:
            assert problem.l is not None and problem.u is not None
            upper = np.concatenate([problem.ub, problem.u])
            lower = np.concatenate([problem.lb, problem.l])
        # One product for both sides: any infinite (or NaN) bound makes it non-finite (finite
        # bounds past 1e154 too, which the clip then leaves as they are).
        if not math.isfinite(upper @ lower):
            upper, lower = np.clip(upper, -_INF, _INF), np.clip(lower, -_INF, _INF)
        sense = (upper == lower).astype(np.intc)
        sense *= _EQUALITY
        H = problem.H
        if not H.flags.c_contiguous:
            # QPProblem.H is symmetric: its transpose is the same matrix, and C-contiguous
            # where H is column-major (a CasADi output); anything else is copied.
            H = H.T if H.flags.f_contiguous else np.ascontiguousarray(H, dtype=float)
        kwargs = self._options
        # A primal start only where there are rows: on box QPs it changes nothing measurable
        # (bench-qp: 18 us warm and cold) and takes DAQP's slower warm-start path (+1.3 us).
        if x0 is not None and problem.A is not None:
            kwargs = {**kwargs, "primal_start": np.asarray(x0, dtype=float)}
        x, _, flag, info = daqp.solve(H, problem.g, A, upper, lower, sense, **kwargs)
        lam = info["lam"]
        n = x.shape[0]
        return Solution(
            x=x,
            found=flag == 1,
            status=_STATUS.get(flag) or f"exitflag {flag}",
            iterations=info["iterations"],
            # DAQP's "solve_time" leaves out its set-up (the factorisation): the solver's own
            # time is both.
            solver_time=info["solve_time"] + info["setup_time"],
            z=lam[:n],
            y=None if problem.A is None else lam[n:],
        )
