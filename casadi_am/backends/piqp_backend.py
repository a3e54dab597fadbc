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
