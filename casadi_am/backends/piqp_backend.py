"""PIQP, a proximal interior-point solver (qpsolvers)."""

from __future__ import annotations

from .base import Capabilities
from .qpsolvers_backend import QpsolversBackend


class PiqpBackend(QpsolversBackend):
    """``piqp`` through qpsolvers."""

    name = "piqp"
    solver = "piqp"
    capabilities = Capabilities(warm_start=False, duals=True)
    package = "piqp"
    extra = "solvers"
    fixed_as_rows = False
    """PIQP takes ``lb == ub`` as bounds: as equality rows it was slower and less accurate
    (bench-step, 400 problems: see the README), unlike quadprog, which needs the rows."""
