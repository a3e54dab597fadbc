"""Cost weights of the allocation QP, including the soft secondary objectives."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError


def _pos3(name: str, value: Any, allow_zero: bool = False) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    bad = arr < 0 if allow_zero else arr <= 0
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(bad):
        need = "non-negative" if allow_zero else "positive"
        raise ConfigurationError(f"{name} = {value!r}: expected a {need} scalar or 3 values")
    return arr


@dataclass(frozen=True)
class AllocationWeights:
    """Weights of the allocation cost.

    The cost is ``F = ||pdot_E - pdot_E,d||^2 + sdot' W sdot + w_c ||pdot_E^D + k_c (p_E^D -
    p_c)||^2``: velocity tracking, effort (``W = diag(base, arm)``, which also splits the
    motion between base and arm, and must be positive so the QP is strictly convex), and an
    optional pull of the arm towards the centre ``p_c`` of its box (the paper's soft
    redundancy management). Since ``[I, R]`` has a 3-dimensional null space (base and arm
    moving in opposite directions), the effort and centring terms act mostly there and cost
    little tracking.

    Attributes:
        base: (3,) effort weight of the base velocity [dimensionless].
        arm: (3,) effort weight of the arm velocity.
        center: weight ``w_c`` of the centring objective; 0 turns it off.
        center_gain: ``k_c`` [1/s], the rate at which the centring pulls the arm back.
    """

    base: Any = 2e-3
    arm: Any = 1e-3
    center: float = 2e-3
    center_gain: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "base", _pos3("base", self.base))
        object.__setattr__(self, "arm", _pos3("arm", self.arm))
        if not (np.isfinite(self.center) and self.center >= 0):
            raise ConfigurationError(f"center = {self.center!r}: must be >= 0")
        if not (np.isfinite(self.center_gain) and self.center_gain >= 0):
            raise ConfigurationError(f"center_gain = {self.center_gain!r}: must be >= 0 [1/s]")

    @property
    def W(self) -> np.ndarray:
        """(6,) the diagonal of ``W``."""
        return np.concatenate([self.base, self.arm])


__all__ = ["AllocationWeights"]
