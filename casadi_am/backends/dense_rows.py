"""The row layout the dense native solvers take (PIQP, ProxQP): equality rows apart from
two-sided inequality rows, each solver object built for one layout and updated afterwards."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import QPProblem, Solution


@dataclass(frozen=True)
class DenseRows:
    """The rows of a :class:`QPProblem` split for a solver taking ``A x = b`` and
    ``l <= C x <= u`` apart.

    Attributes:
        equal: (m,) the rows with ``l == u``.
        A, b: the equality rows and their right-hand side (``(0, n)``, ``(0,)`` when none).
        C, l, u: the other rows and their bounds.
    """

    equal: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741 - the name the solvers use
    u: np.ndarray

    @property
    def layout(self) -> tuple[int, int]:
        """``(equality rows, inequality rows)``: what a solver object is built for."""
        return self.A.shape[0], self.C.shape[0]

    def duals(self, y_eq: np.ndarray, y_in: np.ndarray) -> np.ndarray:
        """The rows' multipliers in the problem's order from the two groups'."""
        y = np.empty(self.equal.size)
        y[self.equal] = y_eq
        y[~self.equal] = y_in
        return y

    def solution(
        self,
        x: np.ndarray,
        found: bool,
        status: object,
        iterations: int,
        z_box: np.ndarray,
        y_eq: np.ndarray,
        y_in: np.ndarray,
    ) -> Solution:
        """A dense native solver's result as a :class:`Solution`: the bound multipliers
        ``z_box`` and the rows' from the two groups (none for a problem without rows); no
        solver time (these solvers time themselves only when asked to)."""
        y = self.duals(np.asarray(y_eq), np.asarray(y_in)) if self.equal.size else None
        return Solution(
            np.array(x), bool(found), str(status), int(iterations), 0.0, None, np.array(z_box), y
        )


_NO_ROWS: dict[int, DenseRows] = {}


def split_rows(problem: QPProblem) -> DenseRows:
    """``problem``'s rows as :class:`DenseRows` (no rows: empty groups, shared per ``n``)."""
    n = problem.n
    if problem.A is None:
        if n not in _NO_ROWS:
            e = np.zeros(0, dtype=bool)
            _NO_ROWS[n] = DenseRows(
                e, np.zeros((0, n)), np.zeros(0), np.zeros((0, n)), *[np.zeros(0)] * 2
            )
        return _NO_ROWS[n]
    assert problem.l is not None and problem.u is not None
    equal = problem.l == problem.u
    A = problem.A
    return DenseRows(
        equal, A[equal], problem.u[equal], A[~equal], problem.l[~equal], problem.u[~equal]
    )


__all__ = ["DenseRows", "split_rows"]
