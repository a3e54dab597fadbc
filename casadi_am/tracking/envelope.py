r"""The performance envelope (paper Section III-A, erratum 3 of docs/paper.md).

``rho_nu(t) = (rho_nu,0 - rho_nu,inf) exp(-l_E t) + rho_nu,inf`` per axis, with the decay
designed from the preset time ``t_p``: ``eps_p = (||rho_0|| - ||rho_inf||) exp(-l_E t_p)``, so
``l_E = ln((||rho_0|| - ||rho_inf||) / eps_p) / t_p`` with ``eps_p = eps_ratio ||rho_inf||``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import EnvelopeError

EPS_RATIO = 0.1
"""``eps_p / ||rho_inf||``: where the decay is measured (erratum 3), 0.1 by default."""


def as_axes(name: str, value: Any) -> np.ndarray:
    """A per-axis parameter as a (3,) float array; a scalar is used on every axis.

    Raises:
        EnvelopeError: not finite, or not a scalar or a 3-vector.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise EnvelopeError(name, np.nan, f"is not numeric ({value!r})") from err
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,):
        raise EnvelopeError(name, arr, f"has shape {arr.shape}; give a scalar or 3 values")
    if not np.all(np.isfinite(arr)):
        raise EnvelopeError(name, arr, "must be finite")
    return arr


@dataclass(frozen=True)
class Envelope:
    """Exponential performance envelope ``rho(t)``, per axis x, y, z.

    Attributes:
        rho0: (3,) initial half-width ``rho_0`` [m].
        rho_inf: (3,) steady-state half-width ``rho_inf`` [m].
        decay: decay rate ``l_E`` [1/s].
    """

    rho0: np.ndarray
    rho_inf: np.ndarray
    decay: float

    def __post_init__(self) -> None:
        rho0 = as_axes("rho0", self.rho0)
        rho_inf = as_axes("rho_inf", self.rho_inf)
        if np.any(rho_inf <= 0):
            raise EnvelopeError("rho_inf", rho_inf, "every axis must be positive")
        if np.any(rho0 <= rho_inf):
            raise EnvelopeError(
                "rho0", rho0, "must exceed rho_inf on every axis", admissible=rho_inf
            )
        if not (np.isfinite(self.decay) and self.decay > 0):
            raise EnvelopeError("decay", self.decay, "the decay rate l_E must be positive")
        object.__setattr__(self, "rho0", rho0)
        object.__setattr__(self, "rho_inf", rho_inf)
        object.__setattr__(self, "decay", float(self.decay))

    @classmethod
    def design(cls, rho0: Any, rho_inf: Any, t_p: float, eps_ratio: float = EPS_RATIO) -> Envelope:
        """Design the decay from the preset time (erratum 3).

        Args:
            rho0: (3,) or scalar initial half-width [m].
            rho_inf: (3,) or scalar steady-state half-width [m].
            t_p: preset time [s]: the envelope is within ``eps_p`` of ``rho_inf`` by then.
            eps_ratio: ``eps_p / ||rho_inf||`` (the paper's example: 0.1).

        Raises:
            EnvelopeError: a non-positive value, ``rho0 <= rho_inf``, or
                ``||rho0|| - ||rho_inf|| <= eps_p`` (no decay is needed, or possible).
        """
        rho0 = as_axes("rho0", rho0)
        rho_inf = as_axes("rho_inf", rho_inf)
        if not (np.isfinite(t_p) and t_p > 0):
            raise EnvelopeError("t_p", t_p, "the preset time must be a finite number > 0 [s]")
        if not (np.isfinite(eps_ratio) and eps_ratio > 0):
            raise EnvelopeError("eps_ratio", eps_ratio, "must be a finite number > 0")
        if np.any(rho_inf <= 0):
            raise EnvelopeError("rho_inf", rho_inf, "every axis must be positive")
        if np.any(rho0 <= rho_inf):
            raise EnvelopeError(
                "rho0", rho0, "must exceed rho_inf on every axis", admissible=rho_inf
            )
        eps_p = eps_ratio * float(np.linalg.norm(rho_inf))
        gap = float(np.linalg.norm(rho0) - np.linalg.norm(rho_inf))
        if gap <= eps_p:
            raise EnvelopeError(
                "eps_ratio",
                eps_ratio,
                f"eps_p = {eps_p:.4g} m is not below ||rho0|| - ||rho_inf|| = {gap:.4g} m",
            )
        return cls(rho0, rho_inf, float(np.log(gap / eps_p) / t_p))

    def eps_p(self, t_p: float) -> float:
        """The tolerance ``eps_p = (||rho0|| - ||rho_inf||) exp(-l_E t_p)`` [m] at ``t_p``."""
        gap = float(np.linalg.norm(self.rho0) - np.linalg.norm(self.rho_inf))
        return gap * float(np.exp(-self.decay * t_p))

    def rho(self, t: Any) -> np.ndarray:
        """Half-width at time(s) ``t`` [s]: (3,) for a scalar, (n, 3) for an (n,) array [m]."""
        t = np.asarray(t, dtype=float)[..., None]
        rho: np.ndarray = (self.rho0 - self.rho_inf) * np.exp(-self.decay * t) + self.rho_inf
        return rho

    def rho_dot(self, t: Any) -> np.ndarray:
        """Time derivative of :meth:`rho` [m/s], same shapes."""
        t = np.asarray(t, dtype=float)[..., None]
        rate: np.ndarray = -self.decay * (self.rho0 - self.rho_inf) * np.exp(-self.decay * t)
        return rate


__all__ = ["EPS_RATIO", "Envelope", "as_axes"]
