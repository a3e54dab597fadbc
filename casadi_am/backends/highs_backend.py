"""HiGHS, an active-set QP solver, through its own Python API (``highspy``).

Not through qpsolvers: qpsolvers builds ``highspy.Highs()`` itself, and the constructor's
callback set-up prints HiGHS's licence banner to stdout before any option can be passed, so
``casadi-am bench-qp --json -`` did not parse. Here ``output_flag`` (HiGHS's own option) is
off before that first print, and the model is passed directly (rows of ``A`` as two-sided
rows, bounds as column bounds, the lower triangle of ``H`` as the Hessian).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Backend, Capabilities, QPProblem, Solution
from .settings import solver_options


def _quiet_highs() -> Any:
    """A ``highspy.Highs`` whose ``output_flag`` is off from its construction on."""
    import highspy

    class _QuietHighs(highspy.Highs):
        def enableCallbacks(self) -> None:
            # The constructor calls this; it is the first call that logs (the banner).
            self.setOptionValue("output_flag", False)
            super().enableCallbacks()  # type: ignore[no-untyped-call]

    return _QuietHighs()  # type: ignore[no-untyped-call]


class HighsBackend(Backend):
    """``highs`` (native ``highspy``; set up per call, silent unless ``verbose``)."""

    name = "highs"
    capabilities = Capabilities(warm_start=False, duals=True)
    package = "highspy"
    extra = "solvers"

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        import highspy

        n, m = problem.n, problem.m
        inf = highspy.kHighsInf
        model = highspy.HighsModel()
        lp = model.lp_
        lp.num_col_, lp.num_row_ = n, m
        lp.col_cost_ = np.asarray(problem.g, dtype=float)
        lp.col_lower_ = np.where(np.isfinite(problem.lb), problem.lb, -inf)
        lp.col_upper_ = np.where(np.isfinite(problem.ub), problem.ub, inf)
        if m:
            assert problem.A is not None and problem.l is not None and problem.u is not None
            cols = np.repeat(np.arange(n), m)
            rows = np.tile(np.arange(m), n)
            lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
            lp.a_matrix_.start_ = np.arange(0, n * m + 1, m, dtype=np.int32)
            lp.a_matrix_.index_ = rows.astype(np.int32)
            lp.a_matrix_.value_ = np.asarray(problem.A, dtype=float)[rows, cols]
            lp.a_matrix_.num_row_, lp.a_matrix_.num_col_ = m, n
            lp.row_lower_ = np.where(np.isfinite(problem.l), problem.l, -inf)
            lp.row_upper_ = np.where(np.isfinite(problem.u), problem.u, inf)
        # Hessian: lower triangle, column-wise.
        lo_rows, lo_cols = np.tril_indices(n)
        order = np.lexsort((lo_rows, lo_cols))
        lo_rows, lo_cols = lo_rows[order], lo_cols[order]
        model.hessian_.dim_ = n
        model.hessian_.start_ = np.searchsorted(lo_cols, np.arange(n + 1)).astype(np.int32)
        model.hessian_.index_ = lo_rows.astype(np.int32)
        model.hessian_.value_ = np.asarray(problem.H, dtype=float)[lo_rows, lo_cols]
        solver = _quiet_highs()
        for option, value in solver_options("highs", self.settings).items():
            solver.setOptionValue(option, value)
        solver.passModel(model)
        solver.run()
        status = solver.getModelStatus()
        result = solver.getSolution()
        found = status == highspy.HighsModelStatus.kOptimal
        x = np.array(result.col_value, dtype=float) if found else np.full(n, np.nan)
        # HiGHS's duals have the opposite sign of the convention in base.py.
        z = -np.array(result.col_dual, dtype=float) if found else None
        y = -np.array(result.row_dual, dtype=float) if found and m else None
        info = solver.getInfo()
        return Solution(
            x=x,
            found=bool(found),
            status=solver.modelStatusToString(status),
            iterations=int(info.qp_iteration_count),
            z=z,
            y=y,
        )
