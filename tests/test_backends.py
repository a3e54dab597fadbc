import itertools
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from casadi_am import (
    BackendNotInstalledError,
    ConfigurationError,
    LimitsError,
    MeasurementError,
    UnknownBackendError,
)
from casadi_am.allocation import ReferenceAllocator
from casadi_am.backends import (
    PRESETS,
    Backend,
    QPProblem,
    Solution,
    SolverSettings,
    available_backends,
    backend_class,
    known_backends,
    make_backend,
    residuals,
    solve_box_qp,
    solve_qp,
)
from casadi_am.backends.registry import _installed

from .factories import allocation_problems

# The backends are the registry's table: every one must be installed by
# `pip install casadi-am[all]` (a missing one is a failure, never a skip), and each names the
# extra that installs it (test_each_backend_names_the_extra_that_installs_it).
DECLARED = known_backends()
PROBLEMS = allocation_problems(48, seed=1)
REFERENCE = [solve_qp(qp, "quadprog", settings=SolverSettings(1e-12)).x for _, qp in PROBLEMS]


def _made(name: str) -> Backend:
    """``name`` at the default tolerance (1e-10), HiGHS at the mid preset (1e-6): its QP
    solver bounds no duality gap, and at 1e-10 its multipliers were off by up to 5e-7 on
    bench-qp's sets, so the acceptance rule (the tolerance asked) rejects its answers there."""
    return make_backend(name, SolverSettings(1e-6) if "highs" in name else None)


def test_every_declared_backend_is_available():
    assert len(DECLARED) >= 15  # the built-in table (a backend dropped from it would shrink it)
    assert available_backends() == known_backends()


def _requirement_names(requirements: list[str]) -> set[str]:
    """``["daqp>=0.11", ...]`` -> ``{"daqp", ...}``."""
    return {re.split(r"[<>=!~\[; ]", r, maxsplit=1)[0].lower() for r in requirements}


def test_each_backend_names_the_extra_that_installs_it():
    """Each backend's ``package`` is a requirement of its ``extra`` in ``pyproject.toml`` (the
    core dependencies where the extra is ""), and ``all`` installs that extra: what a user's
    BackendNotInstalledError tells them to install does install it."""
    meta = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]
    extras = meta["optional-dependencies"]
    all_extras = set(re.search(r"\[(.*)\]", extras["all"][0]).group(1).split(","))
    for name in DECLARED:
        cls = backend_class(name)
        reqs = meta["dependencies"] if cls.extra == "" else extras.get(cls.extra)
        assert reqs is not None, f"{name}: extra {cls.extra!r} is not in pyproject.toml"
        assert cls.package.lower() in _requirement_names(reqs), (name, cls.package, cls.extra)
        assert cls.extra == "" or cls.extra in all_extras, (name, cls.extra)


@pytest.mark.parametrize("name", DECLARED)
def test_kkt_and_agreement_on_allocation_qps(name):
    backend = _made(name)
    for (case, qp), ref in zip(PROBLEMS, REFERENCE, strict=True):
        sol = backend.solve(qp)
        assert sol.found, (name, case.kind, sol.status)
        res = residuals(qp, sol)
        assert res.within(1e-6), (name, case.kind, res)
        assert np.max(np.abs(sol.x - ref)) <= 1e-6, (name, case.kind)
        assert np.all(sol.x >= qp.lb - 1e-7) and np.all(sol.x <= qp.ub + 1e-7)
        assert sol.solve_time > 0


@pytest.mark.parametrize("name", DECLARED)
def test_general_qp_with_rows(name):
    rng = np.random.default_rng(5)
    M = rng.normal(size=(6, 6))
    H = M @ M.T + 0.1 * np.eye(6)
    qp = QPProblem(
        H,
        rng.normal(size=6) * 3,
        -np.ones(6),
        np.ones(6),
        rng.normal(size=(3, 6)),
        np.array([-0.5, -0.5, 0.2]),
        np.array([0.5, 0.5, 0.2]),
    )
    ref = solve_qp(qp, "quadprog").x
    sol = _made(name).solve(qp)
    if name in ("casadi-qrqp", "c-qrqp"):
        # CasADi 3.8's qrqp stops at an infeasible point here while reporting success; the
        # backend layer must catch it and say so.
        assert not sol.found
        assert "infeasible point" in sol.status
        return
    assert sol.found
    assert residuals(qp, sol).within(1e-6)
    np.testing.assert_allclose(sol.x, ref, atol=1e-6)


def _random_qp(rng, n=6, m=0):
    M = rng.normal(size=(n, n))
    H, g = M @ M.T + 0.1 * np.eye(n), rng.normal(size=n) * 3
    lb, ub = -rng.random(n), rng.random(n)
    lb[rng.random(n) < 0.3] = -np.inf
    ub[rng.random(n) < 0.3] = np.inf
    equal = rng.random(n) < 0.25
    lb[equal] = ub[equal] = rng.normal(size=int(equal.sum())) * 0.3
    if not m:
        return QPProblem(H, g, lb, ub)
    A, u = rng.normal(size=(m, n)), rng.random(m)
    l = np.where(rng.random(m) < 0.5, -np.inf, -u)  # noqa: E741
    return QPProblem(H, g, lb, ub, A, l, u)


@pytest.mark.parametrize("name", ["daqp", "piqp", "proxqp"])
@pytest.mark.parametrize("m", [0, 4], ids=["box", "rows"])
def test_infinite_and_equal_bounds_as_they_are(name, m):
    """The DAQP adapter passes +-inf bounds unclipped and lb == ub without equality flags
    (daqp_backend's docstring), PIQP and ProxQP take lb == ub as bounds and split the rows
    into equalities and two-sided inequalities: each must still give the reference's
    solutions."""
    rng = np.random.default_rng(11)
    backend = make_backend(name)
    feasible = 0
    for _ in range(200):
        qp = _random_qp(rng, m=m)
        sol = backend.solve(qp)
        ref = solve_qp(qp, "quadprog", SolverSettings(1e-12))
        assert sol.found == ref.found, (sol.status, ref.status)  # random rows may be infeasible
        if ref.found:
            feasible += 1
            np.testing.assert_allclose(sol.x, ref.x, atol=1e-6)
    assert feasible >= 150


@pytest.mark.parametrize("m", [0, 4], ids=["box", "rows"])
def test_piqps_second_attempt_solves_with_its_fixed_variables_substituted_out(m):
    """PIQP's second attempt (``retry``, taken where the acceptance rule refuses an answer)
    solves the free variables alone where some are fixed, at a tenth of the tolerance where
    none is: the reference's solutions either way, with multipliers that pass the rule (the
    fixed variables' closing the stationarity)."""
    rng = np.random.default_rng(12)
    backend = make_backend("piqp")
    feasible, unfixed = 0, 0
    for _ in range(100):
        qp = _random_qp(rng, m=m)
        failed = Solution(np.full(qp.n, np.nan), False, "made to fail")
        sol = backend.retry(qp, failed)
        ref = solve_qp(qp, "quadprog", SolverSettings(1e-12))
        unfixed += int(not (qp.lb == qp.ub).any())
        assert sol.found == ref.found, (sol.status, ref.status)
        if ref.found:
            feasible += 1
            assert "second attempt, after: made to fail" in sol.status
            np.testing.assert_allclose(sol.x, ref.x, atol=1e-6)
    assert feasible >= 60 and unfixed >= 1


def test_piqp_stopped_outside_a_bound_is_solved_at_a_tenth_of_the_tolerance():
    """Three of bench-qp's allocation QPs (``tests/data/piqp_bound_overshoot.npz``), no variable
    fixed: PIQP stops "solved" 5.2 times its tolerance outside a bound at low and 1.8-2.0
    times at mid. The acceptance rule refuses it, and the second attempt, at a tenth of the
    tolerance, is within it."""
    from casadi_am.backends.base import primal_violation
    from casadi_am.bench.problems import load

    ps = load(str(Path(__file__).parent / "data" / "piqp_bound_overshoot.npz"))
    for qp, preset in zip(ps.problems, ["low", "mid", "mid"], strict=True):
        tol = PRESETS[preset]
        backend = make_backend("piqp", SolverSettings.preset(preset))
        assert not (qp.lb == qp.ub).any()
        first = backend.solve(qp, check=False)
        assert first.found and primal_violation(qp, first.x) > 1.5 * tol
        sol = backend.solve(qp)
        assert sol.found and "second attempt" in sol.status, sol.status
        assert residuals(qp, sol).within(tol)


def test_capabilities_declared():
    for name in DECLARED:
        caps = backend_class(name).capabilities
        assert isinstance(caps.warm_start, bool)
    assert backend_class("osqp").capabilities.persistent
    assert backend_class("casadi-qrqp").capabilities.codegen
    assert backend_class("c-daqp").capabilities.codegen
    # The persistent C adapters hot start from their own state and ignore a given x0.
    for name in ("c-daqp", "c-osqp"):
        caps = backend_class(name).capabilities
        assert caps.persistent and not caps.warm_start


def test_daqp_solver_time_includes_its_setup():
    """DAQP's own "solve_time" leaves out the factorisation (about 30 ns on a box QP): the
    reported solver time is set-up plus solve, and at most the wall time of the call."""
    sol = make_backend("daqp").solve(allocation_problems(1)[0][1])
    assert sol.solver_time is not None and 1e-7 < sol.solver_time <= sol.solve_time


def test_unknown_backend_lists_available():
    with pytest.raises(UnknownBackendError) as info:
        make_backend("gurobi-9000")
    msg = str(info.value)
    assert "gurobi-9000" in msg
    for name in ("osqp", "daqp", "casadi-qrqp"):
        assert name in msg
    assert isinstance(info.value, KeyError)


@pytest.mark.parametrize("name", ["proxqp", "piqp", "quadprog", "highs", "daqp", "osqp"])
def test_missing_package_names_the_extra(monkeypatch, name):
    """The install hint names the extra that brings a missing package, or the package itself
    for a core dependency (never just ``casadi-am``, which is installed already)."""
    _installed.cache_clear()
    monkeypatch.setattr("importlib.util.find_spec", lambda _name: None)
    try:
        with pytest.raises(BackendNotInstalledError) as info:
            make_backend(name)
    finally:
        monkeypatch.undo()
        _installed.cache_clear()
    err = info.value
    if err.extra:
        assert f"pip install 'casadi-am[{err.extra}]'" in str(err)
    else:
        assert f"pip install {err.package}" in str(err) and "core dependency" in str(err)
    assert err.extra == ("" if name in ("daqp", "osqp") else "solvers")


def test_solve_box_qp_simple():
    sol = solve_box_qp(np.eye(2), np.array([1.0, -3.0]), -np.ones(2), np.ones(2), backend="daqp")
    np.testing.assert_allclose(sol.x, [-1.0, 1.0], atol=1e-12)
    assert sol.found and sol.iterations is not None


def test_nan_refused_before_solving():
    with pytest.raises(MeasurementError, match="g"):
        solve_box_qp(np.eye(2), np.array([np.nan, 0.0]), -np.ones(2), np.ones(2))


def test_crossing_bounds_refused():
    with pytest.raises(LimitsError, match="exceeds"):
        solve_box_qp(np.eye(2), np.zeros(2), np.array([0.0, 1.0]), np.array([1.0, 0.5]))


def test_osqp_warm_start_reduces_iterations():
    """A sequence of nearby problems: OSQP set up once and warm started needs fewer steps."""
    _, qp = PROBLEMS[0]
    rng = np.random.default_rng(2)
    seq = []
    for k in range(30):
        g = qp.g + 0.002 * k + 1e-4 * rng.normal(size=6)
        seq.append(QPProblem(qp.H, g, qp.lb, qp.ub))
    warm = make_backend("osqp")
    it_warm, x_prev, y_prev = [], None, None
    for p in seq:
        s = warm.solve(p, x0=x_prev, y0=y_prev)
        it_warm.append(s.iterations)
        x_prev, y_prev = s.x, s.z
    it_cold = []
    for p in seq:
        cold = make_backend("osqp")
        it_cold.append(cold.solve(p).iterations)
    assert np.mean(it_warm[1:]) < 0.7 * np.mean(it_cold[1:])


def test_presets_map_onto_every_backend():
    from casadi_am.backends import solver_options

    assert PRESETS == {"low": 1e-3, "mid": 1e-6, "high": 1e-9}
    for name in DECLARED:
        solver_options(name, SolverSettings.preset("mid"))
    assert solver_options("osqp", SolverSettings())["polishing"] is True


def test_a_new_backend_is_one_class_and_one_registry_line():
    """Everything else (availability, the install hint, options, use by the allocator and
    by name) comes from the Backend hooks."""
    from casadi_am.allocation import ReferenceAllocator
    from casadi_am.backends.base import Backend, Capabilities, Solution
    from casadi_am.backends.registry import _REGISTRY, register

    class LstsqBackend(Backend):
        """Unconstrained minimiser, accepted only where it is inside the box."""

        name = "test-lstsq"
        capabilities = Capabilities()
        package = "numpy"

        @classmethod
        def solver_options(cls, settings):
            return {"rcond": None}

        def _solve(self, problem, x0, y0):
            x = np.linalg.solve(problem.H, -problem.g)
            inside = bool(np.all(x >= problem.lb) and np.all(x <= problem.ub))
            return Solution(x=x, found=inside, status="ok" if inside else "outside")

    register(LstsqBackend)
    try:
        _installed.cache_clear()
        assert "test-lstsq" in available_backends()
        assert make_backend("test-lstsq").solver_options(SolverSettings()) == {"rcond": None}
        al = ReferenceAllocator(backend="test-lstsq")
        al.reset(np.array([0.0, 0.0, -2.0]), np.array([0.0, 0.0, 0.24]))
        q = al.robot.arm.ik(np.array([0.0, 0.0, 0.24]))
        st = al.step(np.eye(3), np.zeros(3), q, np.array([0.01, 0.0, 0.0]))
        assert not st.fallback and st.solution.status == "ok"
    finally:
        del _REGISTRY["test-lstsq"]
        _installed.cache_clear()


@pytest.mark.parametrize("name", available_backends())
def test_mid_preset_is_reached_by_every_backend(name):
    """The preset is passed to the solver, and the answer meets it: found, and primal
    residual, dual residual and duality gap within qpbenchmark's mid tolerance (1e-6), on
    allocation problems of every kind (saturating, conflicting, near a limit)."""
    tol = PRESETS["mid"]
    backend = make_backend(name, SolverSettings.preset("mid"))
    for _, qp in allocation_problems(12, seed=3):
        sol = backend.solve(qp)
        assert sol.found, sol.status
        assert residuals(qp, sol).within(tol)


@pytest.mark.parametrize("name", available_backends())
def test_declared_capabilities_are_true(name):
    """``duals``: the multipliers come back, in the documented sign convention
    (``H x + g + z = 0`` for a box QP); ``codegen``: the project can generate a C step with
    that solver; ``warm_start``: the backend reads ``x0`` (a bad ``x0`` must not break it)."""
    from casadi_am.native.steps import SOLVERS

    caps = backend_class(name).capabilities
    backend = _made(name)
    for _, qp in allocation_problems(8, seed=3):
        sol = backend.solve(qp, x0=np.full(qp.n, 10.0) if caps.warm_start else None)
        assert sol.found, sol.status
        if caps.duals:
            assert sol.z is not None
            np.testing.assert_allclose(qp.H @ sol.x + qp.g + sol.z, 0.0, atol=1e-6)
    solver = name.split("-")[-1]
    assert caps.codegen == (solver in SOLVERS), name


@pytest.mark.parametrize("name", available_backends())
def test_persistent_means_state_between_calls(name):
    """A ``persistent`` backend sets its solver up once per problem layout and updates it
    afterwards (``setups`` counts the set-ups; ``reset`` forgets it); the others keep no
    solver state from one call to the next (their iteration counts do not depend on the
    previous call)."""
    backend = make_backend(name)
    probs = [qp for _, qp in allocation_problems(12, seed=3)]
    if backend_class(name).capabilities.persistent:
        for _ in range(5):  # one problem layout: one set-up
            assert backend.solve(probs[0]).found
        assert backend.setups == 1
        for qp in probs:  # (a layout may change with the problem: Clarabel's fixed variables)
            assert backend.solve(qp).found
        before = backend.setups
        backend.reset()
        backend.solve(probs[0])
        assert backend.setups == before + 1
        return
    differs = _iterations_after_a_previous_solve_differ(backend, probs)
    assert backend.setups == 0
    if backend.solve(probs[0]).iterations is not None:
        assert differs == 0


def _iterations_after_a_previous_solve_differ(backend, probs) -> int:
    """For how many consecutive pairs ``(a, b)`` solving ``b`` after ``a`` takes another
    number of iterations than solving it fresh (after ``reset``)."""
    differs = 0
    for a, b in itertools.pairwise(probs):
        backend.reset()
        backend.solve(a)
        after_a = backend.solve(b).iterations
        backend.reset()
        differs += int(after_a != backend.solve(b).iterations)
    return differs


def test_warm_started_persistent_backend_carries_its_iterate():
    """OSQP starts each solve from the previous result: its iteration counts after a
    previous solve differ from a fresh solver's."""
    probs = [qp for _, qp in allocation_problems(12, seed=3)]
    assert _iterations_after_a_previous_solve_differ(make_backend("osqp"), probs) > 0


# Measured on allocation_problems(40, seed=5) at each preset (the residual and gap check of
# bench-qp); every other (backend, preset) pair must reach all 40.
KNOWN_MISSES = {
    # HiGHS's QP solver is stopped by feasibility tolerances only: no bound on the duality
    # gap, which stays above 1e-9 on every problem and above 1e-6 on a few.
    ("highs", "mid"): "duality gap",
    ("highs", "high"): "duality gap",
    ("casadi-highs", "mid"): "duality gap",
    ("casadi-highs", "high"): "duality gap",
    # One near-limit problem of the set (34): PIQP stops "solved" at low with a duality gap of
    # 1.32e-3, 1.3 times the tolerance asked. The rule's measure (the gap less ||x||_1 times
    # the dual residual) is 0.99968e-3, within the tolerance, so the answer is accepted and
    # this test's gap is not met. (On the set the fourth pass's defaults drew, PIQP missed at
    # high too, 1.31e-9; there the rule refused it and the second attempt, the fixed variables
    # substituted out, solves it: docs/backends.md.)
    ("piqp", "low"): "duality gap",
}


@pytest.mark.parametrize(
    ("name", "preset"), list(itertools.product(available_backends(), ["low", "mid", "high"]))
)
def test_every_backend_is_asked_for_what_it_is_judged_by(name, preset):
    """The tolerance mapping makes each solver stop where the acceptance check (absolute
    primal and dual residuals and duality gap within the preset) holds: the relative parts
    of the solvers' stopping rules are 0."""
    tol = PRESETS[preset]
    backend = make_backend(name, SolverSettings.preset(preset))
    ok = sum(
        bool(sol.found and residuals(qp, sol).within(tol))
        for sol, qp in ((backend.solve(qp), qp) for _, qp in PRESET_PROBLEMS)
    )
    if (name, preset) in KNOWN_MISSES:
        # Measured and explained above: if it stops missing, the table (and the README's
        # backend table) must say so.
        assert ok < len(PRESET_PROBLEMS), f"{name} at {preset} now reaches every problem"
    else:
        assert ok == len(PRESET_PROBLEMS), f"{name} at {preset}: {ok}/{len(PRESET_PROBLEMS)}"


PRESET_PROBLEMS = allocation_problems(40, seed=5)


def test_every_backend_is_bounded_without_a_clock():
    """With the default settings no backend gets a wall-clock limit, and each is bounded by an
    iteration cap (or by its method), as :mod:`casadi_am.backends.settings` documents: a
    solve's answer does not depend on the machine's load."""
    from casadi_am.backends.settings import solver_options

    caps = ("max_iter", "iter_limit", "qp_iteration_limit", "nWSR")
    for name in available_backends():
        opts = solver_options(name, SolverSettings())
        flat = {**opts, **opts.get("osqp", {}), **opts.get("daqp", {}), **opts.get("highs", {})}
        assert "time_limit" not in flat and "CPUtime" not in flat, name
        if name != "quadprog":  # a finite dual active-set method with no options at all
            assert any(isinstance(flat.get(k), int) for k in caps), name


def test_a_deadline_is_the_solvers_own_limit_where_it_has_one():
    from casadi_am.backends.settings import solver_options

    clocked = {"osqp", "daqp", "clarabel", "highs", "casadi-qpoases"}
    for name in sorted(clocked & set(available_backends())):
        opts = solver_options(name, SolverSettings(deadline=0.004))
        assert opts.get("time_limit", opts.get("CPUtime")) == 0.004, name
    with pytest.raises(ConfigurationError, match="deadline"):
        SolverSettings(deadline=0.0)


def test_a_solver_that_would_hang_is_stopped_by_its_iteration_cap():
    """HiGHS did not return on the MPC's first QP of the static-point run (measured: not
    after 28 minutes without any limit); its QP iteration cap stops it, the same way on every
    machine, and the MPC takes its fallback."""
    from casadi_am.allocation import ReferenceAllocator
    from casadi_am.controllers.registry import make_controller
    from casadi_am.sim import Simulator, load_scenario
    from casadi_am.sim.runner import default_robot

    sc = load_scenario("static-point")
    sim = Simulator(default_robot())
    # The QP measured to hang is the 20-stage one (the horizon static-point shipped then).
    opts = {**sc.methods.get("mpc", {}), "horizon": 20, "backend": "highs"}
    mpc = make_controller("mpc", ReferenceAllocator(sim.robot, sim.limits), sc.gains, opts)
    meas = sim.measure(0.0, sim.plant.outputs(sim.initial_state(sc.start)), np.zeros((7, 3)))
    mpc.reset(sc.task(), meas)
    cmd = mpc.step(meas)
    assert cmd.fallback and not cmd.deadline_missed
    assert "iteration" in mpc.backend.solve(mpc.last_qp).status.lower()
    assert np.all(np.isfinite(cmd.q_d)) and np.all(np.isfinite(cmd.p_B_d))


def test_a_deadline_is_per_call_not_per_solver_object():
    """A backend solving call after call is not stopped by its own accumulated time (CasADi's
    HiGHS interface was: one HiGHS object whose clock adds up). A call may run out of time
    only when it took its deadline itself (a loaded machine can stall one call): so the
    test holds under load, and still fails where short calls are stopped."""
    probs = [qp for _, qp in PRESET_PROBLEMS] * 10
    for name in available_backends():
        backend = make_backend(name, SolverSettings(tolerance=1e-6, deadline=0.002))
        sols = [backend.solve(qp) for qp in probs][-40:]
        stopped = [s for s in sols if "time" in s.status.lower() and not s.deadline_missed]
        assert not stopped, f"{name}: {len(stopped)} short calls stopped by a time limit"


def test_the_allocator_falls_back_when_its_solver_runs_out_of_time():
    al = ReferenceAllocator(backend="highs", settings=SolverSettings(deadline=1e-9))
    al.reset(np.array([0.0, 0.0, -2.0]), np.array([0.0, 0.0, 0.24]))
    q = al.robot.arm.ik(np.array([0.0, 0.0, 0.24]))
    st = al.step(np.eye(3), np.zeros(3), q, np.array([0.3, -0.2, 0.1]))
    assert st.fallback and not st.solution.found
    assert "time limit" in st.solution.status.lower()
    assert st.solution.deadline_missed


@pytest.mark.parametrize("name", ["casadi-daqp", "casadi-qpoases"])
def test_casadi_plugin_solver_time_is_per_call(name):
    """CasADi sums its timings over a Function's calls; the backend reports each call's."""
    backend = make_backend(name)
    _, qp = allocation_problems(1, seed=2)[0]
    times = [backend.solve(qp).solver_time for _ in range(30)]
    assert all(t is not None and 0 <= t < 0.01 for t in times)
    # Summed timings would grow with every call: the last would be the sum of all before it
    # (and more). One call's is far below half of 29 calls' whatever the machine's load.
    assert times[-1] < 0.5 * sum(times[:-1])


def test_proxqp_does_not_call_a_feasible_mpc_qp_infeasible():
    """With its default infeasibility thresholds (1e-4) ProxQP declared 70 of the 480 MPC QPs
    of bench-qp's set primal infeasible after one iteration, all of them feasible; at the
    backend's (1e-12) every one of an evenly spaced sample solves, to the reference.

    "To the reference" is what a 1e-6 answer implies: its objective within the tolerance of
    the reference's, and its point within ``sqrt(2 (tol + |f - f_ref|) / lambda_min(H))``
    of it (strong convexity: ``f(x) - f* >= lambda_min / 2 ||x - x*||^2``). An MPC QP's
    Hessian has ``lambda_min`` about 2e-3, so a right answer may sit 1e-2 from the
    reference (QP 20 of the sample: 1.7e-4, its objective 3.8e-7 above)."""
    from casadi_am.bench.problems import mpc_problems

    tol = 1e-6
    ps = mpc_problems(sample=60)
    backend = make_backend("proxqp", SolverSettings(tol))
    statuses = [backend.solve(qp) for qp in ps.problems]
    assert [s.status for s in statuses if not s.found] == []
    for k, (sol, ref, qp) in enumerate(zip(statuses, ps.x_ref, ps.problems, strict=True)):
        df = abs(_objective(qp, sol.x) - _objective(qp, ref))
        assert df <= tol, (k, df)
        radius = np.sqrt(2.0 * (tol + df) / np.linalg.eigvalsh(qp.H)[0])
        assert np.linalg.norm(sol.x - ref) <= radius, (k, np.linalg.norm(sol.x - ref), radius)


def _objective(qp: QPProblem, x: np.ndarray) -> float:
    """``1/2 x'H x + g'x`` of ``qp`` at ``x``."""
    return float(0.5 * x @ qp.H @ x + qp.g @ x)


def test_proxqp_checks_its_duality_gap_on_the_qp_given():
    """With its preconditioner ProxQP measured its duality gap on the equilibrated problem and
    called MPC QPs 151 and 368 of bench-qp's set solved at 1e-6 (``tests/data/
    proxqp_scaled_gap.npz``) with the gap on the data 1.5e-6 and 1.1e-5, QP 151's point
    2.4e-3 from the optimum; they were rejected by the multiplier check, not found. Without
    the preconditioner both are found, at the reference."""
    from casadi_am.backends.kkt import residuals
    from casadi_am.bench.problems import load

    ps = load(str(Path(__file__).parent / "data" / "proxqp_scaled_gap.npz"))
    backend = make_backend("proxqp", SolverSettings(1e-6))
    for qp, ref in zip(ps.problems, ps.x_ref, strict=True):
        sol = backend.solve(qp)
        assert sol.found, sol.status
        assert residuals(qp, sol).within(1e-6)
        np.testing.assert_allclose(sol.x, ref, atol=1e-4)


def test_a_casadi_plugin_that_does_not_time_itself_reports_no_solver_time():
    """CasADi's OSQP plugin leaves its t_wall_solver at 0.0 on every call: that is no time,
    not a zero one (it was reported as 0.0 us); DAQP's plugin times itself."""
    qp = allocation_problems(1)[0][1]
    assert make_backend("casadi-osqp").solve(qp).solver_time is None
    timed = make_backend("casadi-daqp").solve(qp)
    assert timed.solver_time is not None and 0 < timed.solver_time <= timed.solve_time


def test_generated_daqp_is_given_the_python_daqp_s_primal_tolerance():
    """At the low preset (1e-3) the generated adapter passed DAQP its tolerance as it was, and
    6 of 880 sampled allocation QPs of bench-qp's set came back outside their bounds by 1e-3
    to 1.4e-2 (the acceptance rule let them through); five of them are kept here
    (``tests/data/daqp_loose_tolerance.npz``, bench-qp's export format). Like ``daqp`` it now
    gets at most 1e-6."""
    from casadi_am.backends.base import primal_violation
    from casadi_am.bench.problems import load

    ps = load(str(Path(__file__).parent / "data" / "daqp_loose_tolerance.npz"))
    backend = make_backend("c-daqp", SolverSettings(1e-3))
    worst = max(primal_violation(qp, backend.solve(qp, check=False).x) for qp in ps.problems)
    assert worst <= 1e-6


def test_a_solution_outside_the_tolerance_asked_is_not_found():
    """The acceptance rule is the tolerance asked, not a hundred times it (at 1e-3 a point
    3.4e-3 outside a bound, qrqp's "success" on allocation problem 4926, was accepted) nor
    at least 1e-6 (at the high preset, 1e-9, a point 1e-7 outside was accepted)."""
    from casadi_am.backends.base import Backend, Capabilities, Solution

    class Fixed(Backend):
        name = "fixed"
        capabilities = Capabilities()
        outside = 0.0

        def _solve(self, problem, x0, y0):
            return Solution(problem.ub + self.outside, True, "found")

    qp = QPProblem(np.eye(2), np.zeros(2), -np.ones(2), np.ones(2))
    loose = Fixed(SolverSettings(1e-3))
    loose.outside = 3.4e-3
    sol = loose.solve(qp)
    assert not sol.found and "infeasible point, violation 3.40e-03" in sol.status
    loose.outside = 0.9e-3
    assert loose.solve(qp).found
    fine = Fixed(SolverSettings(1e-9))
    fine.outside = 1e-7
    assert not fine.solve(qp).found
    fine.outside = 0.9e-9
    assert fine.solve(qp).found


def test_highs_optimal_with_wrong_multipliers_is_not_found():
    """HiGHS reports "optimal" on MPC QPs of bench-qp's set at the low preset at feasible
    points 0.13-0.16 from the optimum (``tests/data/highs_wrong_multipliers.npz``, three of
    the 219): its multipliers sit on rows far from active. ``Backend.solve`` now checks the
    multipliers of every backend that returns them (:func:`multiplier_violation`), so those
    answers are not found; the point itself passes the primal check."""
    from casadi_am.backends.base import multiplier_violation, primal_violation
    from casadi_am.bench.problems import load

    ps = load(str(Path(__file__).parent / "data" / "highs_wrong_multipliers.npz"))
    backend = make_backend("highs", SolverSettings(1e-3))
    for qp, ref in zip(ps.problems, ps.x_ref, strict=True):
        claimed = backend.solve(qp, check=False)
        assert claimed.found and np.max(np.abs(claimed.x - ref)) > 0.1  # the solver's claim
        assert primal_violation(qp, claimed.x) <= 1e-3  # feasible
        assert multiplier_violation(qp, claimed.x, claimed.z, claimed.y) > 1e-3
        sol = backend.solve(qp)
        assert not sol.found and "not optimal, multipliers off by" in sol.status
        right = make_backend("daqp", SolverSettings(1e-3)).solve(qp)
        assert right.found and multiplier_violation(qp, right.x, right.z, right.y) < 1e-9


def test_multiplier_violation_measures_dual_residual_and_complementarity():
    from casadi_am.backends.base import multiplier_violation

    # min 0.5 |x|^2 - x_0 - 3 x_1 s.t. x <= 1: x = (1, 1), z = (0, 2) exactly.
    qp = QPProblem(np.eye(2), np.array([-1.0, -3.0]), -np.full(2, np.inf), np.ones(2))
    x = np.ones(2)
    assert multiplier_violation(qp, x, np.array([0.0, 2.0]), None) == 0.0
    # A multiplier on the absent lower bound (a wrong sign here) counts its slack as 1e20;
    # one on an inactive side counts its slack; a wrong value breaks stationarity.
    assert multiplier_violation(qp, x, np.array([0.0, -2.0]), None) > 1e16
    # Here z_0 = -1e-3 on the lower bound, 4 away: complementarity 4e-3, dual residual 1e-3,
    # of which ||x||_1 * 1e-3 = 2e-3 could be the residual's share of the gap: 2e-3 left.
    half = QPProblem(qp.H, qp.g, -np.full(2, 3.0), qp.ub)
    assert multiplier_violation(half, x, np.array([-1e-3, 2.0]), None) == pytest.approx(2e-3)
    assert multiplier_violation(qp, x, np.array([0.0, 1.5]), None) == pytest.approx(0.5)
    # An interior-point answer: x a hair inside its bound, z from stationarity: the
    # complementarity 2 * 1e-9, the duality gap it leaves.
    x_ip = np.full(2, 1.0 - 1e-9)
    assert multiplier_violation(qp, x_ip, -(x_ip + qp.g), None) == pytest.approx(2e-9)
    box = (-np.ones(2), np.ones(2))
    rows = QPProblem(np.eye(2), np.zeros(2), *box, np.eye(2), *box)
    assert np.isnan(multiplier_violation(rows, np.zeros(2), np.zeros(2), None))  # y missing
    assert np.isnan(multiplier_violation(qp, x, np.array([np.nan, 2.0]), None))
