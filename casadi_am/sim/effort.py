"""What a run cost the vehicle, and how its terminal error divides: the effort and safety
figures a comparison of methods needs beside the paper's metrics (:mod:`casadi_am.sim.metrics`).

From the true states at every control period (``0..n``) and the commands:

- **tilt**: the angle between the body's thrust axis and the vertical,
  ``arccos(R_B[2, 2])`` [deg]; its peak is judged against the flight controller's tilt limit;
- **base acceleration**: ``||p_B[k+1] - 2 p_B[k] + p_B[k-1]|| / dt^2`` [m/s^2], the true base's
  mean acceleration over two periods;
- **effector speed**: ``||p_E[k+1] - p_E[k]|| / dt`` [m/s], true;
- **commanded speeds**: the law's ``||pdot_E,d||`` and the base reference's
  ``||p_B,d[k+1] - p_B,d[k]|| / dt`` [m/s], and the command effort
  ``sum ||pdot_E,d||^2 dt`` [m^2/s];
- ``||Delta||``: its mean over the run (the peak is :class:`~casadi_am.sim.metrics.RunMetrics`'
  ``max_delta_norm``);
- **terminal error split** (preset method): over the paper's terminal window (5 s from the
  first entry into ``||rho_inf||``), the mean of ``||alpha||`` (the preset trajectory's own
  tail, what the metric measures of the design whatever the loop does) and of
  ``||e - alpha||`` (the loop's residual); ``None`` without a preset trajectory;
- the mean error over ``[t_p, t_p + 5 s]``: the same window for every method, whatever its
  first entry.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .metrics import TERMINAL_WINDOW


@dataclass(frozen=True)
class EffortMetrics:
    """The effort and safety figures of one run (module docstring); ``None`` where undefined
    (a window outside the run, a method without a preset trajectory)."""

    peak_tilt_deg: float
    peak_base_acceleration_m_s2: float
    peak_effector_speed_m_s: float
    peak_command_speed_m_s: float
    peak_base_reference_speed_m_s: float
    command_effort_m2_s: float
    mean_delta_norm: float
    terminal_alpha_tail_m: float | None
    terminal_residual_m: float | None
    post_tp_error_m: float | None

    def as_dict(self) -> dict[str, Any]:
        """The figures as a JSON-ready dict."""
        return asdict(self)


@dataclass(frozen=True)
class TrueStates:
    """The true states of a run at the control periods ``0..n``.

    Attributes:
        p_B: (n + 1, 3) base position [m].
        R_B: (n + 1, 3, 3) attitude, body to inertial.
        p_E: (n + 1, 3) effector position [m].
    """

    p_B: np.ndarray
    R_B: np.ndarray
    p_E: np.ndarray


def effort_metrics(
    t: np.ndarray,
    truth: TrueStates,
    e: np.ndarray,
    alpha: np.ndarray,
    pdot_Ed: np.ndarray,
    p_B_d: np.ndarray,
    delta: np.ndarray,
    t_p: float,
    first_entry_s: float | None,
) -> EffortMetrics:
    """The figures of the module docstring.

    Args:
        t: (n,) time of each control period [s] (uniform, at least two periods).
        truth: the true states at ``0..n``.
        e: (n, 3) tracking error [m]; ``alpha``: (n, 3) preset trajectory [m] (NaN: none).
        pdot_Ed: (n, 3) commanded effector velocity [m/s]; ``p_B_d``: (n, 3) base
            reference [m]; ``delta``: (n, 3) ``Delta`` [m/s].
        t_p: preset time [s]; ``first_entry_s``: the first entry into ``||rho_inf||`` [s].
    """
    dt = float(t[1] - t[0])
    tilt = np.degrees(np.arccos(np.clip(truth.R_B[:, 2, 2], -1.0, 1.0)))
    accel = np.diff(truth.p_B, 2, axis=0) / dt**2
    speed = np.linalg.norm(np.diff(truth.p_E, axis=0), axis=1) / dt
    command = np.linalg.norm(pdot_Ed, axis=1)
    base_ref = np.linalg.norm(np.diff(p_B_d, axis=0), axis=1) / dt
    tail = residual = None
    if first_entry_s is not None and np.all(np.isfinite(alpha)):
        window = (t >= first_entry_s) & (t <= first_entry_s + TERMINAL_WINDOW)
        tail = float(np.mean(np.linalg.norm(alpha[window], axis=1)))
        residual = float(np.mean(np.linalg.norm((e - alpha)[window], axis=1)))
    after = (t >= t_p) & (t <= t_p + TERMINAL_WINDOW)
    post = float(np.mean(np.linalg.norm(e[after], axis=1))) if after.any() else None
    return EffortMetrics(
        peak_tilt_deg=float(np.max(tilt)),
        peak_base_acceleration_m_s2=float(np.max(np.linalg.norm(accel, axis=1))),
        peak_effector_speed_m_s=float(np.max(speed)),
        peak_command_speed_m_s=float(np.max(command)),
        peak_base_reference_speed_m_s=float(np.max(base_ref)) if base_ref.size else 0.0,
        command_effort_m2_s=float(np.sum(command**2) * dt),
        mean_delta_norm=float(np.mean(np.linalg.norm(delta, axis=1))),
        terminal_alpha_tail_m=tail,
        terminal_residual_m=residual,
        post_tp_error_m=post,
    )


__all__ = ["EffortMetrics", "TrueStates", "effort_metrics"]
