"""ProxQP, a proximal augmented-Lagrangian solver (qpsolvers).

Not persistent, measured: proxsuite's dense ``QP`` set up once and updated took 43 us a
mid-preset allocation QP without a warm start (the qpsolvers call, which builds one per
call, about the same), and warm started from its previous result (``WARM_START_WITH_
PREVIOUS_RESULT``, 31 us) it stopped with a duality gap of 1e-2 on 10 of 40 problems at the
low preset and 1 at mid and high, which its own gap check let through.
"""

from __future__ import annotations

from .base import Capabilities
from .qpsolvers_backend import QpsolversBackend


class ProxqpBackend(QpsolversBackend):
    """``proxqp`` through qpsolvers."""

    name = "proxqp"
    solver = "proxqp"
    capabilities = Capabilities(warm_start=True, duals=True)
    package = "proxsuite"
    extra = "solvers"
    fixed_as_rows = False
    """ProxQP takes ``lb == ub`` as bounds: as equality rows it was slower and less accurate
    (bench-step, 400 problems: see the README), unlike quadprog, which needs the rows."""
