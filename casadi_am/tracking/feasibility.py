r"""Whether the vehicle can keep a designed promise: the preset trajectory against what base
and arm together deliver.

The paper's design (Section III-A) and Lemma 1 only check that the preset trajectory
``alpha`` stays inside the envelope ``rho``; nothing asks whether the platform can move the
effector that fast. :func:`check_feasibility` does, per inertial axis, by following ``alpha``
with a model of what the allocation can deliver (:class:`Capacity`):

- the **base** moves at most at its speed limit and changes its velocity at most at its
  acceleration limit (the allocation's ``Limits``, and for the horizontal axes the flight
  controller's tilt limit, ``g tan(tilt)``), each derated by :data:`BASE_MARGIN` for the
  base's own tracking error and the law's feedback on top of ``alpha_dot``; it aims at
  ``alpha_dot`` plus the lag it has built up over :data:`RECOVERY_TIME`;
- the **arm** takes up the base's lag within its stroke (half its box, derated by
  :data:`ARM_MARGIN`: the effector-centric update also spends the arm on the base's tracking
  error and tilt) and its speed limit;
- what neither takes up is the **effector's lag** behind ``alpha``. The promise holds where
  ``|alpha(t)| + lag(t) + TRACKING_TIME |alpha_dot(t)| <= rho(t)`` on every axis at every
  time.

The verdict (:class:`Feasibility`) is feasible, or infeasible with the axis, the time, the
demand against the capacity, the smallest feasible preset time (:func:`min_feasible_t_p`, the
model's boundary) and the suggested one, :data:`SUGGESTION_FACTOR` times longer.
It is a model, not a proof: ``casadi-am soundness`` measures how often its verdicts hold in
closed loop.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..model.platform import CONTROL_PERIOD
from .preset import PresetTrajectory

BASE_MARGIN = 0.85
"""Share of the base's speed and acceleration limits the check lets ``alpha`` use: the rest is
left for the base's tracking error (the flight controller's position loop lags its reference
by up to about 10 % of the commanded speed in this simulator's runs) and for the law's
feedback terms, which add to ``alpha_dot`` while ``z`` is inside its bound."""
ARM_MARGIN = 0.5
"""Share of the arm's stroke (half its box per axis) the check lets the base's lag use; the
effector-centric update spends the rest on the base's tracking error and tilt."""
TRACKING_TIME = 0.1
"""[s] by which the closed loop trails what the model delivers: the check keeps
``TRACKING_TIME |alpha_dot|`` of the envelope free on every axis (the law's own tracking of
``alpha`` and the flight controller's position loop lag a moving reference by about a time
constant times its speed, which the model does not simulate). Calibrated with ``casadi-am
soundness --seed 0`` and evaluated on other generator seeds (``docs/feasibility.md``)."""
SUGGESTION_FACTOR = 1.2
"""The preset time suggested for a refused task, as a multiple of the smallest feasible one:
the model's boundary has no margin left (there, 10 of 31 refused tasks broke their envelope in
closed loop, by 1.00-2.07, mostly on z from the base's altitude error under hard horizontal
acceleration, which the per-axis model does not see). The smallest factor on a 0.1 grid that
kept the envelope in every seed of every refused task of the calibration sets (generator seeds
0 and 2, 100 tasks, 3 seeds each: 59 tasks); evaluated on other seeds (``docs/feasibility.md``)."""
RECOVERY_TIME = 1.0
"""[s] over which the base aims to make up its lag behind ``alpha`` (the allocation's
velocity tracking pulls it back at about this rate once the demand allows)."""


@dataclass(frozen=True)
class Capacity:
    """What base and arm together can deliver at the effector, per inertial axis, at level
    attitude (the Delta frame is the body frame here); from the allocation's limits by
    :func:`casadi_am.allocation.limits.capacity`.

    Attributes:
        base_speed: (3,) [m/s], after :data:`BASE_MARGIN`.
        base_acceleration: (3,) [m/s^2], after :data:`BASE_MARGIN` (horizontal axes: also
            within the tilt limit).
        arm_speed: (3,) [m/s].
        arm_stroke: (3,) [m], half the arm box after :data:`ARM_MARGIN`.
    """

    base_speed: np.ndarray
    base_acceleration: np.ndarray
    arm_speed: np.ndarray
    arm_stroke: np.ndarray


@dataclass(frozen=True)
class Feasibility:
    """The verdict of :func:`check_feasibility` (JSON-ready through :meth:`as_dict`).

    Attributes:
        feasible: whether ``|alpha| + lag + TRACKING_TIME |alpha_dot| <= rho`` on every axis
            at every time.
        margin: (3,) smallest ``rho - |alpha| - lag - TRACKING_TIME |alpha_dot|`` over time
            per axis [m] (negative where infeasible).
        peak_speed: (3,) largest ``|alpha_dot|`` per axis [m/s], the demand.
        peak_acceleration: (3,) largest ``|alpha_ddot|`` per axis [m/s^2].
        capacity: what was checked against.
        axis: the first axis that breaks (0, 1, 2), or ``None``.
        time: when it breaks first [s], or ``None``.
        reason: one line, what the vehicle cannot do.
        min_feasible_t_p: the smallest preset time [s] the same task is feasible at, where
            computed (``None``: not asked, or none up to 64 times ``t_p``): the model's
            boundary; a feasible task's own ``t_p``.
    """

    feasible: bool
    margin: np.ndarray
    peak_speed: np.ndarray
    peak_acceleration: np.ndarray
    capacity: Capacity
    axis: int | None = None
    time: float | None = None
    reason: str = ""
    min_feasible_t_p: float | None = None

    @property
    def suggested_t_p(self) -> float | None:
        """The preset time [s] to use instead: a feasible task's own, a refused one's
        :data:`SUGGESTION_FACTOR` times :attr:`min_feasible_t_p` (``None`` where that is)."""
        if self.min_feasible_t_p is None or self.feasible:
            return self.min_feasible_t_p
        return SUGGESTION_FACTOR * self.min_feasible_t_p

    @property
    def advice(self) -> str:
        """What to do instead, one clause: the suggested and the smallest feasible preset
        time, or that none up to 64 times this one is feasible."""
        shortest, suggested = self.min_feasible_t_p, self.suggested_t_p
        if shortest is None or suggested is None:
            return "no preset time up to 64 times this one is feasible"
        return (
            f"suggested preset time {suggested:.2f} s (the smallest feasible preset time by "
            f"the model is {shortest:.2f} s)"
        )

    def as_dict(self) -> dict[str, object]:
        """The verdict as JSON-ready values (arrays as lists, per axis x, y, z)."""
        return {
            "feasible": self.feasible,
            "margin_m": self.margin.tolist(),
            "peak_speed_m_s": self.peak_speed.tolist(),
            "peak_acceleration_m_s2": self.peak_acceleration.tolist(),
            "capacity": {
                "base_speed_m_s": self.capacity.base_speed.tolist(),
                "base_acceleration_m_s2": self.capacity.base_acceleration.tolist(),
                "arm_speed_m_s": self.capacity.arm_speed.tolist(),
                "arm_stroke_m": self.capacity.arm_stroke.tolist(),
            },
            "axis": None if self.axis is None else "xyz"[self.axis],
            "time_s": self.time,
            "reason": self.reason,
            "min_feasible_t_p_s": self.min_feasible_t_p,
            "suggested_t_p_s": self.suggested_t_p,
        }


def effector_lag(
    alpha: np.ndarray, alpha_dot: np.ndarray, capacity: Capacity, dt: float = CONTROL_PERIOD
) -> np.ndarray:
    """(n, 3) how far [m] the effector falls behind ``alpha`` (n, 3) [m] sampled every
    ``dt`` [s], with velocity ``alpha_dot`` (n, 3) [m/s], under ``capacity`` (module
    docstring): the base's lag beyond what the arm's stroke and speed take up."""
    n = alpha.shape[0]
    v = np.zeros(3)  # base velocity
    lag = np.zeros(3)  # base position behind alpha (signed, along alpha's motion)
    arm = np.zeros(3)  # arm displacement taking up the lag
    out = np.empty((n, 3))
    for k in range(n):
        target = alpha_dot[k] - lag / RECOVERY_TIME  # make up the lag (lag = base - alpha)
        dv = np.clip(target - v, -capacity.base_acceleration * dt, capacity.base_acceleration * dt)
        v = np.clip(v + dv, -capacity.base_speed, capacity.base_speed)
        lag = lag + (v - alpha_dot[k]) * dt
        # The arm moves toward -lag (covering it) at its speed, within its stroke.
        step = np.clip(-lag - arm, -capacity.arm_speed * dt, capacity.arm_speed * dt)
        arm = np.clip(arm + step, -capacity.arm_stroke, capacity.arm_stroke)
        out[k] = np.abs(lag + arm)
    return out


def check_feasibility(
    trajectory: PresetTrajectory,
    capacity: Capacity,
    dt: float = CONTROL_PERIOD,
    horizon: float | None = None,
) -> Feasibility:
    """Whether the vehicle of ``capacity`` keeps ``trajectory``'s promise (module docstring),
    sampled every ``dt`` [s] up to ``horizon`` (by default ten envelope time constants
    ``1 / l_E``, past ``t_p``)."""
    cap = capacity
    env = trajectory.envelope
    t_end = horizon if horizon is not None else 10.0 / env.decay
    t = np.arange(0.0, t_end + dt / 2, dt)
    alpha, alpha_dot = trajectory.alpha(t), trajectory.alpha_dot(t)
    lag = effector_lag(alpha, alpha_dot, cap, dt)
    slack = env.rho(t) - np.abs(alpha) - lag - TRACKING_TIME * np.abs(alpha_dot)
    margin = slack.min(axis=0)
    peak_v = np.abs(alpha_dot).max(axis=0)
    peak_a = np.abs(trajectory.alpha_ddot(t)).max(axis=0)
    if np.all(margin >= 0):
        return Feasibility(True, margin, peak_v, peak_a, cap)
    k_, axis_ = np.unravel_index(int(np.argmax((slack < 0).ravel())), slack.shape)
    k, axis = int(k_), int(axis_)
    name = "xyz"[axis]
    reason = (
        f"on {name} at t = {t[k]:.2f} s the effector falls {100 * lag[k, axis]:.1f} cm behind the "
        f"preset trajectory, outside the envelope: the trajectory asks up to "
        f"{peak_v[axis]:.2f} m/s and {peak_a[axis]:.1f} m/s^2 on {name}, the base delivers "
        f"{cap.base_speed[axis]:.2f} m/s and {cap.base_acceleration[axis]:.1f} m/s^2 (with the "
        f"arm's {100 * cap.arm_stroke[axis]:.0f} cm of stroke)"
    )
    return Feasibility(False, margin, peak_v, peak_a, cap, axis, float(t[k]), reason)


def min_feasible_t_p(
    build: Callable[[float], PresetTrajectory],
    t_p: float,
    capacity: Capacity,
    dt: float = CONTROL_PERIOD,
) -> float | None:
    """The smallest preset time [s] at which ``build(t_p)`` is feasible, to 1 % (doubling
    from ``t_p``, then bisection), or ``None`` when none up to 64 ``t_p`` is. ``t_p`` itself
    when it is feasible already."""

    def ok(tp: float) -> bool:
        return check_feasibility(build(tp), capacity, dt).feasible

    return t_p if ok(t_p) else smallest_preset_time(ok, t_p, doublings=6, rel_tol=0.01)


def smallest_preset_time(
    ok: Callable[[float], bool], t_p: float, doublings: int, rel_tol: float
) -> float | None:
    """The smallest preset time [s] above ``t_p`` at which ``ok`` holds, for an ``ok`` that
    fails at ``t_p`` and holds from some longer time on: ``t_p`` doubled up to ``doublings``
    times, then bisection until the bracket is within ``rel_tol`` of its upper end (the
    value returned, where ``ok`` holds); ``None`` when no doubling passes. The one search of
    the designer's shortest preset times (the vehicle's, and the speed limit's in
    :func:`~casadi_am.tracking.design.design_from_metrics`)."""
    lo, hi = t_p, t_p
    for _ in range(doublings):
        hi *= 2.0
        if ok(hi):
            break
        lo = hi
    else:
        return None
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


__all__ = [
    "ARM_MARGIN",
    "BASE_MARGIN",
    "RECOVERY_TIME",
    "TRACKING_TIME",
    "Capacity",
    "Feasibility",
    "check_feasibility",
    "effector_lag",
    "min_feasible_t_p",
    "smallest_preset_time",
]
