"""Designing the envelope and the preset trajectory from task metrics (paper Section III-A).

The user states what the task needs (the initial error, the steady-state accuracy
``rho_inf``, the preset time ``t_p``, optionally a speed limit); :func:`design_from_metrics`
returns an envelope, a Lemma-1 ``c``, and a report of whether Theorem 1's condition holds
for the given gains and whether ``t_p`` is long enough for the speed limit.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..exceptions import EnvelopeError, LemmaWarning
from .envelope import EPS_RATIO, Envelope, as_axes
from .feasibility import (
    Capacity,
    Feasibility,
    check_feasibility,
    min_feasible_t_p,
    min_rho0_factor,
    smallest_preset_time,
)
from .gains import TrackingGains
from .preset import MIN_MARGIN_FACTOR, Certificate, PresetTrajectory

RHO0_FACTOR = 2.0
"""Default ``rho0 = max(2 |e0|, |e0| + 2 rho_inf)``: the envelope starts twice as wide as the
error, as in the paper's examples, and never narrower than the Lemma needs."""


@dataclass(frozen=True)
class DesignReport:
    """Outcome of :func:`design_from_metrics`.

    Attributes:
        envelope: the designed envelope.
        trajectory: the preset trajectory, with ``c`` from Lemma 1 at ``eps = delta_z``.
        certificate: the numerical check of the trajectory inside the envelope.
        delta_z: Theorem 1's bound on ``||z||`` [m].
        theorem_holds: whether ``delta_z < min(rho_inf, rho0 - |e0|)`` on every axis.
        peak_speed: largest ``||alpha_dot(t)||`` [m/s], the speed the preset demands.
        speed_ok: whether ``peak_speed <= v_max`` (``True`` without a speed limit).
        min_t_p: the shortest preset time meeting the speed limit [s], when it is violated
            and one exists.
        messages: human-readable findings, one per line.
        feasibility: whether the vehicle keeps the promise
            (:func:`~casadi_am.tracking.feasibility.check_feasibility`, with the smallest
            feasible preset time), where a ``capacity`` was given.
    """

    envelope: Envelope
    trajectory: PresetTrajectory
    certificate: Certificate
    delta_z: float
    theorem_holds: bool
    peak_speed: float
    speed_ok: bool
    min_t_p: float | None
    messages: tuple[str, ...]
    feasibility: Feasibility | None = None


def _peak_speed(traj: PresetTrajectory, samples: int = 4001) -> float:
    t = np.linspace(0.0, 10.0 / traj.envelope.decay, samples)
    return float(np.max(np.linalg.norm(traj.alpha_dot(t), axis=1)))


def _build(
    e0: np.ndarray,
    edot0: np.ndarray,
    rho0: np.ndarray,
    rho_inf: np.ndarray,
    t_p: float,
    eps_ratio: float,
    eps: np.ndarray | None,
) -> PresetTrajectory:
    env = Envelope.design(rho0, rho_inf, t_p, eps_ratio)
    return PresetTrajectory(env, e0, edot0, c=None, eps=eps)


def design_from_metrics(
    e0: Any,
    rho_inf: Any,
    t_p: float,
    *,
    edot0: Any = 0.0,
    rho0: Any = None,
    v_max: float | None = None,
    gains: TrackingGains | None = None,
    eps_ratio: float = EPS_RATIO,
    capacity: Capacity | None = None,
) -> DesignReport:
    """Design an envelope and a preset trajectory that provably fit (Lemma 1, Theorem 1).

    Args:
        e0: (3,) initial tracking error [m].
        rho_inf: (3,) or scalar steady-state requirement [m].
        t_p: preset time [s].
        edot0: (3,) initial error rate [m/s].
        rho0: (3,) initial half-width [m]; by default ``max(2|e0|, |e0| + 2 rho_inf)``.
        v_max: the end-effector's speed limit [m/s], if any.
        gains: the tracking gains; the paper's (0.2, 1.2, delta_E = 0.01) by default.
        eps_ratio: ``eps_p / ||rho_inf||``.
        capacity: what the vehicle delivers at the effector
            (:func:`casadi_am.allocation.limits.capacity`); with it, the report says whether
            the vehicle keeps the promise and, where not, the smallest preset time at which
            it would.

    Raises:
        EnvelopeError: inputs that admit no design (see :class:`PresetTrajectory`).
    """
    e0 = as_axes("e0", e0)
    edot0 = as_axes("edot0", edot0)
    rho_inf = as_axes("rho_inf", rho_inf)
    gains = gains or TrackingGains()
    if rho0 is None:
        rho0 = np.maximum(RHO0_FACTOR * np.abs(e0), np.abs(e0) + 2.0 * rho_inf)
    rho0 = as_axes("rho0", rho0)
    delta_z = gains.delta_z
    eps, theorem_holds, messages = _lemma_eps(delta_z, e0, rho0, rho_inf)

    def build(tp: float, widen: float = 1.0) -> PresetTrajectory:  # widen: a factor on rho0
        wide = widen * rho0
        lemma = eps if widen == 1.0 else _lemma_eps(delta_z, e0, wide, rho_inf)[0]
        return _build(e0, edot0, wide, rho_inf, tp, eps_ratio, lemma)

    traj = build(t_p)
    cert = traj.certify()
    peak = _peak_speed(traj)
    speed_ok = v_max is None or peak <= v_max
    min_t_p = None if speed_ok else _speed_limit_t_p(build, t_p, float(v_max or 0), peak, messages)
    if not cert.certified:
        raise EnvelopeError("c", traj.c, f"the designed trajectory failed certification ({cert})")
    feasibility = None
    if capacity is not None:
        feasibility = vehicle_verdict(build, t_p, capacity, gains, lambda f: build(t_p, f))
        messages.append(_verdict_message(feasibility))
    return DesignReport(
        traj.envelope,
        traj,
        cert,
        delta_z,
        theorem_holds,
        peak,
        speed_ok,
        min_t_p,
        tuple(messages),
        feasibility,
    )


def _speed_limit_t_p(
    build: Callable[[float], PresetTrajectory],
    t_p: float,
    v_max: float,
    peak: float,
    messages: list[str],
) -> float | None:
    """The shortest preset time [s] whose trajectory stays within ``v_max`` [m/s] (doubling
    up to 2^30 ``t_p``, then bisection to 2^-50, to double precision), with what was found
    appended to ``messages``."""
    shortest = smallest_preset_time(
        lambda tp: _peak_speed(build(tp)) <= v_max, t_p, doublings=30, rel_tol=2.0**-50
    )
    messages.append(
        f"t_p = {t_p:g} s is too short for v_max = {v_max:g} m/s: the preset trajectory "
        f"needs {peak:.3g} m/s"
        + (f"; the shortest admissible t_p is {shortest:.3g} s" if shortest else "")
    )
    return shortest


def _verdict_message(verdict: Feasibility) -> str:
    if verdict.feasible:
        return "feasible for the vehicle"
    return f"NOT feasible for the vehicle: {verdict.reason}; {verdict.advice}"


def vehicle_verdict(
    build: Callable[[float], PresetTrajectory],
    t_p: float,
    capacity: Capacity,
    gains: TrackingGains | None = None,
    widen: Callable[[float], PresetTrajectory] | None = None,
) -> Feasibility:
    """:func:`~casadi_am.tracking.feasibility.check_feasibility` of ``build(t_p)`` under the
    law of ``gains``, with the smallest feasible preset time where it is infeasible and,
    given ``widen`` (the task at ``t_p`` with ``rho0`` times a factor), the smallest factor
    on ``rho0`` that would make it feasible."""
    verdict = check_feasibility(build(t_p), capacity, gains=gains)
    if verdict.feasible:
        return replace(verdict, min_feasible_t_p=t_p)
    shortest = min_feasible_t_p(build, t_p, capacity, gains=gains)
    factor = None if widen is None else min_rho0_factor(widen, capacity, gains=gains)
    return replace(verdict, min_feasible_t_p=shortest, rho0_factor=factor)


def task_trajectory(
    envelope: Envelope, e0: Any, gains: TrackingGains, c: Any = None
) -> tuple[PresetTrajectory, list[LemmaWarning]]:
    """The preset trajectory the preset controller designs at the start of a task: from the
    measured initial error ``e0`` (3,) [m], at rest (``edot0 = 0``), ``c`` given or from
    Lemma 1 with ``eps`` = Theorem 1's ``delta_z`` where it fits inside ``rho_inf`` and the
    margin ``rho0 - |e0|`` (and Lemma 1's default ``eps`` elsewhere); with the Lemma's
    warnings (a given ``c`` that breaks it), caught and returned."""
    e0 = np.asarray(e0, dtype=float)
    delta_z = gains.delta_z
    margin = envelope.rho0 - np.abs(e0)
    fits = bool(
        np.all(delta_z < np.minimum(envelope.rho_inf, margin)) and np.all(margin >= 2 * delta_z)
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LemmaWarning)
        traj = PresetTrajectory(
            envelope, e0, np.zeros(3), c=c, eps=delta_z if fits and delta_z > 0 else None
        )
    return traj, [w.message for w in caught if isinstance(w.message, LemmaWarning)]


def _lemma_eps(
    delta_z: float, e0: np.ndarray, rho0: np.ndarray, rho_inf: np.ndarray
) -> tuple[np.ndarray | None, bool, list[str]]:
    """Lemma 1's ``eps`` (Theorem 1's ``delta_z`` where the theorem holds and the margin
    ``rho0 - |e0|`` leaves room for it, else ``None``: Lemma 1's default), whether Theorem 1
    holds, and what was decided, in words."""
    messages: list[str] = []
    bound = np.minimum(rho_inf, rho0 - np.abs(e0))
    theorem_holds = bool(np.all(delta_z < bound))
    if theorem_holds:
        eps: np.ndarray | None = np.full(3, delta_z) if delta_z > 0 else None
        messages.append(
            f"Theorem 1 holds: delta_z = {delta_z:.4g} m < min(rho_inf, rho0 - |e0|) = "
            f"{np.array2string(bound, precision=4)} m"
        )
    else:
        eps = None
        messages.append(
            f"Theorem 1 does NOT hold: delta_z = {delta_z:.4g} m is not below "
            f"min(rho_inf, rho0 - |e0|) = {np.array2string(bound, precision=4)} m; "
            "raise K or lower delta_E"
        )
    if eps is not None and np.any(rho0 - np.abs(e0) < MIN_MARGIN_FACTOR * eps):
        eps = None
        messages.append(
            f"rho0 - |e0| is below {MIN_MARGIN_FACTOR:g} delta_z on some axis: c comes from "
            "Lemma 1 with the default eps instead of delta_z, so Theorem 1's c condition is "
            "not guaranteed; widen rho0 for the full guarantee"
        )
    return eps, theorem_holds, messages


__all__ = [
    "RHO0_FACTOR",
    "DesignReport",
    "design_from_metrics",
    "task_trajectory",
    "vehicle_verdict",
]
