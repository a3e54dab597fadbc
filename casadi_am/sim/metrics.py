"""Metrics of one closed-loop run, in the paper's definitions (Section V).

- mean tracking error: time average of ``||e||`` over the run [m];
- convergence time: the first time after which ``||e|| <= ||rho_inf||`` holds to the end [s];
- first entry: the first time ``||e|| <= ||rho_inf||`` [s];
- terminal tracking error: mean of ``||e||`` (and of ``|e_nu|`` per axis) in the 5 s after
  the first entry (the paper's "average error within five seconds after
  ``||e_E|| <= ||rho_inf||``") [m];
- completion time: the first entry, the paper's task time for grasping and peg-in-hole [s];
- envelope violations: control steps with ``|e_nu| > rho_nu(t)`` on some axis, and the worst
  ``max_nu |e_nu| / rho_nu``;
- allocator fallbacks, clamps and box resolutions; the largest ``||Delta||`` with
  ``Delta = pdot_E - pdot_E,d`` (Theorem 1's assumption, measured over each period) [m/s],
  and the largest ``||Delta - hat Delta||``, what Theorem 1 assumes of a law that compensates
  an estimate ``hat Delta`` (:mod:`casadi_am.tracking.observer`; ``||Delta||`` without one);
- for a law with a preset trajectory, the share of the envelope that ``z = e - alpha``, the
  law's response to ``Delta - hat Delta``, takes: ``max_t max_nu |z_nu| / rho_nu``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

TERMINAL_WINDOW = 5.0
"""Length of the terminal-error window [s] (paper)."""


@dataclass(frozen=True)
class RunMetrics:
    """The metrics of one run (see the module docstring); ``None`` where undefined."""

    mean_error_m: float
    convergence_time_s: float | None
    first_entry_s: float | None
    terminal_error_m: float | None
    terminal_error_axes_m: list[float] | None
    completion_time_s: float | None
    envelope_violation_steps: int
    worst_envelope_ratio: float
    fallbacks: int
    clamps: int
    resolutions: int
    max_delta_norm: float
    final_error_m: float
    max_delta_error_norm: float
    z_envelope_share: float | None

    def as_dict(self) -> dict[str, Any]:
        """The metrics as a JSON-ready dict."""
        return asdict(self)


def compute_metrics(
    t: np.ndarray,
    e: np.ndarray,
    rho: np.ndarray,
    rho_inf: np.ndarray,
    delta: np.ndarray,
    fallbacks: np.ndarray,
    clamps: np.ndarray,
    resolutions: np.ndarray,
    delta_hat: np.ndarray | None = None,
    alpha: np.ndarray | None = None,
) -> RunMetrics:
    """Metrics from the time series.

    Args:
        t: (n,) time [s] at each control step.
        e: (n, 3) tracking error ``p_E - p_O`` [m] (true positions).
        rho: (n, 3) envelope half-width [m].
        rho_inf: (3,) steady-state half-width [m].
        delta: (n, 3) ``pdot_E - pdot_E,d`` [m/s].
        fallbacks: (n,) per step, whether the QP's fallback was used.
        clamps: (n,) per step, whether the command was clamped.
        resolutions: (n,) per step, whether a bound conflict was resolved.
        delta_hat: (n, 3) the law's estimate of ``delta`` [m/s]; ``None``: no estimate.
        alpha: (n, 3) the preset trajectory [m]; ``None`` or NaN: a law without one.
    """
    norm = np.linalg.norm(e, axis=1)
    tol = float(np.linalg.norm(rho_inf))
    inside = norm <= tol
    first = int(np.argmax(inside)) if inside.any() else None
    outside = np.flatnonzero(~inside)
    if not inside[-1]:
        converged = None
    elif outside.size == 0:
        converged = 0
    else:
        converged = int(outside[-1]) + 1
    terminal = terminal_axes = None
    if first is not None:
        window = (t >= t[first]) & (t <= t[first] + TERMINAL_WINDOW)
        terminal = float(np.mean(norm[window]))
        terminal_axes = [float(v) for v in np.mean(np.abs(e[window]), axis=0)]
    ratio = np.max(np.abs(e) / rho, axis=1)
    error = delta if delta_hat is None else delta - delta_hat
    share = None
    if alpha is not None and np.all(np.isfinite(alpha)):
        share = float(np.max(np.abs(e - alpha) / rho))
    return RunMetrics(
        mean_error_m=float(np.mean(norm)),
        convergence_time_s=None if converged is None else float(t[converged]),
        first_entry_s=None if first is None else float(t[first]),
        terminal_error_m=terminal,
        terminal_error_axes_m=terminal_axes,
        completion_time_s=None if first is None else float(t[first]),
        envelope_violation_steps=int(np.sum(ratio > 1.0)),
        worst_envelope_ratio=float(np.max(ratio)),
        fallbacks=int(np.sum(fallbacks)),
        clamps=int(np.sum(clamps)),
        resolutions=int(np.sum(resolutions)),
        max_delta_norm=float(np.max(np.linalg.norm(delta, axis=1))),
        final_error_m=float(norm[-1]),
        max_delta_error_norm=float(np.max(np.linalg.norm(error, axis=1))),
        z_envelope_share=share,
    )


__all__ = ["TERMINAL_WINDOW", "RunMetrics", "compute_metrics"]
