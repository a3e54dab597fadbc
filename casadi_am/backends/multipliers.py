"""The multiplier half of the acceptance check, as a compiled CasADi Function.

A QP answer can be feasible and still wrong: the multipliers a backend returns with it say
whether it is the optimum. :func:`multiplier_function` measures how far ``(z, y)`` are from
certifying ``x``, in the QP's units (see :func:`~casadi_am.backends.base.multiplier_violation`
for the rule and why); one CasADi Function per problem shape, evaluated on preallocated
buffers (:class:`~casadi_am.fastfn.FastFunction`), so that the check costs one call in a
control period rather than a dozen NumPy operations.
"""

from __future__ import annotations

from functools import cache

import casadi as ca

from ..fastfn import FastFunction

FAR = 1e20
"""Stands in for an infinite distance to a bound, so that a multiplier on an absent bound
gives a large, finite product."""

INPUTS = ("H", "g", "A", "l", "u", "lb", "ub", "x", "z", "y")
"""The Function's inputs: the QP (``H`` n x n, ``g``, ``A`` m x n, rows ``l <= A x <= u``,
box ``lb <= x <= ub``), the point ``x`` and its multipliers ``z`` (n,) and ``y`` (m,)."""


def _complementarity(mult: ca.SX, lo: ca.SX, hi: ca.SX, v: ca.SX) -> ca.SX:
    """``sum_i mult_i * slack_i``, each multiplier with the slack of the side its sign
    claims: ``hi - v`` for ``mult_i > 0``, ``v - lo`` for ``mult_i < 0``."""
    up = ca.fmax(mult, 0) * ca.fmin(hi - v, FAR)
    down = ca.fmax(-mult, 0) * ca.fmin(v - lo, FAR)
    return ca.sum1(up) + ca.sum1(down)


def multiplier_function(n: int, m: int) -> ca.Function:
    """``multiplier_violation(H, g, A, l, u, lb, ub, x, z, y) -> (violation, total)``: the
    larger of the dual residual ``r = ||H x + g + A'y + z||_inf`` and the complementarity sums
    of the box and the rows less ``||x||_1 r``, for ``n`` variables and ``m`` rows; and the sum
    of every entry of ``x``, ``z`` and ``y``, finite only where they all are (``fmax`` drops
    a NaN, so ``violation`` alone cannot tell: the caller reads ``total``,
    :func:`~casadi_am.backends.base.multiplier_violation`)."""
    H, A = ca.SX.sym("H", n, n), ca.SX.sym("A", m, n)
    g, lb, ub, x, z = (ca.SX.sym(name, n) for name in ("g", "lb", "ub", "x", "z"))
    lo, hi, y = (ca.SX.sym(name, m) for name in ("l", "u", "y"))
    dual = ca.mmax(ca.fabs(H @ x + g + z + A.T @ y))
    complementarity = _complementarity(z, lb, ub, x) + _complementarity(y, lo, hi, A @ x)
    # The duality gap is x'r + complementarity (r the stationarity residual): what a dual
    # residual of ``dual`` can account for is at most ||x||_1 * dual, and the rest is a gap
    # no solver that met the tolerance could leave.
    violation = ca.fmax(dual, complementarity - ca.sum1(ca.fabs(x)) * dual)
    total = ca.sum1(x) + ca.sum1(z) + ca.sum1(y)  # not finite where any entry is not
    return ca.Function(
        "multiplier_violation",
        [H, g, A, lo, hi, lb, ub, x, z, y],
        [violation, total],
        list(INPUTS),
        ["violation", "total"],
    )


@cache
def compiled_multiplier_check(n: int, m: int) -> FastFunction:
    """:func:`multiplier_function` for this shape, on preallocated buffers (built once per
    shape and process)."""
    return FastFunction(multiplier_function(n, m))


__all__ = ["FAR", "INPUTS", "compiled_multiplier_check", "multiplier_function"]
