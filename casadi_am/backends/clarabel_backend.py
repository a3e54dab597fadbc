"""Clarabel, an interior-point solver (qpsolvers)."""

from __future__ import annotations

from .base import Capabilities
from .qpsolvers_backend import QpsolversBackend


class ClarabelBackend(QpsolversBackend):
    """``clarabel`` through qpsolvers."""

    name = "clarabel"
    solver = "clarabel"
    capabilities = Capabilities(warm_start=False, duals=True)
    package = "clarabel"
    extra = ""
