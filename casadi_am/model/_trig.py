"""The equation ``A cos x + B sin x = K`` that both the Delta arm and the four-bar reduce to."""

from __future__ import annotations

from typing import Any

import casadi as ca

Expr = Any
"""A CasADi expression (SX, MX, DM) or a number: what symbolic helpers accept."""


def solve_cos_sin(A: Expr, B: Expr, K: Expr, branch: int) -> tuple[Expr, Expr]:
    """Solve ``A cos x + B sin x = K`` for ``x`` symbolically.

    Writing ``A cos x + B sin x = R cos(x - theta)`` with ``R = hypot(A, B)`` and
    ``theta = atan2(B, A)`` gives ``x = theta + branch * acos(K / R)``.

    Args:
        A, B, K: scalar expressions.
        branch: +1 or -1, which of the two solutions.

    Returns:
        ``(x, ratio)`` where ``ratio = K / R``; the equation has a real solution only when
        ``|ratio| <= 1``. ``x`` is computed with the ratio clipped to [-1, 1], so it is always
        finite: callers check ``ratio`` to decide whether the solution is real.
    """
    R = ca.sqrt(A**2 + B**2)
    ratio = K / ca.fmax(R, 1e-12)
    x = ca.atan2(B, A) + branch * ca.acos(ca.fmin(ca.fmax(ratio, -1.0), 1.0))
    return x, ratio
