"""ProxQP, a proximal augmented-Lagrangian solver, through proxsuite's dense ``QP`` object.

Why not through qpsolvers: its ProxQP interface does not pass the infeasibility thresholds
on, and with their defaults (``eps_primal_inf = eps_dual_inf = 1e-4``) ProxQP declared 70 of
the 480 MPC QPs primal infeasible after one iteration, every one of them feasible (DAQP and
Clarabel solve them; measured with ``proxsuite`` 0.8 on ``bench-qp``'s MPC set). At
:data:`INFEASIBILITY_CERTIFICATE` it solved all 480, and an infeasible QP stops at the
outer-iteration cap instead (``max_iter``, :func:`~casadi_am.backends.settings.solver_options`),
a deterministic bound.

Not persistent, measured: the dense ``QP`` set up once and updated took 43 us a mid-preset
allocation QP, about as long as a new one; warm started from its previous result
(``WARM_START_WITH_PREVIOUS_RESULT``, 31 us) it stopped with a duality gap of 1e-2 on 10 of
40 problems at the low preset and 1 at mid and high, which its own gap check let through.
So every call builds its ``QP`` and starts cold (no warm start is declared).
Variables with ``lb == ub`` go in as bounds (as equality rows ProxQP was slower and less
accurate: bench-step, 400 problems).

No preconditioner (``compute_preconditioner=False``): ProxQP checks its duality gap on the
equilibrated problem, where it came out 15-16 times smaller than on the QP given (MPC QP 151
of the set: 9.4e-8 scaled, 1.5e-6 on the data, x 2.4e-3 from the optimum, and "solved" at
1e-6). Without
it ProxQP's gap is the one :func:`~casadi_am.backends.kkt.residuals` measures, and bench-qp's
MPC set is solved 97.7 -> 99.0 % at low, 99.6 -> 100 % at mid, 99.8 -> 100 % at high, the
allocation set as before (96.8, 99.6, 100 %), in about the same time.
"""

from __future__ import annotations

import numpy as np

from .base import Backend, Capabilities, QPProblem, Solution
from .dense_rows import split_rows
from .settings import solver_options

INFEASIBILITY_CERTIFICATE = 1e-12
"""ProxQP's primal and dual infeasibility thresholds (``eps_primal_inf``, ``eps_dual_inf``):
an infeasibility certificate is accepted only this small (module docstring)."""


class ProxqpBackend(Backend):
    """Dense ProxQP (``proxsuite``), a new ``QP`` object each call."""

    name = "proxqp"
    capabilities = Capabilities(warm_start=False, duals=True)
    package = "proxsuite"
    extra = "solvers"

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        import proxsuite

        rows = split_rows(problem)
        n_eq, n_in = rows.layout
        qp = proxsuite.proxqp.dense.QP(problem.n, n_eq, n_in, True)
        for key, value in solver_options("proxqp", self.settings).items():
            setattr(qp.settings, key, value)
        qp.settings.eps_primal_inf = INFEASIBILITY_CERTIFICATE
        qp.settings.eps_dual_inf = INFEASIBILITY_CERTIFICATE
        qp.init(
            problem.H,
            problem.g,
            rows.A,
            rows.b,
            rows.C,
            rows.l,
            rows.u,
            problem.lb,
            problem.ub,
            compute_preconditioner=False,  # its gap on the data, not on a scaled copy
        )
        qp.solve()
        res = qp.results
        status = res.info.status
        found = status == proxsuite.proxqp.PROXQP_SOLVED
        z = np.asarray(res.z)  # the rows' multipliers, then the bounds'
        return rows.solution(res.x, found, status, res.info.iter, z[n_in:], res.y, z[:n_in])
