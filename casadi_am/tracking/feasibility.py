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
- what neither takes up is the **effector's lag** behind ``alpha``;
- the closed loop also carries errors the per-axis model does not produce: its steady error
  holding a point (:data:`STEADY_ERROR`, sensor noise through the loop) and, on z, the
  base's **altitude error after a hard diagonal start** (:func:`tilt_coupling`): when the
  trajectory asks both horizontal axes at once for more than the base's per-axis
  acceleration, the base sags while it tilts and the law's integral returns the sag seconds
  later, when the envelope has closed.

The promise holds where ``|alpha(t)| + lag(t) + TRACKING_TIME |alpha_dot(t)| + STEADY_ERROR +
coupling(t) <= rho(t)`` on every axis at every time.

The verdict (:class:`Feasibility`) is feasible, or infeasible with the axis, the time, the
demand against the capacity, the smallest feasible preset time (:func:`min_feasible_t_p`, the
model's boundary) and the suggested one, :data:`SUGGESTION_FACTOR` times longer.
It is a model, not a proof: ``casadi-am soundness`` measures how often its verdicts hold in
closed loop.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..model.platform import CONTROL_PERIOD
from .gains import TrackingGains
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
STEADY_ERROR = np.array([7.09e-3, 7.06e-3, 6.31e-3])
"""(3,) [m] the closed loop's error holding a point, per axis, on the default plant, bounded
over the flights the studies draw (``casadi-am calibrate``, :mod:`casadi_am.studies.calibration`:
the preset method holding static point's target on the tuning seeds 1000-1019, from ``t_p``
on; MuJoCo: :attr:`~casadi_am.sim.plants.PlantSpec.steady_error`). Most of it is the position
sensor's bias (2 mm per axis, one standard deviation, drawn clipped at three;
``docs/simulator.md``), which the loop cannot see and so cannot remove: the true effector
holds about ``-b`` off. The value is the worst ``|e + b|`` of those flights (1.09, 1.06,
0.31 mm: sensor noise and the drawn vehicle) plus the largest bias a flight can draw (6 mm),
so it holds for every flight the dispersion can draw. An envelope's ``rho_inf`` must at least
hold it. Until 2026-12-24 it was the nominal vehicle's (0.60, 0.54, 0.22 mm), and a task with
``rho_inf`` = 3 mm at ``t_p`` = 8 s was accepted and kept its envelope in 4 of 20 drawn
flights; until 2026-12-25 the worst ``|e|`` of the 20 flights (4.78, 4.53, 5.63 mm), which
the evaluation seeds' hold passed by 1.1 mm on x and y (5.90, 5.52 mm;
``docs/feasibility.md``); until the plant's two-body coupling (2026-12-25), 7.40, 7.10 and
6.31 mm; until the allocation's fifth pass (a 3 cm band), 7.24, 7.06 and 6.31 mm."""
TILT_COUPLING = 0.0
"""[s^2] the altitude error [m] (:func:`tilt_coupling`'s peak) per m/s^2 by which the
trajectory's acceleration on both horizontal axes at once (``min(|alpha_ddot_x|,
|alpha_ddot_y|)``) exceeds the base's per-axis acceleration (:attr:`Capacity.base_acceleration`).
The allocation limits the base per axis, the arm takes up the rest and the flight
controller's position loop then closes the base's lag with tilt: a diagonal start tilts
the base further than one along an axis (static point, seed 0: 33 deg against 24 deg at the
same acceleration norm), and the base sags while it tilts. Calibrated on a family of
static-point moves (diagonal, 0.85-1.7 m, ``t_p`` 4-6 s, ``rho_inf`` 1-1.5 cm, 72 tasks,
CasADi plant, the shipped law and allocation, drawn flights of seeds 0-4): the smallest value
on a 0.001 grid with which no accepted task broke its envelope. With the default limits
(2.0 m/s^2 on x and on y) that is 0: no task of the family breaks, even with no reserve, and
on the nominal vehicle none does either. With 2.5 m/s^2 on x and y (the default before) it
was 0.004: below it one accepted task broke (1.13 m, ``t_p`` 4 s, ``rho_inf`` 1 cm, in 2 of its
5 flights). Evaluated on the soundness study's draws, which it never saw
(``docs/feasibility.md``). A vehicle with a higher horizontal limit calibrates its own value on
the same family; on MuJoCo, whose base sags about half as much in the same start (the arm's
reaction comes from distributed link masses), the rule gave 0 at 2.5 already
(:attr:`~casadi_am.sim.plants.PlantSpec`)."""
RHO0_FACTOR_MAX = 4.0
"""The largest factor on ``rho0`` :func:`min_rho0_factor` tries: past it the envelope's start
says little about the task."""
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
        steady_error: (3,) [m] the closed loop's error holding a point, measured on the
            plant (:data:`STEADY_ERROR`: the default plant's).
        tilt_coupling: [s^2] the altitude error per m/s^2 of diagonal start beyond the base's
            per-axis acceleration, measured on the plant (:data:`TILT_COUPLING`).
    """

    base_speed: np.ndarray
    base_acceleration: np.ndarray
    arm_speed: np.ndarray
    arm_stroke: np.ndarray
    steady_error: np.ndarray = field(default_factory=lambda: STEADY_ERROR.copy())
    tilt_coupling: float = TILT_COUPLING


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
        rho0_factor: the smallest factor [-] on ``rho0`` that makes the task feasible at its
            own ``t_p`` (a looser start lowers Lemma 1's ``c`` and with it the trajectory's
            initial acceleration, ``|e0| l_E (c + l_E)``), to 1 %, where one up to
            :data:`RHO0_FACTOR_MAX` does; ``None`` where none does or it was not asked.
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
    rho0_factor: float | None = None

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
            advice = "no preset time up to 64 times this one is feasible"
        else:
            advice = (
                f"suggested preset time {suggested:.2f} s (the smallest feasible preset time "
                f"by the model is {shortest:.2f} s)"
            )
        if self.rho0_factor is not None and not self.feasible:
            advice += (
                f"; or keep t_p and widen rho0 more than {self.rho0_factor:.2f} times (the "
                f"model's boundary, no margin)"
            )
        return advice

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
                "steady_error_m": self.capacity.steady_error.tolist(),
                "tilt_coupling_s2": self.capacity.tilt_coupling,
            },
            "axis": None if self.axis is None else "xyz"[self.axis],
            "time_s": self.time,
            "reason": self.reason,
            "min_feasible_t_p_s": self.min_feasible_t_p,
            "suggested_t_p_s": self.suggested_t_p,
            "rho0_factor": self.rho0_factor,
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


def tilt_coupling(
    t: np.ndarray, alpha_ddot: np.ndarray, capacity: Capacity, gains: TrackingGains
) -> np.ndarray:
    """(n, 3) the envelope [m] kept free on z for the base's altitude error after a hard
    diagonal start (``capacity.tilt_coupling``, :data:`TILT_COUPLING`), at times ``t`` (n,)
    [s], from ``alpha_ddot`` (n, 3) [m/s^2]; zero on x and y.

    The size is ``tilt_coupling`` times the largest excess of ``min(|alpha_ddot_x|,
    |alpha_ddot_y|)`` over the base's per-axis acceleration. Its course in time is the law's:
    a sag of the base at ``t_s`` (the time of that largest excess) is a velocity error
    ``Delta``, and the law's response to it, ``h(t) = (K e^{-K t} - Lambda e^{-Lambda t}) /
    (K - Lambda)`` on z, first gives the sag back (rate ``K``) and then, once the integral has
    collected it, overshoots the other way on the slow mode: the reserve follows that second
    lobe, ``max(0, -h(t - t_s))``, scaled to its peak (at ``ln(K^2 / Lambda^2) / (K -
    Lambda)``, 3.6 s at the paper's gains)."""
    both = np.minimum(np.abs(alpha_ddot[:, 0]), np.abs(alpha_ddot[:, 1]))
    excess = both - float(np.min(capacity.base_acceleration[:2]))
    out = np.zeros_like(alpha_ddot)
    k_s = int(np.argmax(excess))
    if excess[k_s] <= 0.0:
        return out
    lobe = np.maximum(0.0, -_law_response(t - t[k_s], float(gains.K[2]), float(gains.Lambda[2])))
    lobe[t < t[k_s]] = 0.0
    out[:, 2] = capacity.tilt_coupling * excess[k_s] * lobe / lobe.max()
    return out


def _law_response(t: np.ndarray, k: float, lam: float) -> np.ndarray:
    """The tracking law's ``z`` after a unit impulse of ``Delta`` at ``t = 0`` (``zdot =
    -Lambda z - K sigma + Delta``), ``h(t)`` of :func:`tilt_coupling`, for ``t >= 0``."""
    t = np.maximum(t, 0.0)
    if abs(k - lam) < 1e-9 * max(k, lam):
        h = (1.0 - k * t) * np.exp(-k * t)
    else:
        h = (k * np.exp(-k * t) - lam * np.exp(-lam * t)) / (k - lam)
    return np.asarray(h, dtype=float)


def check_feasibility(
    trajectory: PresetTrajectory,
    capacity: Capacity,
    dt: float = CONTROL_PERIOD,
    horizon: float | None = None,
    gains: TrackingGains | None = None,
) -> Feasibility:
    """Whether the vehicle of ``capacity`` keeps ``trajectory``'s promise (module docstring)
    under the law of ``gains`` (the paper's by default), sampled every ``dt`` [s] up to
    ``horizon`` (by default ten envelope time constants ``1 / l_E``, past ``t_p``)."""
    cap = capacity
    env = trajectory.envelope
    t_end = horizon if horizon is not None else 10.0 / env.decay
    t = np.arange(0.0, t_end + dt / 2, dt)
    alpha, alpha_dot, alpha_ddot = (
        trajectory.alpha(t),
        trajectory.alpha_dot(t),
        trajectory.alpha_ddot(t),
    )
    lag = effector_lag(alpha, alpha_dot, cap, dt)
    coupling = tilt_coupling(t, alpha_ddot, cap, gains or TrackingGains())
    reserve = TRACKING_TIME * np.abs(alpha_dot) + cap.steady_error + coupling
    slack = env.rho(t) - np.abs(alpha) - lag - reserve
    margin = slack.min(axis=0)
    peak_v = np.abs(alpha_dot).max(axis=0)
    peak_a = np.abs(alpha_ddot).max(axis=0)
    if np.all(margin >= 0):
        return Feasibility(True, margin, peak_v, peak_a, cap)
    k_, axis_ = np.unravel_index(int(np.argmax((slack < 0).ravel())), slack.shape)
    k, axis = int(k_), int(axis_)
    both = float(np.minimum(np.abs(alpha_ddot[:, 0]), np.abs(alpha_ddot[:, 1])).max())
    trail = TRACKING_TIME * np.abs(alpha_dot[k])
    reason = _reason(
        axis, float(t[k]), env.rho_inf, lag[k], trail, coupling[k], both, peak_v, peak_a, cap
    )
    return Feasibility(False, margin, peak_v, peak_a, cap, axis, float(t[k]), reason)


def _reason(
    axis: int,
    t: float,
    rho_inf: np.ndarray,
    lag: np.ndarray,
    trail: np.ndarray,
    coupling: np.ndarray,
    both: float,
    peak_v: np.ndarray,
    peak_a: np.ndarray,
    cap: Capacity,
) -> str:
    """What the vehicle cannot do, one clause, for an envelope first broken on ``axis`` at
    ``t`` [s], with the model's ``lag``, ``trail`` (``TRACKING_TIME |alpha_dot|``) and
    ``coupling`` (3,) [m] there."""
    name = "xyz"[axis]
    floor = cap.steady_error[axis]
    if rho_inf[axis] < floor:
        return (
            f"rho_inf on {name} is {1000 * rho_inf[axis]:.2f} mm, below the closed loop's "
            f"steady error holding a point ({1000 * floor:.2f} mm): rho_inf of at least "
            f"{1000 * floor:.2f} mm would be accepted on {name}"
        )
    if coupling[axis] > lag[axis]:
        return (
            f"on z at t = {t:.2f} s the base's altitude error after the diagonal start "
            f"({100 * coupling[axis]:.1f} cm: the trajectory asks up to {both:.1f} m/s^2 of x "
            f"and y at once, the base {cap.base_acceleration[0]:.1f} m/s^2 per axis) leaves "
            f"the effector outside the envelope"
        )
    return (
        f"on {name} at t = {t:.2f} s the effector falls {100 * lag[axis]:.1f} cm behind the "
        f"preset trajectory and trails it by {100 * trail[axis]:.1f} cm more at the speed "
        f"asked, outside the envelope: the trajectory asks up to "
        f"{peak_v[axis]:.2f} m/s and {peak_a[axis]:.1f} m/s^2 on {name}, the base delivers "
        f"{cap.base_speed[axis]:.2f} m/s and {cap.base_acceleration[axis]:.1f} m/s^2 (with the "
        f"arm's {100 * cap.arm_stroke[axis]:.0f} cm of stroke)"
    )


def min_feasible_t_p(
    build: Callable[[float], PresetTrajectory],
    t_p: float,
    capacity: Capacity,
    dt: float = CONTROL_PERIOD,
    gains: TrackingGains | None = None,
) -> float | None:
    """The smallest preset time [s] at which ``build(t_p)`` is feasible, to 1 % (doubling
    from ``t_p``, then bisection), or ``None`` when none up to 64 ``t_p`` is. ``t_p`` itself
    when it is feasible already."""

    def ok(tp: float) -> bool:
        return check_feasibility(build(tp), capacity, dt, gains=gains).feasible

    return t_p if ok(t_p) else smallest_preset_time(ok, t_p, doublings=6, rel_tol=0.01)


def min_rho0_factor(
    widen: Callable[[float], PresetTrajectory],
    capacity: Capacity,
    dt: float = CONTROL_PERIOD,
    gains: TrackingGains | None = None,
) -> float | None:
    """The smallest factor ``f`` in ``(1, RHO0_FACTOR_MAX]`` at which ``widen(f)`` (the task
    with ``f rho0``, same ``t_p``) is feasible, to 1 % (bisection), or ``None`` when even
    :data:`RHO0_FACTOR_MAX` is not."""

    def ok(f: float) -> bool:
        return check_feasibility(widen(f), capacity, dt, gains=gains).feasible

    lo, hi = 1.0, RHO0_FACTOR_MAX
    if not ok(hi):
        return None
    while hi - lo > 0.01 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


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
    "RHO0_FACTOR_MAX",
    "STEADY_ERROR",
    "TILT_COUPLING",
    "TRACKING_TIME",
    "Capacity",
    "Feasibility",
    "check_feasibility",
    "effector_lag",
    "min_feasible_t_p",
    "min_rho0_factor",
    "smallest_preset_time",
    "tilt_coupling",
]
