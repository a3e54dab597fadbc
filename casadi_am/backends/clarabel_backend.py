"""Clarabel, an interior-point conic solver, through its native API: the QP in conic form,
set up once per layout and updated (``DefaultSolver.update``) every call.

The conic form: ``A_c x + s = b_c`` with ``s`` in the zero cone for the equality rows
(``l == u``) and the fixed variables (``lb == ub``), and in the nonnegative cone for every
finite side of the other rows and bounds. A layout is which of those exist and where ``A_c``
has nonzeros; while it stays the same only the numbers change (presolve and the dropping of
structural zeros are off, as Clarabel's data updating requires). Through qpsolvers, which
builds the conic form with SciPy and a solver every call, an allocation QP took 690 us; set
up once and updated, 49 us (200 allocation QPs, measured side by side). Clarabel does not
warm start: the object keeps its set-up (the KKT system's symbolic factorisation), not an
iterate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from .base import Backend, Capabilities, QPProblem, Solution
from .settings import SolverSettings, solver_options


@dataclass(frozen=True)
class _Layout:
    """Which rows the conic form has (masks over the QP's rows and variables)."""

    eq: np.ndarray  # rows with l == u
    up: np.ndarray  # other rows with a finite u
    lo: np.ndarray  # other rows with a finite l
    fixed: np.ndarray  # variables with lb == ub
    ub: np.ndarray  # other variables with a finite ub
    lb: np.ndarray  # other variables with a finite lb

    @classmethod
    def of(cls, p: QPProblem) -> _Layout:
        fixed = p.lb == p.ub
        ub, lb = ~fixed & np.isfinite(p.ub), ~fixed & np.isfinite(p.lb)
        if p.A is None:
            e = np.zeros(0, dtype=bool)
            return cls(e, e, e, fixed, ub, lb)
        assert p.l is not None and p.u is not None
        eq = p.l == p.u
        return cls(eq, ~eq & np.isfinite(p.u), ~eq & np.isfinite(p.l), fixed, ub, lb)

    def key(self) -> bytes:
        return b"|".join(np.packbits(m).tobytes() + bytes([m.size % 256]) for m in self.masks)

    @property
    def masks(self) -> tuple[np.ndarray, ...]:
        return (self.eq, self.up, self.lo, self.fixed, self.ub, self.lb)

    def matrix(self, p: QPProblem) -> np.ndarray:
        """The conic form's ``A_c``, dense: zero-cone rows, then nonnegative-cone rows."""
        n = p.n
        A = p.A if p.A is not None else np.zeros((0, n))
        eye = np.eye(n)
        return np.vstack(
            [A[self.eq], eye[self.fixed], A[self.up], -A[self.lo], eye[self.ub], -eye[self.lb]]
        )

    def rhs(self, p: QPProblem) -> np.ndarray:
        l = p.l if p.l is not None else np.zeros(0)  # noqa: E741 - QPProblem's name
        u = p.u if p.u is not None else np.zeros(0)
        return np.concatenate(
            [u[self.eq], p.ub[self.fixed], u[self.up], -l[self.lo], p.ub[self.ub], -p.lb[self.lb]]
        )

    @property
    def zero_rows(self) -> int:
        return int(self.eq.sum() + self.fixed.sum())

    def duals(self, z: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray | None]:
        """``(z_bounds, y_rows)`` in the project's convention from Clarabel's ``z``
        (``P x + q + A_c' z = 0``)."""
        in_order = (self.eq, self.fixed, self.up, self.lo, self.ub, self.lb)  # as matrix()
        parts = np.split(z, np.cumsum([int(m.sum()) for m in in_order])[:-1])
        z_eq, z_fixed, z_up, z_lo, z_ub, z_lb = parts
        zb = np.zeros(n)
        zb[self.fixed] = z_fixed
        zb[self.ub] += z_ub
        zb[self.lb] -= z_lb
        if self.eq.size == 0:
            return zb, None
        y = np.zeros(self.eq.size)
        y[self.eq] = z_eq
        y[self.up] += z_up
        y[self.lo] -= z_lo
        return zb, y


class ClarabelBackend(Backend):
    """Persistent Clarabel (``clarabel``)."""

    name = "clarabel"
    capabilities = Capabilities(warm_start=False, duals=True, persistent=True)
    package = "clarabel"
    extra = ""

    def __init__(self, settings: SolverSettings | None = None) -> None:
        super().__init__(settings)
        self.reset()

    def reset(self) -> None:
        self._solver: Any = None
        self._key: tuple[int, bytes] | None = None
        self._index: tuple[np.ndarray, ...] = ()

    def _setup(self, p: QPProblem, layout: _Layout, Ac: np.ndarray, b: np.ndarray) -> None:
        import clarabel

        n = p.n
        # The sparsity kept fixed: H's upper triangle and the nonzeros of A_c at set-up
        # (column-major order: the order of the values of an update). A later A_c with a
        # nonzero elsewhere is a new layout (_solve); keeping every entry of A's rows instead
        # made the MPC's KKT system dense: 40 ms an iteration, every solve out of time.
        cols, rows = np.triu_indices(n)
        order = np.lexsort((cols, rows))
        p_rows, p_cols = cols[order], rows[order]
        start = layout.zero_rows
        a_cols, a_rows = np.nonzero(Ac.T)
        P = sp.csc_matrix((p.H[p_rows, p_cols], (p_rows, p_cols)), shape=(n, n))
        A = sp.csc_matrix((Ac[a_rows, a_cols], (a_rows, a_cols)), shape=Ac.shape)
        settings = clarabel.DefaultSettings()
        for key, value in solver_options("clarabel", self.settings).items():
            setattr(settings, key, value)
        settings.presolve_enable = False
        settings.input_sparse_dropzeros = False
        cones = [clarabel.ZeroConeT(layout.zero_rows), clarabel.NonnegativeConeT(b.size - start)]
        self._solver = clarabel.DefaultSolver(P, p.g, A, b, cones, settings)
        self._index = (p_rows, p_cols, a_rows, a_cols)
        self.setups += 1

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        import clarabel

        layout = _Layout.of(problem)
        Ac, b = layout.matrix(problem), layout.rhs(problem)
        key = (problem.n, layout.key())
        values = None
        if self._key == key:
            p_rows, p_cols, a_rows, a_cols = self._index
            values = Ac[a_rows, a_cols]
            if np.count_nonzero(values) != np.count_nonzero(Ac):  # a nonzero off the pattern
                values = None
        if values is None:
            self._setup(problem, layout, Ac, b)
            self._key = key
        else:
            self._solver.update(P=problem.H[p_rows, p_cols], q=problem.g, A=values, b=b)
        sol = self._solver.solve()
        found = sol.status == clarabel.SolverStatus.Solved
        z, y = layout.duals(np.asarray(sol.z, dtype=float), problem.n)
        return Solution(
            np.array(sol.x),
            bool(found),
            str(sol.status),
            int(sol.iterations),
            0.0,
            # Not Clarabel's solve_time: on an updated solver it grows from call to call
            # (measured: above the call's wall time on 2 824 of 3 000 allocation QPs).
            None,
            z,
            y,
        )
