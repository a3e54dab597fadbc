import numpy as np
import pytest

from casadi_am import LimitsError, MeasurementError, UnreachableError
from casadi_am.allocation import (
    RESOLVED_ACCELERATION,
    RESOLVED_POSITION,
    AllocationWeights,
    Limits,
    ReferenceAllocator,
    velocity_box,
)
from casadi_am.backends.base import Backend, Capabilities, QPProblem, Solution

from .factories import random_rotation

LIM = Limits()
T = 0.01


def box(s, sdot_prev):
    return velocity_box(s, sdot_prev, LIM.s_min, LIM.s_max, LIM.v_max, LIM.a_max, T)


def test_box_is_intersection_when_consistent():
    s = np.array([0, 0, -2, 0, 0, 0.24])
    sdot_prev = np.array([0.1, 0, 0, 0, 0, 0])
    lb, ub, code = box(s, sdot_prev)
    np.testing.assert_allclose(lb[0], max(-LIM.v_max[0], 0.1 - LIM.a_max[0] * T))
    np.testing.assert_allclose(ub[0], min(LIM.v_max[0], 0.1 + LIM.a_max[0] * T))
    assert np.all(code == 0) and np.all(lb <= ub)


def test_position_first_when_moving_fast_towards_a_limit():
    """Position and acceleration conflict: the position bound wins, acceleration relaxed."""
    s = np.array([0, 0, -2, 0.0799, 0, 0.24])
    sdot_prev = np.array([0, 0, 0, 0.5, 0, 0])  # at full speed, 0.1 mm from the box edge
    lb, ub, code = box(s, sdot_prev)
    assert code[3] == RESOLVED_ACCELERATION
    assert lb[3] == ub[3]
    assert s[3] + T * ub[3] <= LIM.arm_upper[0] + 1e-15
    assert np.all(lb <= ub)


def test_outside_the_box_heads_back_at_allowed_speed():
    s = np.array([0, 0, -2, 0.0, 0, 0.30])  # 2 cm below the arm box
    lb, ub, code = box(s, np.zeros(6))
    assert code[5] == RESOLVED_POSITION
    assert lb[5] == ub[5] == -LIM.v_max[5]


def test_limits_validation():
    with pytest.raises(LimitsError, match="arm position"):
        Limits(arm_lower=[0.1, 0, 0.2], arm_upper=[0.0, 0.1, 0.3])
    with pytest.raises(LimitsError, match="positive"):
        Limits(base_velocity=[1.0, -1.0, 1.0])


def test_arm_box_must_fit_the_workspace():
    with pytest.raises(UnreachableError, match="arm box"):
        ReferenceAllocator(limits=Limits(arm_lower=[-0.2, -0.2, 0.2], arm_upper=[0.2, 0.2, 0.3]))


@pytest.mark.parametrize("rotation", [True, False])
def test_qp_matches_formula(robot, rotation):
    al = ReferenceAllocator(
        robot, dt=T, weights=AllocationWeights(center=0.0), rotation_compensation=rotation
    )
    rng = np.random.default_rng(0)
    R = random_rotation(rng)
    omega = rng.normal(size=3)
    q = robot.arm.ik(np.array([0.01, -0.02, 0.23]))
    v = rng.normal(size=3)
    al.reset(np.array([0.0, 0.0, -2.0]), robot.arm.fk(q))
    qp = al.build_qp(R, omega, q, v)
    J = np.hstack([np.eye(3), R @ robot.R_D_B])
    r = R @ (robot.R_D_B @ robot.arm.fk(q) + robot.p_C_B)
    np.testing.assert_allclose(qp.H, J.T @ J + np.diag(al.weights.W), atol=1e-14)
    np.testing.assert_allclose(qp.g, -J.T @ v, atol=1e-14)
    # The rotation term goes to the arm alone: J @ offset cancels the rotation's effector
    # velocity -[r]_x omega, and the base's share of it is zero.
    assert qp.offset is not None
    np.testing.assert_array_equal(qp.offset[:3], 0.0)
    expected = np.cross(r, omega) if rotation else np.zeros(3)
    np.testing.assert_allclose(J @ qp.offset, expected, atol=1e-14)


def test_allocator_defaults_are_the_scenarios():
    """What a user gets from ``ReferenceAllocator()`` is what the shipped experiments run:
    the default backend, no rotation term in the QP, the effector-centric update."""
    from casadi_am import DEFAULT_BACKEND
    from casadi_am.allocation.update import EffectorCentric
    from casadi_am.sim.scenario import BUILT_IN, load_scenario

    al = ReferenceAllocator()
    assert al.backend.name == DEFAULT_BACKEND
    for name in BUILT_IN:
        sc = load_scenario(name)
        assert al.rotation_compensation == sc.rotation_compensation
        assert al.centric == sc.centric == EffectorCentric()


def test_step_tracks_unconstrained_command(robot):
    al = ReferenceAllocator(robot, dt=T, backend="daqp")
    p_E_D = np.array([0.0, 0.0, 0.24])
    al.reset(np.array([0, 0, -2.4]), p_E_D)
    q = robot.arm.ik(p_E_D)
    v = np.array([0.01, -0.01, 0.005])
    st = al.step(np.eye(3), np.zeros(3), q, v)
    assert not st.fallback and not st.clamped
    pdot_E = robot.end_effector_velocity(np.eye(3), p_E_D, st.sdot, np.zeros(3))
    np.testing.assert_allclose(pdot_E, v, atol=1e-4)  # W costs a little tracking
    np.testing.assert_allclose(robot.arm.fk(st.q_d), st.p_E_D_d, atol=1e-12)


@pytest.mark.parametrize("approach", [0.0, None], ids=["one-period", "default"])
def test_references_respect_every_limit_in_a_long_run(robot, approach):
    """Random saturating commands: every reference inside its limits. With the cited paper's
    one-period position bound they drive the arm into its box at speed, which the box
    resolution must handle (``relaxed``); with the default approach time the arm slows down
    before its box, so that conflict is rare."""
    limits = LIM if approach is None else Limits(arm_approach_time=approach)
    al = ReferenceAllocator(robot, limits, dt=T, backend="osqp")
    al.reset(np.array([0, 0, -2.4]), np.array([0.0, 0.0, 0.24]))
    rng = np.random.default_rng(3)
    prev = np.zeros(6)
    relaxed = 0
    for _ in range(400):
        R = random_rotation(rng, 0.2)
        st = al.step(
            R,
            rng.normal(scale=0.2, size=3),
            robot.arm.ik(al.s_d[3:]),
            rng.normal(scale=2.0, size=3),
        )
        s = np.concatenate([st.p_B_d, st.p_E_D_d])
        assert LIM.contains(s)
        assert np.all(np.abs(st.sdot) <= LIM.v_max + 1e-12)
        # The acceleration limit holds except where position safety relaxed it (code 2).
        ok = st.resolved != RESOLVED_ACCELERATION
        assert np.all(np.abs(st.sdot - prev)[ok] <= (LIM.a_max * T + 1e-9)[ok])
        relaxed += int(np.sum(~ok))
        prev = st.sdot
    if approach is not None:
        assert relaxed > 0  # the random commands do drive it against its limits


def test_nan_measurement_raises_before_solver(robot):
    class Exploding(Backend):
        name = "exploding"
        capabilities = Capabilities()

        def _solve(self, problem, x0, y0):  # pragma: no cover - must not run
            raise AssertionError("solver called")

    al = ReferenceAllocator(robot, backend=Exploding())
    al.reset(np.array([0, 0, -2.4]), np.array([0.0, 0.0, 0.24]))
    with pytest.raises(MeasurementError, match="omega"):
        al.step(np.eye(3), np.array([0.0, np.nan, 0.0]), np.zeros(3), np.zeros(3))


def test_fallback_when_backend_fails(robot):
    class Failing(Backend):
        name = "failing"
        capabilities = Capabilities()

        def _solve(self, problem: QPProblem, x0, y0) -> Solution:
            return Solution(np.full(problem.n, np.nan), found=False, status="made to fail")

    al = ReferenceAllocator(robot, backend=Failing())
    al.reset(np.array([0, 0, -2.4]), np.array([0.0, 0.0, 0.24]))
    q = robot.arm.ik(np.array([0.0, 0.0, 0.24]))
    s_before, prev = al.s_d.copy(), al.sdot_prev.copy()
    st = al.step(np.eye(3), np.zeros(3), q, np.array([3.0, 0.0, 0.0]))
    assert st.fallback and al.fallbacks == 1
    assert st.solution.status == "made to fail"
    # The fallback is the documented rule on the QP this step built: clip(-H^-1 g, lb, ub).
    al.s_d, al.sdot_prev = s_before, prev
    qp = al.build_qp(np.eye(3), np.zeros(3), q, np.array([3.0, 0.0, 0.0]))
    expected = np.clip(np.linalg.solve(qp.H, -qp.g), qp.lb, qp.ub)
    np.testing.assert_allclose(st.sdot, expected, atol=1e-12)
    assert np.all(st.sdot >= qp.lb - 1e-12) and np.all(st.sdot <= qp.ub + 1e-12)


def test_reset_outside_limits(robot):
    al = ReferenceAllocator(robot)
    with pytest.raises(LimitsError, match="outside"):
        al.reset(np.array([0, 0, 1.0]), np.array([0.0, 0.0, 0.24]))


def test_centering_pulls_arm_back(robot):
    w = AllocationWeights(center=0.05, center_gain=1.0)
    al = ReferenceAllocator(robot, weights=w, backend="daqp")
    al.reset(np.array([0, 0, -2.4]), np.array([0.06, 0.0, 0.24]))
    for _ in range(300):
        al.step(np.eye(3), np.zeros(3), robot.arm.ik(al.s_d[3:]), np.zeros(3))
    assert abs(al.s_d[3]) < 0.02
    p_E = al.s_d[:3] + robot.R_D_B @ al.s_d[3:] + robot.p_C_B
    assert np.linalg.norm(p_E - np.array([0.06, 0, -2.4 + 0.24 + 0.06])) < 0.01


def test_bad_weights():
    from casadi_am import ConfigurationError

    with pytest.raises(ConfigurationError, match="base"):
        AllocationWeights(base=0.0)


def test_stepping_before_reset_is_a_clear_error(robot):
    """No silent base reference at ground level: the allocator, the controllers and the law
    refuse to step before they were reset."""
    from casadi_am import NotResetError, TrackingGains
    from casadi_am.controllers import Measurement, PresetController
    from casadi_am.controllers.clik import ClikController
    from casadi_am.tracking.law import PresetTrackingLaw

    al = ReferenceAllocator(robot, dt=T)
    q = robot.arm.ik(np.array([0.0, 0.0, 0.24]))
    with pytest.raises(NotResetError, match=r"reset\(p_B, p_E_D\)"):
        al.step(np.eye(3), np.zeros(3), q, np.zeros(3))
    meas = Measurement(0.0, np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), q)
    for ctrl in (PresetController(al), ClikController(al)):
        with pytest.raises(NotResetError, match="controller has no task"):
            ctrl.step(meas)
    with pytest.raises(NotResetError, match="tracking law has no task"):
        PresetTrackingLaw(TrackingGains(), dt=T).step(0.0, np.zeros(3), np.ones(3))


def _random_steps(robot, al, seed=3, n=150):
    """``n`` saturating steps of ``al`` from a fixed start, as (inputs, step) pairs."""
    al.reset(np.array([0, 0, -2.4]), np.array([0.0, 0.0, 0.24]))
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        args = (
            random_rotation(rng, 0.2),
            rng.normal(scale=0.2, size=3),
            robot.arm.ik(al.s_d[3:]),
            rng.normal(scale=2.0, size=3),
        )
        p_B = al.s_d[:3] + rng.normal(scale=0.02, size=3)
        out.append(al.step(*args, p_B=p_B))
    return out


def test_compiled_whole_step_gives_the_python_step(robot):
    """A compiled allocator with casadi-daqp runs each step as one compiled call (solver
    included); along a saturating run it gives the Python allocator's steps (the daqp
    package), every field, to the solvers' tolerance."""
    limits = Limits(arm_approach_time=0.0)  # drives the arm into its box: the box resolves
    whole = ReferenceAllocator(robot, limits, backend="casadi-daqp", compiled=True)
    python = ReferenceAllocator(robot, limits, backend="daqp")
    a, b = _random_steps(robot, whole), _random_steps(robot, python)
    assert all(st.solution.status == "compiled step" for st in a)
    for x, y in zip(a, b, strict=True):
        for field in ("sdot", "p_B_d", "p_E_D_d", "q_d", "p_E_D_plan", "p_E_D_unclipped"):
            np.testing.assert_allclose(getattr(x, field), getattr(y, field), atol=1e-8)
        assert (x.clamped, x.fallback) == (y.clamped, y.fallback)
        np.testing.assert_array_equal(x.resolved, y.resolved)
    assert (whole.clamps, whole.resolutions) == (python.clamps, python.resolutions)
    assert whole.resolutions > 0  # the run does reach the limits


def test_compiled_whole_step_checks_its_inputs(robot):
    al = ReferenceAllocator(robot, backend="casadi-daqp", compiled=True)
    al.reset(np.array([0, 0, -2.4]), np.array([0.0, 0.0, 0.24]))
    q = robot.arm.ik(np.array([0.0, 0.0, 0.24]))
    with pytest.raises(MeasurementError, match="omega"):
        al.step(np.eye(3), np.array([0.0, np.nan, 0.0]), q, np.zeros(3))
    with pytest.raises(MeasurementError, match="p_B"):
        al.step(np.eye(3), np.zeros(3), q, np.zeros(3), p_B=np.array([0.0, np.inf, 0.0]))
    with pytest.raises(MeasurementError, match="shape"):
        al.step(np.eye(3), np.zeros(3), q, np.zeros(4))
    # Lists convert: the same step as arrays.
    st = al.step(np.eye(3).tolist(), [0.0, 0.0, 0.0], list(q), [0.1, 0.0, 0.0])
    assert np.all(np.isfinite(st.sdot)) and al.steps == 1


@pytest.mark.parametrize(
    ("x", "failed"),
    [
        ([0.5, 0.5], False),
        ([0.5, 1.0 + 1e-3], True),  # outside a bound
        ([0.5, np.nan], True),
        ([np.inf, 0.5], True),
        ([0.5, 1.0 + 1e-8], True),  # outside by more than the tolerance asked (1e-10)
        ([0.5, 1.0 + 5e-11], False),  # within it
    ],
)
def test_checked_expr_is_the_backends_rule(x, failed):
    """The symbolic acceptance check (generated steps, compiled loop, compiled allocator)
    accepts and rejects as Backend.solve does, and takes the fallback where it rejects."""
    import casadi as ca

    from casadi_am.allocation.step import checked_expr

    xs, fb = ca.SX.sym("x", 2), ca.SX.sym("fb", 2)
    used, bad = checked_expr(xs, fb, ca.DM([0, 0]), ca.DM([1, 1]), 1e-10, None, ca.DM(0.0))
    f = ca.Function("f", [xs, fb], [used, bad])
    u, b = f(x, [0.25, 0.75])
    assert bool(b) is failed
    np.testing.assert_array_equal(np.asarray(u).ravel(), [0.25, 0.75] if failed else x)


def test_fast_function_inputs_and_outputs():
    """FastFunction takes a column as (n,) or (n, 1) and a matrix as an array or flat in
    CasADi's order; its outputs are new arrays, unchanged by a later call."""
    import casadi as ca

    from casadi_am.fastfn import FastFunction

    M, v = ca.SX.sym("M", 2, 2), ca.SX.sym("v", 2)
    f = FastFunction(ca.Function("f", [M, v], [ca.mtimes(M, v), M.T]))
    A = np.array([[1.0, 2.0], [3.0, 4.0]])
    y, At = f(A, np.array([1.0, 1.0]))
    np.testing.assert_array_equal(y, [3.0, 7.0])
    np.testing.assert_array_equal(At, A.T)
    y2, _ = f(A.ravel(order="F"), np.array([[1.0], [0.0]]))
    np.testing.assert_array_equal(y2, [1.0, 3.0])
    np.testing.assert_array_equal(y, [3.0, 7.0])  # the first call's output is its own
    f.load(A, [np.nan, 0.0])
    assert not f.inputs_finite()


@pytest.mark.parametrize(
    ("bad_x", "status"),
    [(np.full(6, 50.0), "infeasible point"), (np.full(6, np.nan), "non-finite solution")],
)
def test_a_wrong_answer_reported_as_solved_takes_the_fallback(robot, bad_x, status):
    """The step checks the solver's answer in its update (allocation_finish's violation) by
    Backend.solve's rule: a point outside the box, or NaN, reported as optimal is refused and
    the fallback used."""

    class Lying(Backend):
        name = "lying"
        capabilities = Capabilities()

        def _solve(self, problem: QPProblem, x0, y0) -> Solution:
            return Solution(bad_x.copy(), found=True, status="optimal")

    al = ReferenceAllocator(robot, backend=Lying())
    al.reset(np.array([0, 0, -2.4]), np.array([0.0, 0.0, 0.24]))
    q = robot.arm.ik(np.array([0.0, 0.0, 0.24]))
    v = np.array([3.0, 0.0, 0.0])
    qp = al.build_qp(np.eye(3), np.zeros(3), q, v)
    st = al.step(np.eye(3), np.zeros(3), q, v)
    assert st.fallback and al.fallbacks == 1 and not st.solution.found
    assert st.solution.status.startswith(status)
    assert qp.offset is not None
    expected = np.clip(np.linalg.solve(qp.H, -qp.g), qp.lb, qp.ub) + qp.offset
    np.testing.assert_allclose(st.sdot, expected, atol=1e-12)


class _WrongThenRight(Backend):
    """Reports a point outside the box as optimal; its second attempt is the box QP's exact
    answer (``right=True``) or another wrong one."""

    name = "wrong-then-right"
    capabilities = Capabilities()

    def __init__(self, right: bool) -> None:
        super().__init__()
        self.right = right
        self.second_attempts = 0

    def _solve(self, problem: QPProblem, x0, y0) -> Solution:
        return Solution(np.full(problem.n, 50.0), found=True, status="optimal")

    def _second_attempt(self, problem: QPProblem) -> Solution | None:
        self.second_attempts += 1
        if not self.right:
            return Solution(np.full(problem.n, -50.0), found=True, status="optimal again")
        x = np.clip(np.linalg.solve(problem.H, -problem.g), problem.lb, problem.ub)
        return Solution(x, found=True, status="exact", z=-(problem.H @ x + problem.g))


@pytest.mark.parametrize("right", [True, False], ids=["accepted", "refused-again"])
def test_an_answer_refused_gets_the_backends_second_attempt(robot, right):
    """Where the acceptance rule refuses an answer, the step asks the backend's second attempt
    (``Backend.retry``; PIQP's substitutes its fixed variables out) and judges it by the same
    rule: accepted, it is the period's command and no fallback is counted, its status naming
    the first failure; refused too, the fallback, its status naming both."""
    backend = _WrongThenRight(right)
    al = ReferenceAllocator(robot, backend=backend)
    al.reset(np.array([0, 0, -2.4]), np.array([0.0, 0.0, 0.24]))
    q = robot.arm.ik(np.array([0.0, 0.0, 0.24]))
    v = np.array([3.0, 0.0, 0.0])
    qp = al.build_qp(np.eye(3), np.zeros(3), q, v)
    st = al.step(np.eye(3), np.zeros(3), q, v)
    assert backend.second_attempts == 1
    assert st.solution.status.startswith("infeasible point") != right
    assert "second attempt" in st.solution.status
    assert st.fallback != right and al.fallbacks == (0 if right else 1)
    if right:
        assert qp.offset is not None
        x = np.clip(np.linalg.solve(qp.H, -qp.g), qp.lb, qp.ub)
        np.testing.assert_allclose(st.sdot, x + qp.offset, atol=1e-12)
    direct = _WrongThenRight(right).solve(qp)  # Backend.solve takes the same second attempt
    assert direct.found == right and "second attempt" in direct.status


def test_a_backend_that_raises_fails_the_period_not_the_loop():
    """A backend whose solve raises (here a RuntimeError) used to end the run and the whole
    study, with an error that named no period or backend: the period takes the documented
    fallback, counted, and the solution's status says which backend, which period, what."""

    class Raising(Backend):
        name = "raising"
        capabilities = Capabilities()

        def _solve(self, problem, x0, y0):
            raise RuntimeError("internal solver error")

    al = ReferenceAllocator(backend=Raising())
    arm = 0.5 * (al.limits.arm_lower + al.limits.arm_upper)
    al.reset(np.array([0.0, 0.0, -2.4]), arm)
    q = al.robot.arm.ik(arm)
    al.step(np.eye(3), np.zeros(3), q, np.zeros(3))
    st = al.step(np.eye(3), np.zeros(3), q, np.array([0.2, 0.0, 0.0]))
    assert st.fallback and al.fallbacks == 2 and np.all(np.isfinite(st.sdot))
    assert "'raising' raised RuntimeError in period 1: internal solver error" in st.solution.status


def test_allocators_of_one_configuration_share_their_symbolic_pieces_exactly():
    """A study builds an allocator per run: its Functions are built once per robot and
    configuration (the model's memo), keyed by the exact values (limits differing in the
    twelfth digit get their own), and the memo does not travel with a pickled model."""
    import pickle
    from dataclasses import replace

    from casadi_am.model.chain import default_robot

    robot = default_robot()
    a, b = ReferenceAllocator(robot), ReferenceAllocator(robot)
    assert a.qp_function is b.qp_function and a.update_function is b.update_function
    assert a._qp is not b._qp  # each its own buffers
    limits = replace(Limits(), base_velocity=Limits().base_velocity + 1e-12)
    c = ReferenceAllocator(robot, limits)
    assert c.qp_function is not a.qp_function and c.fingerprint() != a.fingerprint()
    assert ReferenceAllocator(default_robot()).qp_function is not a.qp_function
    assert "_memo" in robot.__dict__ and "_memo" not in pickle.loads(pickle.dumps(robot)).__dict__


def test_a_bad_arm_box_is_refused_every_time():
    """The arm-box check is remembered only where it passed."""
    from dataclasses import replace

    from casadi_am.model.chain import default_robot

    robot = default_robot()
    bad = replace(Limits(), arm_upper=np.array([0.08, 0.08, 0.9]))
    for _ in range(2):
        with pytest.raises(UnreachableError):
            ReferenceAllocator(robot, bad)
