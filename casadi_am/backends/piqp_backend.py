"""PIQP, a proximal interior-point solver, through its native dense API: set up once per
problem layout, then updated (``DenseSolver.update``) every call.

Through qpsolvers (which builds a solver per call) an allocation QP took 53 us; set up once
and updated, 13 us, the same solutions to 1e-14 (300 allocation QPs, measured side by side).
PIQP does not warm start: the object keeps its set-up (sizes, memory), not an iterate.
Variables with ``lb == ub`` go in as bounds (as equality rows PIQP was slower and less
accurate: bench-step, 400 problems). Where the acceptance rule refuses an answer, the second
attempt substitutes them out, or, with none fixed, solves at a tenth of the tolerance
(:meth:`PiqpBackend._second_attempt`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from .base import Backend, Capabilities, QPProblem, Solution
from .dense_rows import split_rows
from .settings import SolverSettings, solver_options

SECOND_ATTEMPT_TIGHTER = 0.1
"""The factor on the tolerance of PIQP's second attempt where no variable is fixed
(:meth:`PiqpBackend._second_attempt`)."""


class PiqpBackend(Backend):
    """Persistent dense PIQP (``piqp``)."""

    name = "piqp"
    capabilities = Capabilities(warm_start=False, duals=True, persistent=True)
    package = "piqp"
    extra = "solvers"

    def __init__(self, settings: SolverSettings | None = None) -> None:
        super().__init__(settings)
        self._solvers: dict[tuple[int, int, int, bool], Any] = {}
        """One set-up PIQP per problem layout ``(n, equalities, inequalities)`` and
        tolerance (the one asked, or :data:`SECOND_ATTEMPT_TIGHTER` times it): the
        problem's own, and those of :meth:`_second_attempt`, kept apart so that a second
        attempt does not cost the next period a set-up."""

    def reset(self) -> None:
        self._solvers = {}

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        return self._solve_free(problem)

    def _second_attempt(self, problem: QPProblem) -> Solution | None:
        """``problem`` with its fixed variables (``lb == ub``) substituted out, where it has
        any: PIQP solves the free ones, and the fixed ones' multipliers close
        ``H x + g + z + A'y = 0``. Where none is fixed, ``problem`` again at
        :data:`SECOND_ATTEMPT_TIGHTER` times the tolerance.

        Taken as bounds, a fixed variable can end 1.5e-6 off its value at the mid preset
        while PIQP reports "solved" with a primal residual of 0, and near a limit PIQP can
        stop with a duality gap just above the one asked: the acceptance rule refuses both,
        and both are solved substituted out (the backend tests' allocation sets at every
        preset). Only as a second attempt: substituted out on every call, a solve took 2.3
        times as long (21 -> 50 us median, 200 allocation QPs interleaved), for a new
        set-up whenever the set of fixed variables changes (198 of those 200 have some).
        Without fixed variables PIQP has also stopped "solved" 1.8-5.2 times its tolerance
        outside a bound (3 of bench-qp's 10 000 allocation QPs, at low and at mid:
        ``tests/data/piqp_bound_overshoot.npz``); a tenth of the tolerance brings each
        within a hundredth of it, in one more iteration."""
        fixed = problem.lb == problem.ub
        if not fixed.any():
            return self._solve_free(problem, tighter=True)
        free = ~fixed
        x_f = problem.lb[fixed]
        H, g = problem.H, problem.g
        A = problem.A
        reduced = QPProblem(
            H=H[np.ix_(free, free)],
            g=g[free] + H[np.ix_(free, fixed)] @ x_f,
            lb=problem.lb[free],
            ub=problem.ub[free],
            A=None if A is None else A[:, free],
            l=None if problem.l is None or A is None else problem.l - A[:, fixed] @ x_f,
            u=None if problem.u is None or A is None else problem.u - A[:, fixed] @ x_f,
        )
        if not free.any():
            x = problem.lb.copy()
            sol = Solution(x, True, "all fixed", 0, 0.0, None, None, None)
        else:
            sol = self._solve_free(reduced)
            x = np.empty(problem.n)
            x[free], x[fixed] = sol.x, x_f
        y = sol.y if sol.y is not None else (None if A is None else np.zeros(A.shape[0]))
        stationarity = H @ x + g + (0.0 if A is None or y is None else A.T @ y)
        z = -stationarity
        if sol.z is not None:
            z[free] = sol.z
        return Solution(x, sol.found, sol.status, sol.iterations, 0.0, None, z, y)

    def _solve_free(self, problem: QPProblem, tighter: bool = False) -> Solution:
        """``problem`` as it is, at the tolerance asked or (``tighter``) at
        :data:`SECOND_ATTEMPT_TIGHTER` times it."""
        import piqp

        rows = split_rows(problem)
        layout = (problem.n, *rows.layout, tighter)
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
        solver = self._solvers.get(layout)
        if solver is None:
            solver = piqp.DenseSolver()
            settings = self.settings
            if tighter:
                settings = replace(settings, tolerance=SECOND_ATTEMPT_TIGHTER * settings.tolerance)
            for key, value in solver_options("piqp", settings).items():
                setattr(solver.settings, key, value)
            solver.settings.verbose = self.settings.verbose
            solver.setup(**data)
            self._solvers[layout] = solver
            self.setups += 1
        else:
            solver.update(**data)
        status = solver.solve()
        res = solver.result
        found = status == piqp.PIQP_SOLVED
        # PIQP times itself only with compute_timings on (its run_time is 0 here).
        return rows.solution(
            res.x, found, status, res.info.iter, res.z_bu - res.z_bl, res.y, res.z_u - res.z_l
        )
