"""``casadi-am bench-step``: time of one allocation step (build, solve, apply) per backend,
beside the same step with the solve done by qpsolvers' ``solve_qp``.

Every backend runs the same cases in the same order, interleaved case by case so that
machine noise falls on all of them alike; each case is timed ``repeats`` times and the
minimum kept (the usual way to remove scheduling noise from microsecond timings). The
minimum is a best case: the repeats solve the same QP again, warm started from its own
answer and with the caches warm, where a control period solves each QP once. So the first
call of each case (warm started from the previous case, as in a loop) is reported beside it
(``first_call_median_us``). A step is
:meth:`~casadi_am.allocation.ReferenceAllocator.step`: the QP data, the backend's solve with
the acceptance check and fallback, and the reference update (the case's reference state is
set before the clock starts). The ``compiled:<backend>`` rows are a compiled allocator with
that ``casadi-<solver>`` backend, whose whole step is one compiled call (the solver
included). The ``qpsolvers:<solver>``
rows run the same step with only the solve call swapped: the allocator's backend is
:class:`SolveQp`, ``qpsolvers.solve_qp(H, g, lb=lb, ub=ub, solver=<solver>, **options)``
(for DAQP, OSQP, Clarabel, ProxQP and PIQP the options the project's backend passes,
:data:`SAME_OPTIONS`; the others at their defaults; ``H`` in CSC form for qpsolvers'
sparse-only solvers), with the same acceptance check, fallback and update: the cost of the
project's adapter against qpsolvers' call is the difference. Reported: median and p99 over the cases
[us], and the largest distance of the command to a high-accuracy reference
(:func:`~casadi_am.bench.problems.reference_backend`: quadprog, an exact dual active-set
method, at tolerance 1e-12; DAQP when only the core is installed).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..allocation.allocator import ReferenceAllocator, compiled_solver
from ..backends.base import Backend, Capabilities, QPProblem, Solution
from ..backends.registry import available_backends, make_backend
from ..backends.settings import SolverSettings, solver_options
from .cases import AllocationCase, allocation_cases
from .problems import reference_backend

QPSOLVERS_PREFIX = "qpsolvers:"
"""Prefix of the rows that solve with ``qpsolvers.solve_qp``."""
COMPILED_PREFIX = "compiled:"
"""Prefix of the rows of a compiled allocator whose whole step is one compiled call
(``casadi-<solver>`` backends of a generated solver, see
:func:`~casadi_am.allocation.allocator.compiled_solver`)."""
SAME_OPTIONS: dict[str, dict[str, Any]] = {
    name: solver_options(name, SolverSettings())
    for name in ("daqp", "osqp", "clarabel", "proxqp", "piqp")
}
"""The options the qpsolvers rows pass for these solvers: the project's own mapping of its
default tolerance (1e-10, absolute) and time limit, so that both rows ask the solver for the
same thing and differ only in the call path (other solvers run at their defaults). ProxQP's
infeasibility thresholds are the one difference: qpsolvers cannot pass them, and the
project's backend sets them (:mod:`casadi_am.backends.proxqp_backend`)."""


def _set_state(al: ReferenceAllocator, case: AllocationCase) -> None:
    """The case's reference state and previous command (before the clock starts)."""
    al.s_d = case.s
    al.sdot_prev = case.sdot_prev


def _run_case(al: ReferenceAllocator, case: AllocationCase) -> tuple[np.ndarray, bool]:
    st = al.step(case.R_B, case.omega, case.q, case.pdot_Ed)
    return st.sdot, st.fallback


class SolveQp(Backend):
    """``qpsolvers.solve_qp(H, g, lb=lb, ub=ub, solver=..., **options)`` as a backend, so
    that a ``qpsolvers:<solver>`` row runs the allocator's own step (the same QP data, the
    same acceptance check and fallback, the same update) with only the solve call swapped.
    It returns no multipliers (``solve_qp`` gives none), so its answers are checked on the
    primal point alone."""

    name = "qpsolvers.solve_qp"
    capabilities = Capabilities()
    package = "qpsolvers"

    def __init__(self, solver: str) -> None:
        super().__init__()
        self.solver = solver

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        import qpsolvers

        H: Any = problem.H
        if self.solver not in qpsolvers.dense_solvers:  # as qpsolvers asks of sparse-only ones
            H = sp.csc_matrix(H)
        options = SAME_OPTIONS.get(self.solver, {})
        x = qpsolvers.solve_qp(
            H, problem.g, lb=problem.lb, ub=problem.ub, solver=self.solver, **options
        )
        if x is None:
            return Solution(np.full(problem.n, np.nan), False, "solve_qp returned None")
        return Solution(np.asarray(x, dtype=float), True, "solve_qp")


class QuietSolveQp(SolveQp):
    """:class:`SolveQp` with the C library's stdout silenced by :meth:`Backend.solve`, as
    the project's backend of the same solver has it (HiGHS prints whatever its options say)."""

    silence_c_stdout = True


def daqp_call(problems: Sequence[QPProblem], repeats: int = 5) -> dict[str, dict[str, float]]:
    """The project's DAQP call against ``daqp.solve`` on the same arrays, interleaved per
    problem (minimum of ``repeats``): the bare call (the box QP's bounds and zero sense flags
    given as DAQP takes them), the backend as the allocator's step calls it
    (``check=False``: its acceptance check is in the compiled update), and the backend with
    the Python acceptance check (a standalone call). Median [us] and the median paired
    difference to the bare call [us]."""
    import daqp

    backend = make_backend("daqp")
    kwargs = solver_options("daqp", SolverSettings())
    rows: dict[str, list[float]] = {"daqp.solve": [], "backend": [], "backend, checked": []}
    for qp in problems:
        A, sense = np.zeros((0, qp.n)), np.zeros(qp.n, dtype=np.intc)
        H = np.ascontiguousarray(qp.H)
        calls: dict[str, Callable[[], object]] = {
            "daqp.solve": functools.partial(daqp.solve, H, qp.g, A, qp.ub, qp.lb, sense, **kwargs),
            "backend": functools.partial(backend.solve, qp, check=False),
            "backend, checked": functools.partial(backend.solve, qp),
        }
        for name, call in calls.items():
            best = np.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                call()
                best = min(best, time.perf_counter() - t0)
            rows[name].append(best)
    bare = np.array(rows["daqp.solve"])
    return {
        name: {
            "median_us": float(np.median(t) * 1e6),
            "over_bare_us": float(np.median(np.array(t) - bare) * 1e6),
        }
        for name, t in rows.items()
    }


def _rows(names: list[str]) -> dict[str, ReferenceAllocator]:
    """The benchmark's rows: an allocator per backend, one with the compiled step where the
    backend has one (``compiled:<name>``), and one per backend qpsolvers also offers
    (``qpsolvers:<name>``, whose allocator builds and updates; qpsolvers solves)."""
    import qpsolvers

    allocators = {b: ReferenceAllocator(backend=b) for b in names}
    for b in names:
        if compiled_solver(allocators[b].backend) is not None:
            allocators[f"{COMPILED_PREFIX}{b}"] = ReferenceAllocator(backend=b, compiled=True)
    for b in names:
        if b in qpsolvers.available_solvers:
            # Silenced where the project's backend silences its library (OSQP), and for
            # HiGHS, whose banner qpsolvers' call prints and the project's backend turns off
            # by an option.
            quiet = type(allocators[b].backend).silence_c_stdout or b == "highs"
            row = ReferenceAllocator(backend=(QuietSolveQp if quiet else SolveQp)(b))
            allocators[f"{QPSOLVERS_PREFIX}{b}"] = row
    return allocators


def bench_step(
    backends: Sequence[str] | None = None,
    n_cases: int = 400,
    repeats: int = 5,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Benchmark the allocation step.

    Args:
        backends: names to run; every available backend when ``None``.
        n_cases: number of allocation problems.
        repeats: timings per case and backend (the minimum is kept).
        seed: seed of the problem set.
        progress: called as ``progress(done, total)`` after each case.

    Returns:
        ``{"cases": n, "seed": s, "reference": name, "backends": {name: {"median_us",
        "p99_us", "max_error", "fallbacks"}}, "daqp_call": daqp_call(...)}`` (the last
        where ``daqp`` is among the backends).
    """
    allocators = _rows(list(backends) if backends else available_backends())
    names = list(allocators)
    reference = reference_backend()
    ref_al = ReferenceAllocator(backend=reference, settings=SolverSettings(1e-12))
    arm = ref_al.robot.arm
    cases = allocation_cases(n_cases, ref_al.limits, arm.ik, seed=seed, dt=ref_al.dt)
    times: dict[str, list[float]] = {b: [] for b in names}
    first: dict[str, list[float]] = {b: [] for b in names}
    errors: dict[str, float] = dict.fromkeys(names, 0.0)
    fallbacks: dict[str, int] = dict.fromkeys(names, 0)
    daqp_qps = []  # the QPs as the reference's step built them, for daqp_call
    for k, case in enumerate(cases):
        _set_state(ref_al, case)
        ref, _ = _run_case(ref_al, case)
        assert ref_al.last_qp is not None
        daqp_qps.append(ref_al.last_qp)
        for b, al in allocators.items():
            calls = []
            for _ in range(repeats):
                _set_state(al, case)
                t0 = time.perf_counter()
                sdot, fb = _run_case(al, case)
                calls.append(time.perf_counter() - t0)
            times[b].append(min(calls))
            first[b].append(calls[0])
            errors[b] = max(errors[b], float(np.max(np.abs(sdot - ref))))
            fallbacks[b] += int(fb)
        if progress:
            progress(k + 1, len(cases))
    out: dict[str, Any] = {
        "cases": n_cases,
        "seed": seed,
        "repeats": repeats,
        "reference": reference,
        "backends": {},
        "daqp_call": daqp_call(daqp_qps, repeats) if "daqp" in names else {},
    }
    for b in names:
        out["backends"][b] = _row_summary(times[b], first[b], errors[b], fallbacks[b])
    return out


def _row_summary(
    times: list[float], first: list[float], error: float, fallbacks: int
) -> dict[str, Any]:
    """A row's median and p99 of the per-case minimum [us], median of the per-case first
    call [us] (timings), largest error against the reference and fallbacks."""
    t_us = np.array(times) * 1e6
    return {
        "median_us": float(np.median(t_us)),
        "p99_us": float(np.percentile(t_us, 99)),
        "first_call_median_us": float(np.median(first) * 1e6),
        "max_error": error,
        "fallbacks": fallbacks,
    }


__all__ = [
    "COMPILED_PREFIX",
    "QPSOLVERS_PREFIX",
    "QuietSolveQp",
    "SolveQp",
    "bench_step",
    "daqp_call",
]
