"""Optimality residuals of a QP solution: qpbenchmark's primal and dual residuals, and a
duality gap written on the two-sided rows themselves.

For ``min 0.5 x'Hx + g'x  s.t.  lb <= x <= ub, l <= Ax <= u`` and multipliers ``z`` (bounds)
and ``y`` (rows), with the sign convention of :mod:`casadi_am.backends.base`:

- primal residual: the largest bound or row violation, ``max(0, lb - x, x - ub, ...)``;
- dual residual: ``||H x + g + A'y + z||_inf``;
- duality gap: ``|x'Hx + g'x + sum(ub z+ + lb z-) + sum(u y+ + l y-)|``: one multiplier per
  bound or row, its sign the side it holds. qpbenchmark splits a two-sided row into two
  one-sided inequalities with a multiplier each, and its gap is the looser on such rows:
  success rates here are not qpbenchmark's where a set has two-sided rows (the MPC's).

A backend that gives no multipliers gets the least-squares estimate consistent with the
active set, so its residuals are still comparable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import QPProblem, Solution


@dataclass(frozen=True)
class Residuals:
    """KKT residuals of a solution (dimensionless, as the QP data)."""

    primal: float
    dual: float
    gap: float

    def within(self, tol: float) -> bool:
        """Whether all three are at most ``tol``."""
        return self.primal <= tol and self.dual <= tol and self.gap <= tol


def _support(lo: np.ndarray, hi: np.ndarray, mult: np.ndarray) -> float:
    pos, neg = np.maximum(mult, 0.0), np.minimum(mult, 0.0)
    # An infinite bound with a zero multiplier contributes nothing.
    return float(
        np.sum(np.where(pos > 0, hi * pos, 0.0)) + np.sum(np.where(neg < 0, lo * neg, 0.0))
    )


def estimate_bound_duals(problem: QPProblem, x: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """Bound multipliers of a box QP from the gradient at ``x`` (``z = -(Hx + g)`` where a
    bound is active with the right sign, zero elsewhere)."""
    grad = problem.H @ x + problem.g
    z = -grad
    scale = np.maximum(1.0, np.abs(x))
    at_up = (problem.ub - x) <= tol * scale
    at_lo = (x - problem.lb) <= tol * scale
    return np.where(at_up & (z > 0), z, np.where(at_lo & (z < 0), z, 0.0))


def residuals(problem: QPProblem, sol: Solution) -> Residuals:
    """The KKT residuals of ``sol`` for ``problem`` (inf when ``sol.x`` is not finite)."""
    x = sol.x
    if x is None or not np.all(np.isfinite(x)):
        return Residuals(np.inf, np.inf, np.inf)
    viol = [np.maximum(problem.lb - x, 0.0), np.maximum(x - problem.ub, 0.0)]
    z = sol.z if sol.z is not None and np.all(np.isfinite(sol.z)) else None
    if z is None:
        z = estimate_bound_duals(problem, x) if problem.m == 0 else np.zeros(problem.n)
    stationarity = problem.H @ x + problem.g + z
    gap = float(x @ problem.H @ x + problem.g @ x) + _support(problem.lb, problem.ub, z)
    if problem.m:
        assert problem.A is not None and problem.l is not None and problem.u is not None
        ax = problem.A @ x
        viol += [np.maximum(problem.l - ax, 0.0), np.maximum(ax - problem.u, 0.0)]
        y = sol.y if sol.y is not None else np.zeros(problem.m)
        stationarity = stationarity + problem.A.T @ y
        gap += _support(problem.l, problem.u, y)
    primal = float(max(np.max(v) if v.size else 0.0 for v in viol))
    return Residuals(primal, float(np.max(np.abs(stationarity))), abs(gap))


def projected_gradient_residual(problem: QPProblem, x: np.ndarray) -> float:
    """``||x - clip(x - (Hx + g), lb, ub)||_inf``: a dual-free optimality measure of a box QP."""
    grad = problem.H @ x + problem.g
    return float(np.max(np.abs(x - np.clip(x - grad, problem.lb, problem.ub))))


__all__ = ["Residuals", "estimate_bound_duals", "projected_gradient_residual", "residuals"]
