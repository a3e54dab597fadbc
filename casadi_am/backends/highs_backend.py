"""HiGHS, an active-set QP solver (qpsolvers)."""

from __future__ import annotations

from .base import Capabilities
from .qpsolvers_backend import QpsolversBackend


class HighsBackend(QpsolversBackend):
    """``highs`` through qpsolvers."""

    name = "highs"
    solver = "highs"
    capabilities = Capabilities(warm_start=False, duals=True)
    package = "highspy"
    extra = "solvers"
    fixed_as_rows = False  # HiGHS takes fixed bounds natively and fails on them as rows
