"""The allocation step's symbolic pieces: solve, check, fall back, finish.

One composition for every compiled form of the step: :func:`checked_solve_expr` (CasADi's
``conic``, the acceptance check of :meth:`Backend.solve <casadi_am.backends.Backend.solve>`
and the documented fallback ``clip(-H^{-1} g, lb, ub)``), :func:`finish_function` (the clip,
the offset and the reference update), and :func:`allocation_step_function`, the whole period
as one Function, which the compiled Python allocator and the compiled loop run and whose
solve-check-fallback the generated C steps' models share.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from ..backends.base import ROUNDOFF, QPProblem
from ..backends.casadi_conic import conic_solver
from ..fastfn import FastFunction
from ..model._trig import Expr
from .update import UPDATE_INPUTS, UPDATE_OUTPUTS


def fallback_expr(H: Expr, g: Expr, lb: Expr, ub: Expr) -> Expr:
    """The documented fallback, symbolic: ``clip(-H^{-1} g, lb, ub)``; the one definition
    behind :func:`fallback_command` and the generated C step's ``<name>_fallback``."""
    return ca.fmin(ca.fmax(ca.solve(H, -g), lb), ub)


def finite_expr(x: Expr) -> Expr:
    """Elementwise 1 where ``x`` is finite. (``|x| < inf`` is false for NaN and infinity;
    CasADi simplifies ``x != x`` to 0, so that test would never fire.)"""
    return ca.fabs(x) < np.inf


def violation_expr(
    x: Expr, lb: Expr, ub: Expr, rows: tuple[Expr, Expr, Expr] | None = None
) -> Expr:
    """:func:`~casadi_am.backends.primal_violation`, symbolic: the largest violation of a
    bound (or a row ``l <= A x <= u`` of ``rows = (A, l, u)``) at ``x``, 0 when feasible,
    NaN when ``x`` is not finite."""
    viol = ca.fmax(0, ca.fmax(ca.mmax(lb - x), ca.mmax(x - ub)))
    if rows is not None:
        A, l, u = rows  # noqa: E741 - the rows' bounds, as QPProblem names them
        ax = ca.mtimes(A, x)
        viol = ca.fmax(viol, ca.fmax(ca.mmax(l - ax), ca.mmax(ax - u)))
    return ca.if_else(ca.mmin(finite_expr(ca.vec(x))), viol, np.nan)


def checked_expr(
    x: Expr,
    fallback: Expr,
    lb: Expr,
    ub: Expr,
    tolerance: float,
    rows: tuple[Expr, Expr, Expr] | None,
    size: Expr,
) -> tuple[Expr, Expr]:
    """The acceptance check of :meth:`Backend.solve <casadi_am.backends.Backend.solve>`,
    symbolic: ``(x_used, failed)``, ``failed`` where :func:`violation_expr` is above
    :func:`~casadi_am.backends.base.acceptance` (``tolerance`` and the round-off on data of
    ``size``, the gradient's largest entry) or NaN; ``x_used`` is
    ``x``, or ``fallback`` where it failed. The one definition for the generated C steps,
    the compiled loop and the allocator's compiled step."""
    accept = tolerance + ROUNDOFF * ca.fmax(1.0, size)
    ok = violation_expr(x, lb, ub, rows) <= accept  # NaN: false
    failed = ca.logic_not(ok)
    return ca.if_else(failed, fallback, x), failed


def checked_solve_expr(
    H: Expr,
    g: Expr,
    lb: Expr,
    ub: Expr,
    solver: str,
    tolerance: float,
    rows: tuple[Expr, Expr, Expr] | None = None,
    fallback: ca.Function | None = None,
    size: Expr | None = None,
) -> tuple[Expr, Expr, Expr]:
    """Solve, check, fall back, symbolically: ``(x, x_used, failed)``, ``x`` CasADi's
    ``conic`` for ``solver`` at ``tolerance`` on the QP (``rows``: ``(A, l, u)``), ``x_used``
    and ``failed`` its :func:`checked_expr` against ``fallback`` (by default
    :func:`fallback_function`), with the round-off on data of ``size`` (``max |g|`` by
    default; the generated MPC step's least-distance form passes its own). The one
    composition of the allocator's compiled step, the compiled loop (through it) and the
    generated C steps' models."""
    n = int(H.size1())
    problem: dict[str, Any] = {"h": H, "g": g, "lbx": lb, "ubx": ub}
    m = 0
    if rows is not None:
        A, lo, hi = rows
        problem |= {"a": A, "lba": lo, "uba": hi}
        m = int(A.size1())
    x = conic_solver(solver, n, m, tolerance=tolerance)(**problem)["x"]
    fb = (fallback or fallback_function(n))(H, g, lb, ub)
    size = ca.mmax(ca.fabs(g)) if size is None else size
    x_used, failed = checked_expr(x, fb, lb, ub, tolerance, rows, size)
    return x, x_used, failed


SX_FALLBACK_MAX = 12
"""Largest QP (variables) whose fallback is built as SX, straight-line code; above it (the
MPC's 6N variables) MX, whose linear solve factorises at run time: the SX inverse of the
MPC's 120 x 120 Hessian took 2 s to build, on the first fallback of a run."""


def fallback_function(n: int, name: str = "fallback") -> ca.Function:
    """``name(H[n x n], g, lb, ub) -> x``: :func:`fallback_expr` as a CasADi Function (SX up
    to :data:`SX_FALLBACK_MAX` variables, MX above)."""
    sym: Any = ca.SX if n <= SX_FALLBACK_MAX else ca.MX
    H, g = sym.sym("H", n, n), sym.sym("g", n)
    lb, ub = sym.sym("lb", n), sym.sym("ub", n)
    args: list[Any] = [H, g, lb, ub]
    return ca.Function(name, args, [fallback_expr(H, g, lb, ub)], ["H", "g", "lb", "ub"], ["x"])


@cache
def _fallback(n: int) -> FastFunction:
    return FastFunction(fallback_function(n))


def fallback_command(qp: QPProblem) -> np.ndarray:
    """The documented fallback: the box projection of the unconstrained minimiser,
    ``clip(-H^{-1} g, lb, ub)`` (``H`` is positive definite). Rows of ``A`` are ignored."""
    return _fallback(qp.n)(qp.H, qp.g, qp.lb, qp.ub)[0]


def finish_function(update: ca.Function) -> ca.Function:
    """``allocation_finish(x, lb, ub, offset, s, p_B, R_B, omega)``: the command
    ``sdot = clip(x, lb, ub) + offset`` [m/s] and ``update`` (``reference_update``) for it,
    with the clamp flag (``p_E_D_d`` differs from ``p_E_D_unclipped`` by more than 1e-12 m)
    and the solution's acceptance measure (``violation``, :func:`violation_expr` of ``x``):
    the whole step after the solve as one Function call."""
    x, lb, ub, offset = (ca.SX.sym(n, 6) for n in ("x", "lb", "ub", "offset"))
    s, p_B, R_B, omega = (
        ca.SX.sym("s", 6),
        ca.SX.sym("p_B", 3),
        ca.SX.sym("R_B", 3, 3),
        ca.SX.sym("omega", 3),
    )
    sdot = ca.fmin(ca.fmax(x, lb), ub) + offset
    outs = update(s, sdot, p_B, R_B, omega)
    unclipped, arm_ref = (
        outs[UPDATE_OUTPUTS.index("p_E_D_unclipped")],
        outs[UPDATE_OUTPUTS.index("p_E_D_d")],
    )
    clamped = ca.mmax(ca.fabs(arm_ref - unclipped)) > CLAMP_TOLERANCE
    return ca.Function(
        "allocation_finish",
        [x, lb, ub, offset, s, p_B, R_B, omega],
        [sdot, *outs, clamped, violation_expr(x, lb, ub)],
        ["x", "lb", "ub", "offset", *UPDATE_INPUTS[:1], "p_B", "R_B", "omega"],
        ["sdot", *UPDATE_OUTPUTS, "clamped", "violation"],
    )


def allocation_step_function(
    qp: ca.Function, finish: ca.Function, solver: str, tolerance: float
) -> ca.Function:
    """``allocation_step(R_B, omega, q, s, sdot_prev, pdot_Ed, p_B)``: a whole allocation
    period as one Function, the solve included: ``qp`` (``allocation_qp``), CasADi's
    ``conic`` for ``solver`` (one of the generated solvers), the acceptance check and
    fallback (:func:`checked_expr`) and ``finish`` (``allocation_finish``). Outputs:
    ``finish``'s, then ``x`` (the solver's answer), ``failed`` and ``resolved`` (the
    velocity box's codes)."""
    args = [ca.MX.sym(name, qp.sparsity_in(i)) for i, name in enumerate(qp.name_in())]
    p_B = ca.MX.sym("p_B", 3)
    H, g, lb, ub, code, offset = qp(*args)
    x, x_used, failed = checked_solve_expr(H, g, lb, ub, solver, tolerance)
    R_B, omega, s = (args[qp.index_in(n)] for n in ("R_B", "omega", "s"))
    outs = finish(x_used, lb, ub, offset, s, p_B, R_B, omega)
    return ca.Function(
        "allocation_step",
        [*args, p_B],
        [*outs, x, failed, code],
        [*qp.name_in(), "p_B"],
        [*finish.name_out(), "x", "failed", "resolved"],
    )


CLAMP_TOLERANCE = 1e-12
"""How far [m] the clipped arm reference may be from the unclipped one and not count as a
clamp (rounding)."""


__all__ = [
    "CLAMP_TOLERANCE",
    "SX_FALLBACK_MAX",
    "allocation_step_function",
    "checked_expr",
    "checked_solve_expr",
    "fallback_command",
    "fallback_expr",
    "fallback_function",
    "finish_function",
    "finite_expr",
    "violation_expr",
]
