"""quadprog, Goldfarb-Idnani dual active set (qpsolvers)."""

from __future__ import annotations

from .base import Capabilities
from .qpsolvers_backend import QpsolversBackend


class QuadprogBackend(QpsolversBackend):
    """``quadprog`` through qpsolvers."""

    name = "quadprog"
    solver = "quadprog"
    capabilities = Capabilities(warm_start=False, duals=True)
    package = "quadprog"
    extra = "solvers"
