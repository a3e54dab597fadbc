import json

import numpy as np
import pytest

from casadi_am.backends.base import Backend, Capabilities, QPProblem, Solution
from casadi_am.backends.kkt import residuals
from casadi_am.bench.problems import ProblemSet, export, load, reference
from casadi_am.bench.qp import bench_qp, markdown, plot, run_backend, shifted_geomean

from .factories import allocation_problems


def test_shifted_geomean_hand_computed():
    # exp(mean(log([1+10, 9+10]))) - 10 = sqrt(11 * 19) - 10
    assert shifted_geomean(np.array([1.0, 9.0]), 10.0) == pytest.approx(np.sqrt(11 * 19) - 10)
    assert shifted_geomean(np.array([5.0, 5.0, 5.0])) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="negative"):
        shifted_geomean(np.array([-1.0]))
    with pytest.raises(ValueError, match="shift"):
        shifted_geomean(np.array([1.0]), 0.5)


def test_residuals_hand_computed():
    # min 0.5 x^2 - 2x, 0 <= x <= 1: x* = 1, z = 1 (upper bound active).
    qp = QPProblem(np.eye(1), np.array([-2.0]), np.zeros(1), np.ones(1))
    good = residuals(qp, Solution(np.array([1.0]), True, "", z=np.array([1.0])))
    assert good.primal == 0 and good.dual == pytest.approx(0) and good.gap == pytest.approx(0)
    # x = 0.5 is feasible but not optimal: dual residual |0.5 - 2 + 0| = 1.5.
    bad = residuals(qp, Solution(np.array([0.5]), True, "", z=np.zeros(1)))
    assert bad.dual == pytest.approx(1.5)
    # x = 1.2 violates the bound by 0.2.
    assert residuals(qp, Solution(np.array([1.2]), True, "", z=np.ones(1))).primal == pytest.approx(
        0.2
    )


def _small_set(n=40):
    qps = [qp for _, qp in allocation_problems(n, seed=3)]
    return ProblemSet(
        "allocation", qps, np.repeat([0, 1], n // 2), np.array([reference(p) for p in qps])
    )


def test_wrong_answer_counts_as_failure():
    class Liar(Backend):
        name = "liar"
        capabilities = Capabilities()

        def _solve(self, problem, x0, y0):
            # Feasible (the box centre) and claimed found, but not optimal.
            return Solution(0.5 * (problem.lb + problem.ub), True, "found")

    res = run_backend("liar", _small_set(), "mid", make=lambda _name, s: Liar(s))
    assert res["success_rate"] < 0.2
    honest = run_backend("daqp", _small_set(), "mid")
    assert honest["success_rate"] == 1.0


def test_export_round_trip(tmp_path):
    ps = _small_set(10)
    path = tmp_path / "set.npz"
    export(ps, str(path))
    back = load(str(path))
    assert back.name == ps.name and len(back.problems) == 10
    for a, b in zip(ps.problems, back.problems, strict=True):
        np.testing.assert_array_equal(a.H, b.H)
        np.testing.assert_array_equal(a.lb, b.lb)
    np.testing.assert_array_equal(ps.x_ref, back.x_ref)
    np.testing.assert_array_equal(ps.sequence, back.sequence)


def test_small_benchmark_writes_outputs(tmp_path):
    ps = _small_set()
    result = bench_qp(ps, ["daqp", "osqp", "clarabel"], "mid")
    for name in ("daqp", "osqp", "clarabel"):
        r = result["backends"][name]
        for key in (
            "success_rate",
            "shifted_geomean_us",
            "median_us",
            "p99_us",
            "max_error",
            "warm_start",
        ):
            assert key in r
        assert 0.0 <= r["success_rate"] <= 1.0
    assert result["backends"]["daqp"]["warm_start"] is not None
    assert result["backends"]["clarabel"]["warm_start"] is None
    json.dumps(result)
    md = markdown(result)
    assert "| daqp |" in md and "shifted geomean" in md
    assert plot(result, tmp_path / "f.png").stat().st_size > 5000


def test_both_shifted_geometric_means_and_what_they_charge():
    """The project's mean charges every failure 10 ms on a 10 us shift; qpbenchmark's only
    charges an unsolved problem the time limit, on a 10 s shift."""
    from casadi_am.backends.base import Backend, Capabilities, Solution
    from casadi_am.bench.problems import ProblemSet
    from casadi_am.bench.qp import FAILURE_TIME_US, QPBENCHMARK_SHIFT_S, run_backend

    from .factories import allocation_problems

    probs = [qp for _, qp in allocation_problems(4, seed=2)]

    class Wrong(Backend):
        name = "test-wrong"
        capabilities = Capabilities()

        def _solve(self, problem, x0, y0):  # "found", and wrong: the box centre
            return Solution(x=0.5 * (problem.lb + problem.ub), found=True, status="ok")

    ps = ProblemSet("t", probs, np.arange(4), np.zeros((4, 6)))
    r = run_backend("test-wrong", ps, "mid", make=lambda n, s: Wrong(s))
    assert r["success_rate"] == 0.0
    assert r["shifted_geomean_us"] == pytest.approx(FAILURE_TIME_US)  # all charged 10 ms
    # qpbenchmark keeps an inaccurate answer's own (microsecond) time: about 0 on a 10 s shift
    assert 0.0 <= r["qpbenchmark_geomean_s"] < 1e-3
    assert QPBENCHMARK_SHIFT_S == 10.0
