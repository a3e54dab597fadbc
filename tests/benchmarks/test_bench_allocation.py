"""pytest-benchmark timings of the control step (disabled by default in the test run; measure
with ``pytest tests/benchmarks --benchmark-enable``)."""

import numpy as np
import pytest

from casadi_am.allocation import ReferenceAllocator

from ..factories import allocation_problems

CASES = allocation_problems(64, seed=7)


@pytest.mark.parametrize("backend", ["daqp", "osqp", "casadi-qrqp", "quadprog"])
def test_allocation_step(benchmark, backend):
    al = ReferenceAllocator(backend=backend)
    it = iter(range(10**9))

    def step():
        case, _ = CASES[next(it) % len(CASES)]
        al.s_d, al.sdot_prev = case.s, case.sdot_prev
        qp = al.build_qp(case.R_B, case.omega, case.q, case.pdot_Ed)
        return al.solve(qp)

    sdot, _, fallback = benchmark(step)
    assert np.all(np.isfinite(sdot)) and not fallback


def test_allocation_step_with_reference_update(benchmark):
    """The whole Python allocation period (QP, solve, the effector-centric reference update
    with the measured base position) with the default backend."""
    al = ReferenceAllocator()
    it = iter(range(10**9))

    def step():
        case, _ = CASES[next(it) % len(CASES)]
        al.s_d, al.sdot_prev = case.s, case.sdot_prev
        p_B = case.s[:3] + 0.01
        return al.step(case.R_B, case.omega, case.q, case.pdot_Ed, p_B)

    st = benchmark(step)
    assert np.all(np.isfinite(st.q_d)) and not st.fallback


def test_compiled_whole_allocation_step(benchmark):
    """The whole allocation period as one compiled call (casadi-daqp, compiled): the solver,
    its acceptance check and the reference update in C."""
    al = ReferenceAllocator(backend="casadi-daqp", compiled=True)
    it = iter(range(10**9))

    def step():
        case, _ = CASES[next(it) % len(CASES)]
        al.s_d, al.sdot_prev = case.s, case.sdot_prev
        return al.step(case.R_B, case.omega, case.q, case.pdot_Ed)

    st = benchmark(step)
    assert st.solution.status == "compiled step" and not st.fallback


@pytest.mark.parametrize("call", ["daqp.solve", "backend", "backend, checked"])
def test_daqp_call(benchmark, call):
    """The project's DAQP call beside ``daqp.solve`` on the same arrays (see
    ``casadi_am.bench.step.daqp_call``)."""
    import daqp

    from casadi_am.backends import make_backend
    from casadi_am.backends.settings import SolverSettings, solver_options

    backend, kwargs = make_backend("daqp"), solver_options("daqp", SolverSettings())
    qps = [qp for _, qp in CASES]
    A, sense = np.zeros((0, 6)), np.zeros(6, dtype=np.intc)
    it = iter(range(10**9))

    def run():
        qp = qps[next(it) % len(qps)]
        if call == "daqp.solve":
            return daqp.solve(qp.H, qp.g, A, qp.ub, qp.lb, sense, **kwargs)[2] == 1
        return backend.solve(qp, check=call != "backend").found

    assert benchmark(run)


@pytest.mark.parametrize("call", ["solve", "second attempt"])
@pytest.mark.parametrize("fixed", [True, False], ids=["fixed", "none-fixed"])
def test_piqp_second_attempt(benchmark, call, fixed):
    """What PIQP's second attempt (taken only where the acceptance rule refuses an answer)
    costs beside its ordinary solve, on the same QPs: with fixed variables, substituted out
    (the allocation QPs that have some); with none, at a tenth of the tolerance (those
    without, and ``tests/data/piqp_bound_overshoot.npz``)."""
    from pathlib import Path

    from casadi_am.backends import Solution, make_backend
    from casadi_am.bench.problems import load

    backend = make_backend("piqp")
    qps = [qp for _, qp in CASES if (qp.lb == qp.ub).any() == fixed]
    if not fixed:
        data = Path(__file__).parent.parent / "data" / "piqp_bound_overshoot.npz"
        qps += load(str(data)).problems
    it = iter(range(10**9))

    def run():
        qp = qps[next(it) % len(qps)]
        if call == "solve":
            return backend.solve(qp, check=False).found
        failed = Solution(qp.lb, False, "benchmark")
        return backend.retry(qp, failed, check=False).found

    assert benchmark(run)
