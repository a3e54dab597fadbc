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
    # DAQP drops a primal guess on a QP without rows: no warm/cold figure on this box-only
    # set (it measured nothing); OSQP uses one; Clarabel declares none.
    assert result["backends"]["daqp"]["warm_start"] is None
    assert result["backends"]["osqp"]["warm_start"] is not None
    assert result["backends"]["clarabel"]["warm_start"] is None
    rows = bench_qp(_rows_set(), ["daqp"], "mid")
    assert rows["backends"]["daqp"]["warm_start"] is not None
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
    # qpbenchmark keeps an inaccurate answer's own (microsecond) time, not its 10 s limit: a
    # bound far from both, so that a loaded machine's slow call cannot decide it
    assert 0.0 <= r["qpbenchmark_geomean_s"] < 1.0
    assert QPBENCHMARK_SHIFT_S == 10.0


def _rows_set():
    """QPs with rows of every kind qpsolvers' form separates: an equality, two-sided rows,
    one-sided rows with an infinite lower or upper side."""
    rng = np.random.default_rng(4)
    qps = []
    for _ in range(4):
        M = rng.normal(size=(5, 5))
        A = rng.normal(size=(4, 5))
        x = rng.normal(size=5)
        lo = A @ x - np.array([0.0, 0.3, np.inf, 0.2])
        up = A @ x + np.array([0.0, 0.4, 0.1, np.inf])
        qps.append(
            QPProblem(
                M @ M.T + np.eye(5), rng.normal(size=5), -np.ones(5) * 2, np.ones(5) * 2, A, lo, up
            )
        )
    return ProblemSet("rows", qps, np.zeros(4, int), np.array([reference(p) for p in qps]))


def test_qpbenchmark_test_set_holds_the_same_problems(tmp_path):
    """The exported module, loaded by qpbenchmark's own loader, yields problems whose
    solutions (qpsolvers' DAQP on qpbenchmark's Problem) are the references."""
    import qpsolvers
    from qpbenchmark.benchmark import load_test_set

    from casadi_am.bench.qpbenchmark_set import export_test_set

    ps = _rows_set()
    module = export_test_set(ps, tmp_path / "set")
    assert module.name == "casadi_am_rows.py" and module.with_suffix(".npz").exists()
    test_set = load_test_set(str(module))
    problems = list(test_set)
    assert [p.name for p in problems] == [f"rows_{i:05d}" for i in range(4)]
    for p, ref in zip(problems, ps.x_ref, strict=True):
        assert p.A.shape == (1, 5) and p.G.shape == (4, 5)  # 1 equality; 2 + 1 + 1 sides
        x = qpsolvers.solve_problem(p, solver="daqp").x
        np.testing.assert_allclose(x, ref, atol=1e-8)


@pytest.mark.slow
def test_qpbenchmark_cli_runs_on_the_export(tmp_path):
    """``bench-qp --export-qpbenchmark`` writes a set that qpbenchmark's command line runs."""
    import subprocess
    import sys

    from casadi_am.bench.qpbenchmark_set import export_test_set

    module = export_test_set(_small_set(6), tmp_path)
    results = tmp_path / "results.csv"
    run = subprocess.run(
        [
            sys.executable,
            "-c",
            "from qpbenchmark.benchmark import main; main()",
            str(module),
            "--results-path",
            str(results),
            "run",
            "--solver",
            "daqp",
            "--author",
            "ci",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    lines = results.read_text().splitlines()
    # Each problem under each of qpbenchmark's settings groups, all found by DAQP.
    groups = ("default", "low_accuracy", "mid_accuracy", "high_accuracy")
    assert len(lines) == 1 + 6 * len(groups), lines[:3]
    for group in groups:
        rows = [line for line in lines[1:] if f",daqp,{group}," in line]
        assert len(rows) == 6 and all(",True," in line for line in rows), (group, rows[:1])


def test_budget_stops_a_slow_backend_and_charges_the_rest():
    """A backend over its budget is not run on the rest of the set; those problems count as
    failures, and the warm-start comparison is skipped."""
    import time as _time

    class Slow(Backend):
        name = "slow"
        capabilities = Capabilities(warm_start=True)

        def _solve(self, problem, x0, y0):
            _time.sleep(0.02)
            return Solution(reference(problem), True, "found")

    ps = _small_set(20)
    res = run_backend("slow", ps, "mid", make=lambda _name, s: Slow(s), budget_s=0.05)
    assert res["budget_exceeded"] and 2 <= res["completed"] <= 4
    assert res["success_rate"] <= res["completed"] / 20  # the problems not run failed
    assert res["warm_start"] is None
    full = run_backend("daqp", ps, "mid", budget_s=None)
    assert not full["budget_exceeded"] and full["completed"] == 20


def test_the_budget_covers_the_warm_and_cold_passes(monkeypatch):
    """The main pass fits the budget, the warm/cold passes after it would not: they count
    too, and no half comparison is reported (a clock of our own, 1 ms a solve: no timing)."""
    from types import SimpleNamespace

    from casadi_am.bench import qp as bench

    clock = [0.0]
    monkeypatch.setattr(bench, "time", SimpleNamespace(perf_counter=lambda: clock[0]))
    ps = _small_set(20)
    refs = {id(p): r for p, r in zip(ps.problems, ps.x_ref, strict=True)}

    class Ticking(Backend):
        name = "ticking"
        capabilities = Capabilities(warm_start=True)

        def _solve(self, problem, x0, y0):
            clock[0] += 1e-3
            return Solution(refs[id(problem)], True, "found")

    def make(_name, s):
        return Ticking(s)

    res = run_backend("ticking", ps, "mid", make=make, budget_s=0.03)  # main pass: 20 ms
    assert not res["budget_exceeded"] and res["completed"] == 20 and res["warm_start"] is None
    assert run_backend("ticking", ps, "mid", make=make, budget_s=0.1)["warm_start"]


def test_backend_table_has_every_set_and_preset(tmp_path):
    from casadi_am.bench.qp import backend_table
    from casadi_am.cli import main

    ps = _small_set(10)
    results = [bench_qp(ps, ["daqp", "osqp"], p) for p in ("low", "mid")]
    table = backend_table(results)
    assert "success low" in table and "success mid" in table and "shgeom mid" in table
    assert table.count("| daqp | allocation |") == 1
    argv = ["bench-qp", "--sample", "20", "--backends", "daqp", "--preset", "low", "mid"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    assert "| daqp | allocation | 100.0 % | 100.0 % |" in (tmp_path / "backends.md").read_text()


def test_an_unsolved_problem_costs_qpbenchmarks_time_limit_and_nothing_in_the_period():
    """Not found: qpbenchmark's mean charges its 10 s time limit (not the 10 ms period), and
    the solved-within-the-period rate (a timing, beside the success rate) counts it out."""
    from casadi_am.bench.qp import QPBENCHMARK_SHIFT_S, TIME_LIMIT_S

    class Never(Backend):
        name = "test-never"
        capabilities = Capabilities()

        def _solve(self, problem, x0, y0):
            return Solution(x=np.full(problem.n, np.nan), found=False, status="no")

    ps = _small_set(4)
    r = run_backend("test-never", ps, "mid", make=lambda n, s: Never(s))
    assert r["solved_in_period_rate"] == 0.0 and r["success_rate"] == 0.0
    expected = shifted_geomean(np.full(4, TIME_LIMIT_S), shift=QPBENCHMARK_SHIFT_S)
    assert r["qpbenchmark_geomean_s"] == pytest.approx(expected)
    ok = run_backend("daqp", ps, "mid")
    assert ok["success_rate"] == 1.0 and 0.0 <= ok["solved_in_period_rate"] <= 1.0


def test_the_same_benchmark_under_load_gives_the_same_success(busy_cores):
    """No wall-clock limit decides a success: twice, while both cores are busy, every figure
    but the timings is the same (HiGHS and OSQP had their success rates move with load)."""
    from casadi_am.timing import without_timings

    ps = _small_set(40)
    backends = [b for b in ("daqp", "osqp", "clarabel", "highs") if b in _available()]
    first = without_timings(bench_qp(ps, backends, "mid"))
    second = without_timings(bench_qp(ps, backends, "mid"))
    assert first == second
    assert first["budget_s"] is None and first["time_limit_s"] == 10.0


def _available():
    from casadi_am.backends.registry import available_backends

    return available_backends()


def test_a_sampled_set_solves_only_the_references_it_keeps(monkeypatch):
    """``allocation_problems(sample=k)`` / ``mpc_problems(sample=k)`` keep the problems
    ``ProblemSet.sample(k)`` keeps, with the same references, and solve no other."""
    from casadi_am.bench import problems as sets

    full = _rows_set()  # 4 problems with rows and their references
    qps, seq = list(full.problems), list(range(4))
    solved = []
    monkeypatch.setattr(sets, "reference", lambda p: solved.append(p) or reference(p))
    picked = sets._with_references("rows", qps, seq, 2, None)
    want = ProblemSet("rows", qps, np.array(seq), full.x_ref).sample(2)
    assert [p is q for p, q in zip(picked.problems, want.problems, strict=True)] == [True] * 2
    assert np.array_equal(picked.sequence, want.sequence)
    np.testing.assert_array_equal(picked.x_ref, want.x_ref)
    assert len(solved) == 2
    assert sets._with_references("rows", qps, seq, None, None).x_ref.shape == (4, 5)


def test_the_mpc_set_runs_every_experiment_with_one_mpc(monkeypatch):
    """Scenarios may ship different MPC horizons (each tuned for its task); the MPC set runs
    all three with one setting, so that its QPs share one size (mixed sizes broke the set's
    references and export); one is given a horizon none of them ships."""
    from dataclasses import replace

    from casadi_am.bench import problems as sets
    from casadi_am.sim import Simulator, load_scenario

    def mixed(name):
        sc = load_scenario(name)
        if name != sets.BUILT_IN[0]:
            return sc
        return replace(sc, methods={**sc.methods, "mpc": {**sc.methods["mpc"], "horizon": 5}})

    monkeypatch.setattr(sets, "load_scenario", mixed)
    made = []
    real = sets.make_controller
    monkeypatch.setattr(
        sets, "make_controller", lambda m, al, g, opts: made.append(opts) or real(m, al, g, opts)
    )
    monkeypatch.setattr(Simulator, "run", lambda *a, **k: None)
    assert sets.mpc_problems().problems == []  # no run recorded anything: only the set-up
    horizons = {mixed(n).methods["mpc"]["horizon"] for n in sets.BUILT_IN}
    assert len(horizons) > 1  # the case this guards against
    assert made == [sets.MPC_SET_OPTIONS] * 3


def test_a_rate_below_one_is_never_shown_as_100_percent():
    from casadi_am.bench.qp import percent

    assert percent(1.0) == "100.0 %" and percent(0.9999) == "99.9 %"
    assert percent(0.9963) == "99.6 %" and percent(0.0) == "0.0 %"
    assert percent(None) == "-"  # nothing to count (soundness with no refused task)
