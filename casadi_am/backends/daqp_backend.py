"""DAQP through its native API (a dual active-set method, exact on small dense QPs).

The problem goes to ``daqp.solve`` as it is: DAQP 0.11 takes infinite bounds, and a bound
pair with ``lb == ub`` as a plain two-sided constraint, without clipping to its 1e30 or
equality flags (measured on 2 500 random QPs, boxes with infinite sides and equal sides,
and rows with infinite sides: the same solutions to 1e-12 and the same iteration counts as
with clipped bounds and equality flags; ``tests/test_backends.py`` keeps checking it against
the reference solver). What is left of the adapter is the call; the acceptance check is
:meth:`Backend.solve`'s.
"""

from __future__ import annotations

import numpy as np
from daqp import solve as _daqp_solve

from .base import Backend, Capabilities, QPProblem, Solution
from .settings import SolverSettings, solver_options

_STATUS = {1: "exitflag 1"}
"""Status texts formed once (the common case, on every call)."""


class DaqpBackend(Backend):
    """DAQP (``daqp``), warm started with the previous primal solution."""

    name = "daqp"
    capabilities = Capabilities(warm_start=True, duals=True, codegen=True, warm_start_boxes=False)
    package = "daqp"
    extra = ""

    def __init__(self, settings: SolverSettings | None = None) -> None:
        super().__init__(settings)
        self._options = solver_options("daqp", self.settings)
        self._no_rows = np.zeros((0, 0))
        self._sense = np.zeros(0, dtype=np.intc)  # read only by DAQP: never written

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        A = problem.A
        if A is None:
            A, upper, lower = self._rows_for(problem.g.shape[0]), problem.ub, problem.lb
        else:
            assert problem.l is not None and problem.u is not None
            upper = np.concatenate([problem.ub, problem.u])
            lower = np.concatenate([problem.lb, problem.l])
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
        # Bounds as they are (+-inf included) and no equality flags (module docstring).
        x, _, flag, info = _daqp_solve(
            H, problem.g, A, upper, lower, self._sense_for(upper), **kwargs
        )
        lam = info["lam"]
        n = x.shape[0]
        return Solution(
            x,
            flag == 1,
            _STATUS.get(flag) or f"exitflag {flag}",
            info["iterations"],
            0.0,
            # DAQP's "solve_time" leaves out its set-up (the factorisation): the solver's own
            # time is both.
            info["solve_time"] + info["setup_time"],
            lam[:n],
            None if problem.A is None else lam[n:],
        )

    def _rows_for(self, n: int) -> np.ndarray:
        """An empty (0, n) row matrix (kept: the box QPs of a loop have one size)."""
        if self._no_rows.shape[1] != n:
            self._no_rows = np.zeros((0, n))
        return self._no_rows

    def _sense_for(self, upper: np.ndarray) -> np.ndarray:
        """Zero sense flags (all constraints plain two-sided ones) of ``upper``'s length."""
        if self._sense.shape[0] != upper.shape[0]:
            self._sense = np.zeros(upper.shape[0], dtype=np.intc)
        return self._sense
