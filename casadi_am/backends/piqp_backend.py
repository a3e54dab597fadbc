"""PIQP, a proximal interior-point solver, through its native dense API: set up once per
problem layout, then updated (``DenseSolver.update``) every call.

Through qpsolvers (which builds a solver per call) an allocation QP took 53 us; set up once
and updated, 13 us, the same solutions to 1e-14 (300 allocation QPs, measured side by side).
PIQP does not warm start: the object keeps its set-up (sizes, memory), not an iterate.
Variables with ``lb == ub`` go in as bounds (as equality rows PIQP was slower and less
accurate: bench-step, 400 problems).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Backend, Capabilities, QPProblem, Solution
from .dense_rows import split_rows
from .settings import SolverSettings, solver_options


class PiqpBackend(Backend):
    """Persistent dense PIQP (``piqp``)."""

    name = "piqp"
    capabilities = Capabilities(warm_start=False, duals=True, persistent=True)
    package = "piqp"
    extra = "solvers"

    def __init__(self, settings: SolverSettings | None = None) -> None:
        super().__init__(settings)
        self._solver: Any = None
        self._layout: tuple[int, int, int] | None = None

    def reset(self) -> None:
        self._solver = None
        self._layout = None

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        import piqp

        rows = split_rows(problem)
        layout = (problem.n, *rows.layout)
        data = {
            "P": np.asfortranarray(problem.H),
            "c": problem.g,
            "A": np.asfortranarray(rows.A),
            "b": rows.b,
            "G": np.asfortranarray(rows.C),
            "h_l": rows.l,
            "h_u": rows.u,
            "x_l": problem.lb,
            "x_u": problem.ub,
        }
        if self._layout != layout:
            solver = piqp.DenseSolver()
            for key, value in solver_options("piqp", self.settings).items():
                setattr(solver.settings, key, value)
            solver.settings.verbose = self.settings.verbose
            solver.setup(**data)
            self._solver, self._layout = solver, layout
            self.setups += 1
        else:
            self._solver.update(**data)
        status = self._solver.solve()
        res = self._solver.result
        found = status == piqp.PIQP_SOLVED
        # PIQP times itself only with compute_timings on (its run_time is 0 here).
        return rows.solution(
            res.x, found, status, res.info.iter, res.z_bu - res.z_bl, res.y, res.z_u - res.z_l
        )
