"""Gains of the preset-performance tracking law and Theorem 1's bound on ``||z||``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import EnvelopeError
from .envelope import as_axes


@dataclass(frozen=True)
class TrackingGains:
    """Diagonal gains of the tracking law (paper Section V uses 0.2 and 1.2 on every axis).

    Attributes:
        Lambda: (3,) diagonal of the sliding-surface integral gain ``Lambda`` [1/s].
        K: (3,) diagonal of the sliding-vector gain ``K`` [1/s].
        delta_E: assumed bound on the velocity-tracking error ``||Delta||`` [m/s]
            (Theorem 1); the paper uses 0.01.
    """

    Lambda: Any = 0.2
    K: Any = 1.2
    delta_E: float = 0.01

    def __post_init__(self) -> None:
        lam = as_axes("Lambda", self.Lambda)
        k = as_axes("K", self.K)
        if np.any(lam <= 0):
            raise EnvelopeError("Lambda", lam, "must be positive on every axis")
        if np.any(k <= 0):
            raise EnvelopeError("K", k, "must be positive on every axis")
        if not (np.isfinite(self.delta_E) and self.delta_E >= 0):
            raise EnvelopeError("delta_E", self.delta_E, "must be non-negative [m/s]")
        object.__setattr__(self, "Lambda", lam)
        object.__setattr__(self, "K", k)

    @property
    def delta_z(self) -> float:
        """Theorem 1's bound on ``||z||`` [m]:
        ``(lmin(Lambda) + lmax(Lambda)) delta_E / (lmin(Lambda) lmin(K))``."""
        lam_min, lam_max = float(np.min(self.Lambda)), float(np.max(self.Lambda))
        return (lam_min + lam_max) * self.delta_E / (lam_min * float(np.min(self.K)))


__all__ = ["TrackingGains"]
