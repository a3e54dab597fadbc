"""Gains of the preset-performance tracking law and Theorem 1's bound on ``||z||``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError, EnvelopeError, is_real
from .envelope import as_axes


def _share(value: Any) -> np.ndarray:
    """``anchor_unwind`` as (3,) shares in [0, 1]: one number for every axis, or one per axis.

    Raises:
        ConfigurationError: not a real number (nor 3 of them) in [0, 1].
    """
    items = value.tolist() if isinstance(value, np.ndarray) else value
    seq = list(items) if isinstance(items, list | tuple) else [items]
    if len(seq) not in (1, 3) or not all(is_real(v) and 0.0 <= v <= 1.0 for v in seq):
        raise ConfigurationError(
            f"anchor_unwind = {value!r}: expected a share in [0, 1], or one per axis "
            "[x, y, z] (0: off)"
        )
    return np.asarray(seq * 3 if len(seq) == 1 else seq, dtype=float)


@dataclass(frozen=True)
class TrackingGains:
    """Diagonal gains of the tracking law (paper Section V uses 0.2 and 1.2 on every axis).

    Attributes:
        Lambda: (3,) diagonal of the sliding-surface integral gain ``Lambda`` [1/s].
        K: (3,) diagonal of the sliding-vector gain ``K`` [1/s].
        delta_E: assumed bound on the velocity-tracking error ``||Delta||`` [m/s]
            (Theorem 1); the paper uses 0.01.
        anti_windup: take what the allocation did not deliver back out of the integral
            state (back-calculation with gain ``1/K``, :mod:`casadi_am.tracking.law`); off is
            the paper's law.
        observer_bandwidth: bandwidth ``omega_o`` [rad/s] of the extended-state observer of
            ``Delta`` whose estimate the law compensates (:mod:`casadi_am.tracking.observer`);
            0, the default, is no observer: the paper's law.
        anchor_unwind: share in [0, 1] (one for every axis, or (3,) one per axis, like the
            allocation's ``base_band``) of what the allocation's anchor took off the base's
            command (the base reference kept within ``base_band`` of the measured base,
            :mod:`casadi_am.allocation.update`) that the integral state gives up, by the
            same back-calculation as the anti-windup (:mod:`casadi_am.tracking.law`); 0
            leaves the integral as the anti-windup alone has it. The default, ``[0.4, 0.4, 1]``,
            is the choice of its tuning protocol over both plants (``docs/anti-windup.md``): the
            horizontal share decides the wind cells, the vertical one the payload's. Applied only
            with ``anti_windup`` (:attr:`anchor_share`): off, the law is the paper's.
    """

    Lambda: Any = 0.2
    K: Any = 1.2
    delta_E: float = 0.01
    anti_windup: bool = True
    observer_bandwidth: float = 0.0
    anchor_unwind: Any = (0.4, 0.4, 1.0)

    def __post_init__(self) -> None:
        try:  # a gain is not an envelope: its errors are ConfigurationError
            lam = as_axes("Lambda", self.Lambda)
            k = as_axes("K", self.K)
        except EnvelopeError as err:
            raise ConfigurationError(f"tracking gain {err}") from None
        if np.any(lam <= 0):
            raise ConfigurationError(
                f"tracking gain Lambda = {lam}: must be positive on every axis"
            )
        if np.any(k <= 0):
            raise ConfigurationError(f"tracking gain K = {k}: must be positive on every axis")
        if not (np.isfinite(self.delta_E) and self.delta_E >= 0):
            raise ConfigurationError(f"delta_E = {self.delta_E!r}: must be non-negative [m/s]")
        if not isinstance(self.anti_windup, bool):
            raise ConfigurationError(f"anti_windup = {self.anti_windup!r}: expected True or False")
        bw = self.observer_bandwidth
        if not (is_real(bw) and bw >= 0):
            raise ConfigurationError(
                f"observer_bandwidth = {bw!r}: expected a non-negative number [rad/s] (0: off)"
            )
        object.__setattr__(self, "observer_bandwidth", float(bw))
        object.__setattr__(self, "anchor_unwind", _share(self.anchor_unwind))
        object.__setattr__(self, "Lambda", lam)
        object.__setattr__(self, "K", k)

    @property
    def anchor_share(self) -> np.ndarray:
        """(3,) the anchor's share the law gives up per axis: ``anchor_unwind`` with
        ``anti_windup``, else zeros (the paper's law)."""
        return self.anchor_unwind if self.anti_windup else np.zeros(3)

    @property
    def delta_z(self) -> float:
        """Theorem 1's bound on ``||z||`` [m]:
        ``(lmin(Lambda) + lmax(Lambda)) delta_E / (lmin(Lambda) lmin(K))``."""
        lam_min, lam_max = float(np.min(self.Lambda)), float(np.max(self.Lambda))
        return (lam_min + lam_max) * self.delta_E / (lam_min * float(np.min(self.K)))


__all__ = ["TrackingGains"]
