r"""The preset tracking-error trajectory and Lemma 1 (paper Section III-B, docs/paper.md).

``alpha_dot = -l_E alpha + b exp(-(l_E + c) t)``, ``alpha(0) = e(0)``, ``b = l_E e(0) + edot(0)``
(erratum 6), whose closed form is
``alpha(t) = (b/c)(1 - exp(-c t)) exp(-l_E t) + e(0) exp(-l_E t)``. Lemma 1 (erratum 2): for
``0 < eps < min(rho_inf, rho0 - |e(0)|)``, ``c > |b| / (rho0 - eps - |e(0)|)`` implies
``|alpha(t)| < rho(t) - eps`` for all ``t >= 0``, per axis.

The closed forms are written once, over a math namespace, so the same lines serve NumPy
(evaluation, certification) and CasADi (the tracking law's Function, and generated C).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import casadi as ca
import numpy as np

from ..exceptions import EnvelopeError, LemmaWarning
from .envelope import Envelope, as_axes

SAFETY_FACTOR = 1.2
"""With ``c=None``, ``c = SAFETY_FACTOR * c_min`` (20 % above the Lemma 1 bound)."""

DEFAULT_EPS_FRACTION = 0.5
"""With ``eps=None``, ``eps = 0.5 * min(rho_inf, rho0 - |e0|)`` per axis."""

MIN_MARGIN_FACTOR = 2.0
"""The designer refuses ``rho0 - |e0| < 2 eps``: ``c_min`` would exceed ``2 |b| / eps``."""


def alpha_terms(
    t: Any, e0: Any, b: Any, c: Any, decay: Any, m: ModuleType | Any = np
) -> tuple[Any, Any, Any]:
    """``(alpha, alpha_dot, alpha_ddot)`` at time ``t`` [s], closed form (paper eq. alpha).

    Args:
        t: time [s] (scalar or broadcastable array; a CasADi symbol with ``m=casadi``).
        e0: per-axis initial error [m].
        b: per-axis ``b`` [m/s].
        c: per-axis ``c`` [1/s].
        decay: ``l_E`` [1/s].
        m: the math namespace providing ``exp`` (:mod:`numpy` or :mod:`casadi`).
    """
    el = m.exp(-decay * t)
    ecl = m.exp(-(c + decay) * t)
    k = b / c
    alpha = k * (el - ecl) + e0 * el
    alpha_dot = k * (-decay * el + (c + decay) * ecl) - e0 * decay * el
    alpha_ddot = k * (decay**2 * el - (c + decay) ** 2 * ecl) + e0 * decay**2 * el
    return alpha, alpha_dot, alpha_ddot


@dataclass(frozen=True)
class Certificate:
    """Numerical check of ``|alpha(t)| < rho(t) - eps`` on a grid.

    Attributes:
        certified: whether the margin is positive at every grid point on every axis.
        worst_margin: ``min_t min_nu (rho - eps - |alpha|)`` [m].
        worst_margin_time: time of the worst margin [s].
        worst_axis: axis (0, 1, 2) of the worst margin.
        horizon: the last time checked [s].
        samples: number of grid points.
    """

    certified: bool
    worst_margin: float
    worst_margin_time: float
    worst_axis: int
    horizon: float
    samples: int


@dataclass
class PresetTrajectory:
    """The preset error trajectory ``alpha(t)`` fitted inside an envelope.

    Args:
        envelope: the performance envelope.
        e0: (3,) initial tracking error ``e(0) = p_E(0) - p_O(0)`` [m].
        edot0: (3,) initial error rate [m/s]; zero by default.
        c: (3,) or scalar design parameter [1/s]; from Lemma 1 (times :data:`SAFETY_FACTOR`)
            when ``None``.
        eps: (3,) or scalar Lemma 1 margin ``eps`` [m]; ``0.5 min(rho_inf, rho0 - |e0|)``
            when ``None``. Theorem 1 uses ``eps = delta_z``.

    Raises:
        EnvelopeError: ``rho0 <= |e0|`` on some axis (the error names the smallest admissible
            ``rho0``), an ``eps`` outside ``(0, min(rho_inf, rho0 - |e0|))``, or a margin
            ``rho0 - |e0|`` below ``2 eps``.

    Warns:
        LemmaWarning: a given ``c`` does not exceed ``c_min`` on some axis.
    """

    envelope: Envelope
    e0: np.ndarray
    edot0: np.ndarray = field(default_factory=lambda: np.zeros(3))
    c: Any = None
    eps: Any = None

    def __post_init__(self) -> None:
        self.e0 = as_axes("e0", self.e0)
        self.edot0 = as_axes("edot0", self.edot0)
        env = self.envelope
        abs_e0 = np.abs(self.e0)
        if np.any(env.rho0 <= abs_e0):
            raise EnvelopeError(
                "rho0",
                env.rho0,
                f"must exceed |e0| = {np.array2string(abs_e0, precision=5)} m on every axis",
                admissible=np.where(env.rho0 <= abs_e0, abs_e0 + env.rho_inf, env.rho0),
            )
        margin = env.rho0 - abs_e0
        bound = np.minimum(env.rho_inf, margin)
        if self.eps is None:
            eps = DEFAULT_EPS_FRACTION * bound
        else:
            eps = as_axes("eps", self.eps)
            if np.any(eps <= 0) or np.any(eps >= bound):
                raise EnvelopeError(
                    "eps", eps, "Lemma 1 needs 0 < eps < min(rho_inf, rho0 - |e0|) per axis"
                )
        if np.any(margin < MIN_MARGIN_FACTOR * eps):
            raise EnvelopeError(
                "rho0",
                env.rho0,
                f"leaves a margin rho0 - |e0| below {MIN_MARGIN_FACTOR:g} eps on some axis, "
                "which would need an absurdly large c",
                admissible=abs_e0 + MIN_MARGIN_FACTOR * eps,
            )
        self.eps = eps
        self.b = env.decay * self.e0 + self.edot0
        self.c_min = np.abs(self.b) / (margin - eps)
        if self.c is None:
            # c must be positive even when b = 0 on an axis (alpha is then a pure decay).
            self.c = np.maximum(SAFETY_FACTOR * self.c_min, 1e-3)
        else:
            self.c = as_axes("c", self.c)
            if np.any(self.c <= 0):
                raise EnvelopeError("c", self.c, "must be positive on every axis")
            if np.any(self.c <= self.c_min):
                warnings.warn(LemmaWarning(self.c, self.c_min), stacklevel=2)

    @property
    def satisfies_lemma(self) -> bool:
        """Whether ``c > c_min`` on every axis."""
        return bool(np.all(self.c > self.c_min))

    def _terms(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)[..., None]
        return alpha_terms(t, self.e0, self.b, self.c, self.envelope.decay)

    def alpha(self, t: Any) -> np.ndarray:
        """Preset error at ``t`` [s]: (3,) for a scalar, (n, 3) for an (n,) array [m]."""
        return self._terms(t)[0]

    def alpha_dot(self, t: Any) -> np.ndarray:
        """First derivative of :meth:`alpha` [m/s]."""
        return self._terms(t)[1]

    def alpha_ddot(self, t: Any) -> np.ndarray:
        """Second derivative of :meth:`alpha` [m/s^2]."""
        return self._terms(t)[2]

    def certify(self, horizon: float | None = None, samples: int = 20001) -> Certificate:
        """Check ``|alpha(t)| < rho(t) - eps`` on a uniform grid.

        Args:
            horizon: last time checked [s]; by default ``10 / l_E``, when both exponentials
                of ``alpha`` have decayed by ``e^-10`` (about 1.5 to 2.5 times the preset time
                for the usual ``eps_ratio``); past it the margin only grows towards
                ``rho_inf - eps``.
            samples: grid points.
        """
        if horizon is None:
            horizon = 10.0 / self.envelope.decay
        t = np.linspace(0.0, horizon, samples)
        margin = self.envelope.rho(t) - self.eps - np.abs(self.alpha(t))
        flat = int(np.argmin(margin))
        i, axis = np.unravel_index(flat, margin.shape)
        worst = float(margin[i, axis])
        return Certificate(worst > 0.0, worst, float(t[i]), int(axis), float(horizon), samples)

    def casadi_terms(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The closed forms as CasADi expressions in ``t``, with this trajectory's numbers."""
        return alpha_terms(
            t, ca.DM(self.e0), ca.DM(self.b), ca.DM(self.c), self.envelope.decay, m=ca
        )


__all__ = [
    "DEFAULT_EPS_FRACTION",
    "MIN_MARGIN_FACTOR",
    "SAFETY_FACTOR",
    "Certificate",
    "PresetTrajectory",
    "alpha_terms",
]
