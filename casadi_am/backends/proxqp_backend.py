"""ProxQP, a proximal augmented-Lagrangian solver (qpsolvers)."""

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
