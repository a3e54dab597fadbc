"""The interface every QP backend implements: problem data in, a :class:`Solution` out.

Problems are ``min 0.5 x'Hx + g'x  s.t.  lb <= x <= ub,  l <= A x <= u`` (the allocation QP
has no ``A``; the MPC's does). Dual sign convention, shared by OSQP, DAQP and CasADi's
plugins: at the optimum ``H x + g + A'y + z = 0``, with ``z_i > 0`` where ``x_i`` is at its
upper bound and ``z_i < 0`` at its lower bound (likewise ``y`` for the rows of ``A``).
"""

from __future__ import annotations

import ctypes
import importlib.util
import io
import math
import os
import sys
import time
from abc import ABC, abstractmethod
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stdout
from dataclasses import dataclass, field
from functools import cache
from typing import Any, ClassVar

import numpy as np

from ..exceptions import BackendNotInstalledError
from .multipliers import compiled_multiplier_check
from .settings import SolverSettings, solver_options


@dataclass(frozen=True)
class Capabilities:
    """What a backend can do.

    Attributes:
        warm_start: it uses a primal (and dual) initial guess.
        duals: it returns the multipliers ``z`` and ``y``.
        codegen: CasADi can generate C code for it.
        persistent: it is set up once and updated each call (no rebuild per solve).
        warm_start_boxes: with ``warm_start``, whether it uses the guess on a QP without
            rows, bounds only (DAQP drops it there, by choice: see its backend).
    """

    warm_start: bool = False
    duals: bool = False
    codegen: bool = False
    persistent: bool = False
    warm_start_boxes: bool = True


@dataclass
class QPProblem:
    """QP data as arrays.

    Attributes:
        H: (n, n) symmetric positive (semi)definite Hessian.
        g: (n,) linear term.
        lb, ub: (n,) bounds on ``x`` (``+-inf`` where absent).
        A: (m, n) constraint matrix, or ``None``.
        l, u: (m,) bounds on ``A x``, or ``None``.
    """

    H: np.ndarray
    g: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    A: np.ndarray | None = None
    l: np.ndarray | None = None  # noqa: E741 - the name OSQP and qpbenchmark use
    u: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.g.shape[0])

    @property
    def m(self) -> int:
        """Number of rows of ``A`` (0 for a box QP)."""
        return 0 if self.A is None else int(self.A.shape[0])


@dataclass
class Solution:
    """What a backend returns.

    Attributes:
        x: (n,) primal solution (NaN-free only when ``found``).
        found: whether the backend reports an optimal solution with finite values.
        status: the backend's own status text.
        iterations: iteration count, when the backend reports one.
        solve_time: wall time of the backend call, including its Python wrapper [s].
        solver_time: the solver's own time, when it reports one [s].
        z: (n,) bound multipliers, when available.
        y: (m,) constraint multipliers, when available.
        deadline_missed: the call took at least :attr:`SolverSettings.deadline` (a timing:
            always false without a deadline).
    """

    x: np.ndarray
    found: bool
    status: str
    iterations: int | None = None
    solve_time: float = 0.0
    solver_time: float | None = None
    z: np.ndarray | None = None
    y: np.ndarray | None = None
    extras: dict[str, object] = field(default_factory=dict)
    deadline_missed: bool = False


ROUNDOFF = 1e-12
"""The acceptance rule's allowance for round-off, per unit of the QP's gradient
``max(1, ||g||_inf)``: a double solve that rebuilds ``x`` from ``g`` (DAQP's least-distance
form, CasADi's bundled DAQP) meets an active bound to about ``4e-14 ||g||``, 5e-8 where a
corrupted input puts 1.4e6 into ``g`` (the generated steps' "huge" flight inputs). On data
of size 1 it adds 1e-12 to the tolerance asked."""


def acceptance(tolerance: float, g: np.ndarray) -> float:
    """How far outside its bounds (and off its multipliers' certificate) an answer to a QP of
    gradient ``g`` may be and still be accepted: the ``tolerance`` asked, plus
    :data:`ROUNDOFF` ``max(1, ||g||_inf)``. The one rule of every backend, the allocator's
    step and the generated C steps."""
    return tolerance + ROUNDOFF * max(1.0, float(np.max(np.abs(g), initial=0.0)))


@contextmanager
def c_stdout_silenced() -> Iterator[None]:
    """Silence a solver's stdout for the duration of a solve, where no option of the solver
    does it.

    OSQP 1.x (native, and the copy CasADi bundles) prints "Polishing not needed - no active
    set detected" on every such solve even with ``verbose`` off (osqp/osqp issue 785, open);
    qpOASES prints its licence banner in the constructor of its solver object, before any
    option reaches it. CasADi's plugins print through Python's ``sys.stdout``, native
    libraries to file descriptor 1: both are pointed at /dev/null. Costs a few microseconds,
    so only the backends that need it use it.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
    try:
        with redirect_stdout(io.StringIO()):
            yield
    finally:
        # C's stdout is block-buffered when it is not a terminal: flush what the solver
        # wrote into the buffer while fd 1 was /dev/null, or it reaches the real stdout later.
        _libc_fflush()
        os.dup2(saved, 1)
        os.close(saved)


@cache
def _libc() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(None)
    except OSError:  # no C library to load (not on Linux or macOS): nothing to flush
        return None


def _libc_fflush() -> None:
    libc = _libc()
    if libc is not None:
        libc.fflush(None)


def primal_violation(problem: QPProblem, x: np.ndarray) -> float:
    """Largest violation of a bound or a row of ``problem`` at ``x``: 0 when feasible, NaN
    when ``x`` is not finite (or so large that ``x'x`` overflows, past 1e154)."""
    # Checked first, so that no inf - inf (x infinite at an infinite bound) is ever formed;
    # one product is the cheapest test on the controller's small vectors.
    if not math.isfinite(x @ x):
        return float("nan")
    # Python's max over the two lists: 3 times cheaper than NumPy's on 6-vectors, and x is
    # finite here, so no NaN can reach it (an infinite bound gives -inf, never chosen).
    viol = max(0.0, *(problem.lb - x).tolist(), *(x - problem.ub).tolist())
    if problem.A is not None:
        assert problem.l is not None and problem.u is not None
        ax = problem.A @ x
        viol = max(viol, float((problem.l - ax).max()), float((ax - problem.u).max()))
    return float(viol)


def reject_infeasible(sol: Solution, violation: float, accept: float) -> None:
    """The acceptance rule: mark ``sol`` not found, saying why, where ``violation`` (NaN for
    a non-finite solution, :func:`primal_violation`) is above ``accept``
    (:func:`acceptance`)."""
    _reject(sol, violation, accept, "non-finite solution", "infeasible point, violation")


def _reject(sol: Solution, violation: float, accept: float, nan: str, over: str) -> None:
    """Mark ``sol`` not found where ``violation`` is NaN (status ``nan``) or above ``accept``
    (status ``over`` and the value), the solver's own status kept in parentheses."""
    if not violation <= accept:
        sol.found = False
        why = nan if math.isnan(violation) else f"{over} {violation:.2e}"
        sol.status = f"{why} ({sol.status})"


def multiplier_violation(
    problem: QPProblem, x: np.ndarray, z: np.ndarray, y: np.ndarray | None
) -> float:
    """How far the multipliers ``z`` (n,) and ``y`` (m,) are from certifying ``x`` optimal,
    in the QP's units: the larger of the dual residual ``r = ||H x + g + A'y + z||_inf`` and
    the complementarity, the sum of each multiplier times the slack of the side its sign claims
    (``z_i (ub_i - x_i)`` for ``z_i > 0``, ``-z_i (x_i - lb_i)`` for ``z_i < 0``, the same
    for the rows; a multiplier on an absent bound counts as a slack of 1e20), less
    ``||x||_1 r``. The duality gap of :mod:`casadi_am.backends.kkt` is ``x'(stationarity) +
    complementarity``, so that difference is the smallest gap the answer can have: a solver
    that met a tolerance on its dual residual and its gap is within it (PIQP at 1e-10 left a
    complementarity of 1.1e-10 with a gap of 4e-11 and a dual residual of 3e-11, a right
    answer). 0 for an exact KKT pair; NaN where a multiplier is not finite, or ``y`` is
    missing on a QP with rows.

    A point can be feasible and still wrong: HiGHS 1.x has reported "optimal" at points
    0.13-0.18 from the optimum, with multipliers of the wrong sign on the bounds or of the
    right sign on rows far from active (89 of them, each product below 5e-5, their sum
    1.1e-3): this is what tells such answers apart from a right one, for every backend that
    returns multipliers. The sum, not the largest term, because the error is the sum.
    Evaluated by one compiled CasADi Function per shape
    (:func:`~casadi_am.backends.multipliers.compiled_multiplier_check`)."""
    n, m = problem.n, problem.m
    if m and y is None:
        return float("nan")
    empty = np.zeros(0)
    rows = (problem.A, problem.l, problem.u, y) if m else (np.zeros((0, n)), empty, empty, empty)
    A, lo, hi, y_rows = rows
    fn = compiled_multiplier_check(n, m)
    value, total = fn(problem.H, problem.g, A, lo, hi, problem.lb, problem.ub, x, z, y_rows)
    worst = float(value[0]) + 0.0 * float(total[0])  # NaN where an entry is not finite
    return worst if math.isfinite(worst) else float("nan")


def reject_wrong_multipliers(sol: Solution, problem: QPProblem, accept: float) -> None:
    """The acceptance rule's second half, for a solution that carries multipliers: mark
    ``sol`` not found, saying why, where :func:`multiplier_violation` is above ``accept``
    (:func:`acceptance`). A solution without ``z`` is left as it is (the backend
    gives none: its answer is checked on its primal point only)."""
    if sol.z is None:
        return
    viol = multiplier_violation(problem, sol.x, sol.z, sol.y)
    _reject(sol, viol, accept, "multipliers not finite", "not optimal, multipliers off by")


class Backend(ABC):
    """A QP solver behind the common interface.

    Subclasses set :attr:`name`, :attr:`capabilities`, :attr:`package` and :attr:`extra`,
    and implement :meth:`_solve`; :meth:`available`, :meth:`not_installed` and
    :meth:`solver_options` are the hooks a backend overrides where the defaults do not fit.
    A new backend is then one file and one :func:`~casadi_am.backends.register` call.
    Construct once and call :meth:`solve` every period: a persistent backend keeps its
    factorisation and iterates between calls.
    """

    name: ClassVar[str]
    capabilities: ClassVar[Capabilities]
    package: ClassVar[str] = ""
    """Import name of the Python package the backend needs."""
    extra: ClassVar[str] = "solvers"
    """The pip extra that installs it."""
    silence_c_stdout: ClassVar[bool] = False
    """Whether the solver's C library prints regardless of ``verbose`` (see
    :func:`c_stdout_silenced`)."""

    def __init__(self, settings: SolverSettings | None = None) -> None:
        self.settings = settings or SolverSettings()
        self.setups = 0
        """How many times a persistent backend set its solver up (once per problem layout,
        and again after :meth:`reset`); 0 for the others, which set up on every call."""

    @classmethod
    def available(cls) -> bool:
        """Whether the solver can run here (by default: :attr:`package` imports)."""
        return importlib.util.find_spec(cls.package) is not None

    @classmethod
    def solver_options(cls, settings: SolverSettings) -> dict[str, Any]:
        """The solver's own options realising ``settings``; the built-in backends' mapping
        lives in :func:`casadi_am.backends.settings.solver_options` (one table for all), a
        new backend overrides this."""
        return solver_options(cls.name, settings)

    @classmethod
    def not_installed(cls) -> BackendNotInstalledError:
        """The error that says what to install when :meth:`available` is false."""
        return BackendNotInstalledError(cls.name, cls.package, cls.extra)

    @abstractmethod
    def _solve(
        self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None
    ) -> Solution: ...

    def solve(
        self,
        problem: QPProblem,
        x0: np.ndarray | None = None,
        y0: np.ndarray | None = None,
        check: bool = True,
    ) -> Solution:
        """Solve ``problem``, warm started from ``x0`` (and duals ``y0 = [z; y]``) if supported.

        Never raises for a solver failure: the returned :class:`Solution` says so in
        ``found`` and ``status``. Non-finite results, and results that violate a bound or a
        row by more than the tolerance asked (:func:`primal_violation`, :func:`acceptance`),
        are reported as not found, whatever the solver said:
        CasADi 3.8's qrqp, for one, can report convergence at an infeasible point. Where the
        backend returns multipliers they are checked too, against the same tolerance
        (:func:`multiplier_violation`: the dual residual, and no multiplier on a side that is
        not active): HiGHS has reported "optimal" at feasible points far from the optimum.
        ``check=False`` leaves both checks to the caller, who applies the same rule
        (:func:`reject_infeasible`, :func:`reject_wrong_multipliers`): the allocator's
        step computes the violation in its compiled update.
        """
        t0 = time.perf_counter()
        if self.silence_c_stdout and not self.settings.verbose:
            with c_stdout_silenced():
                sol = self._solve(problem, x0, y0)
        else:
            sol = self._solve(problem, x0, y0)
        sol.solve_time = time.perf_counter() - t0
        sol.deadline_missed = self.settings.missed(sol.solve_time)
        if check:
            self._judge(problem, sol)
            if not sol.found:
                sol = self.retry(problem, sol)
        return sol

    def _judge(self, problem: QPProblem, sol: Solution) -> None:
        """The acceptance rule on ``sol``: not found where it is infeasible or its
        multipliers do not certify it (:func:`reject_infeasible`,
        :func:`reject_wrong_multipliers`)."""
        if sol.found:
            accept = acceptance(self.settings.tolerance, problem.g)
            reject_infeasible(sol, primal_violation(problem, sol.x), accept)
            if sol.found:
                reject_wrong_multipliers(sol, problem, accept)

    def _second_attempt(self, problem: QPProblem) -> Solution | None:
        """Another way to solve ``problem`` once the acceptance rule (or the solver) has
        failed this backend's answer: ``None`` (the default) where there is none. A backend
        overrides it where a known failure has a known, dearer cure (PIQP: its fixed
        variables substituted out)."""
        return None

    def retry(self, problem: QPProblem, failed: Solution, check: bool = True) -> Solution:
        """After ``failed`` (an answer to ``problem`` the rule or the solver refused): the
        backend's second attempt (:meth:`_second_attempt`), judged by the same rule unless
        ``check=False`` (a caller that applies it itself, as :meth:`solve` documents).
        Returns the second answer where it is accepted, its status naming the first
        failure, and its time the two attempts'; otherwise ``failed``, its status naming
        the second failure too."""
        t0 = time.perf_counter()
        second = self._second_attempt(problem)
        if second is None:
            return failed
        if check:
            self._judge(problem, second)
        second.solve_time = failed.solve_time + time.perf_counter() - t0
        second.deadline_missed = self.settings.missed(second.solve_time)
        if second.found:
            second.status = f"{second.status} (second attempt, after: {failed.status})"
            return second
        failed.status = f"{failed.status}; second attempt: {second.status}"
        return failed

    def reset(self) -> None:  # noqa: B027 - optional hook, nothing to forget by default
        """Forget any warm-start state (a new task)."""


def guarded_solve(
    backend: Backend,
    problem: QPProblem,
    period: int,
    failed: Solution | None = None,
    **kwargs: Any,
) -> Solution:
    """``backend.solve(problem, **kwargs)`` for a control loop, or with ``failed`` (an answer
    refused) ``backend.retry(problem, failed, **kwargs)``: a backend that raises (a bug in a
    user's backend, a solver library's internal error) fails the solve, not the loop. The
    caller takes its documented fallback; the solution's status names the backend, the
    ``period`` and the error."""
    try:
        if failed is None:
            return backend.solve(problem, **kwargs)
        return backend.retry(problem, failed, **kwargs)
    except Exception as err:  # noqa: BLE001 - any error of the solve is a failed solve
        status = f"backend {backend.name!r} raised {type(err).__name__} in period {period}: {err}"
        return Solution(np.full(problem.n, np.nan), False, status)


__all__ = [
    "ROUNDOFF",
    "Backend",
    "Capabilities",
    "QPProblem",
    "Solution",
    "acceptance",
    "guarded_solve",
    "multiplier_violation",
    "primal_violation",
    "reject_infeasible",
    "reject_wrong_multipliers",
]
