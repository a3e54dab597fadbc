import json

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from casadi_am.allocation import ReferenceAllocator
from casadi_am.allocation.mpc_qp import MpcSettings, mpc_cost_function
from casadi_am.controllers import Measurement, Task
from casadi_am.controllers.clik import ClikController
from casadi_am.controllers.mpc import MpcController
from casadi_am.controllers.registry import available_methods, make_controller
from casadi_am.exceptions import ConfigurationError
from casadi_am.sim import Simulator, load_scenario
from casadi_am.sim.runner import default_robot, run_scenario
from casadi_am.studies.parallel import RunSpec, run_many

ROBOT = default_robot()


@pytest.fixture(scope="module")
def sim():
    return Simulator(ROBOT)


@pytest.mark.parametrize("method", ["clik", "mpc"])
def test_baselines_converge_on_static_point(sim, method):
    m = run_scenario(load_scenario("static-point"), method, simulator=sim).metrics
    assert m.convergence_time_s is not None
    assert m.final_error_m < 0.0346
    assert m.fallbacks == 0


def _state():
    R = Rotation.from_rotvec([0.08, -0.05, 0.2]).as_matrix()
    p_B = np.array([0.0, 0.0, -2.4])
    q = ROBOT.arm.ik(np.array([0.01, 0.02, 0.23]))
    return R, p_B, q, ROBOT.end_effector(p_B, R, q)


def test_mpc_with_one_step_equals_allocator_with_clik():
    """N = 1, q = 1/dt^2, the allocator's W: the MPC's QP is the allocator's QP fed by CLIK
    with K_p = 1/dt, so their first moves agree."""
    R, p_B, q, p_E = _state()
    task = Task(p_E + np.array([0.03, -0.02, 0.01]), 5.0, np.ones(3), np.full(3, 0.02))
    meas = Measurement(0.0, p_E, p_B, R, np.zeros(3), q)
    dt = 0.01
    a_mpc = ReferenceAllocator(ROBOT, dt=dt, backend="quadprog", rotation_compensation=False)
    mpc = MpcController(
        a_mpc, MpcSettings(horizon=1, tracking_weight=1 / dt**2, backend="quadprog")
    )
    mpc.reset(task, meas)
    qp_mpc, _, _ = mpc.build_qp(meas)
    a_clik = ReferenceAllocator(ROBOT, dt=dt, backend="quadprog", rotation_compensation=False)
    clik = ClikController(a_clik, Kp=1 / dt)
    clik.reset(task, meas)
    qp_alloc = a_clik.build_qp(R, np.zeros(3), q, -(p_E - task.target) / dt)
    np.testing.assert_allclose(qp_mpc.H, qp_alloc.H, atol=1e-12)
    np.testing.assert_allclose(qp_mpc.g, qp_alloc.g, atol=1e-12)
    c_mpc = mpc.step(meas)
    c_clik = clik.step(meas)
    np.testing.assert_allclose(a_mpc.sdot_prev, a_clik.sdot_prev, atol=1e-9)
    np.testing.assert_allclose(c_mpc.p_B_d, c_clik.p_B_d, atol=1e-11)


def _summed_cost_qp(al, settings, R_B, e0, s0):
    """The MPC's ``(H, g)`` by differentiating its cost summed stage by stage (the
    definition of the module docstring), the oracle of the structured form."""
    N, dt, w = settings.horizon, al.dt, al.weights
    X = ca.SX.sym("X", 6 * N)
    J = ca.DM(ROBOT.jacobian(R_B))
    centre = 0.5 * (al.limits.arm_lower + al.limits.arm_upper)
    cost, e, s = 0, ca.DM(e0), ca.DM(s0)
    for k in range(N):
        x = X[6 * k : 6 * k + 6]
        cost += ca.sum1(ca.DM(w.W) * x**2)
        cost += w.center * ca.sumsqr(x[3:] + w.center_gain * (s[3:] - centre))
        e, s = e + dt * J @ x, s + dt * x
        cost += settings.tracking_weight * ca.sumsqr(e)
    H, g = ca.hessian(0.5 * cost, X)
    g = ca.substitute(g, X, ca.DM.zeros(6 * N))
    return np.array(ca.evalf(H)), np.array(ca.evalf(g)).ravel()


@pytest.mark.parametrize("horizon", [1, 3, 10])
def test_structured_mpc_cost_equals_the_summed_cost(horizon):
    al = ReferenceAllocator(ROBOT, dt=0.01, backend="daqp")
    settings = MpcSettings(horizon=horizon, tracking_weight=0.7)
    fn = mpc_cost_function(al, settings)
    rng = np.random.default_rng(horizon)
    for _ in range(3):
        R_B = Rotation.from_rotvec(rng.normal(0, 0.4, 3)).as_matrix()
        e0, s0 = rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 6)
        H, g, free = (np.array(v) for v in fn(R_B, e0, s0))
        H_ref, g_ref = _summed_cost_qp(al, settings, R_B, e0, s0)
        np.testing.assert_allclose(H, H_ref, rtol=0, atol=1e-14)
        np.testing.assert_allclose(g.ravel(), g_ref, rtol=0, atol=1e-14)
        # The closed-form unconstrained minimiser (equal weights within base and arm).
        np.testing.assert_allclose(free.ravel(), np.linalg.solve(H_ref, -g_ref), rtol=1e-10)


def test_unconstrained_minimiser_is_nan_with_unequal_weights():
    from casadi_am.allocation.weights import AllocationWeights

    weights = AllocationWeights(base=[2e-3, 3e-3, 2e-3])
    al = ReferenceAllocator(ROBOT, dt=0.01, backend="daqp", weights=weights)
    _, _, free = mpc_cost_function(al, MpcSettings(horizon=3))(np.eye(3), np.ones(3), np.zeros(6))
    assert np.all(np.isnan(np.array(free)))


def test_least_distance_form_has_the_qps_solution():
    """The MPC's QP as a least-distance problem (mpc_ldp_functions: H = I, rows [A; I] P,
    x = P z) has the QP's solution, along a saturating closed loop (constrained periods
    included); an attitude the steps accept is made a rotation first (ok), one far from any
    is flagged."""
    import daqp

    from casadi_am.allocation.mpc_qp import mpc_ldp_functions, mpc_rows

    R, p_B, q, p_E = _state()
    al = ReferenceAllocator(ROBOT, dt=0.01, rotation_compensation=False)
    settings = MpcSettings(horizon=8, tracking_weight=0.3, tolerance=1e-10)
    mpc = MpcController(al, settings)
    ldp, back = mpc_ldp_functions(al, settings)
    n, A = 6 * settings.horizon, mpc_rows(al, settings)
    task = Task(p_E + np.array([1.0, -0.5, 0.4]), 5.0, np.full(3, 4.0), np.full(3, 0.02))
    mpc.reset(task, Measurement(0.0, p_E, p_B, R, np.zeros(3), q))
    rng, constrained = np.random.default_rng(2), 0
    for k in range(150):
        R_k = Rotation.from_rotvec(rng.normal(0, 0.15, 3)).as_matrix()
        q_k = ROBOT.arm.ik(np.clip(al.s_d[3:], al.limits.arm_lower, al.limits.arm_upper))
        p_E = ROBOT.end_effector(al.s_d[:3], R_k, q_k)
        meas = Measurement(k * 0.01, p_E, al.s_d[:3], R_k, np.zeros(3), q_k)
        qp, _, free = mpc.build_qp(meas)
        ref = mpc.backend.solve(qp)
        Mt, fz, ok = (np.array(v) for v in ldp(R_k, qp.g))
        assert ok.item() == 1
        up = np.concatenate([np.full(n, np.inf), qp.u, qp.ub])
        lo = np.concatenate([np.full(n, -np.inf), qp.l, qp.lb])
        # At the reference's tolerance: DAQP's default primal one (1e-6) lets a point 5e-7
        # outside a row through, 5e-5 from the optimum.
        z, _, flag, _ = daqp.solve(
            np.eye(n), fz.ravel(), np.ascontiguousarray(Mt.T), up, lo, primal_tol=1e-10
        )
        assert flag == 1 and ref.found
        x = np.array(back(R_k, z)).ravel()
        np.testing.assert_allclose(x, ref.x, rtol=0, atol=1e-8)
        np.testing.assert_allclose(np.array(Mt).T[: A.shape[0]] @ z, A @ x, atol=1e-10)
        constrained += free is None
        mpc.step(meas)
    assert constrained > 20
    skewed = np.eye(3) + 1e-6 * np.ones((3, 3))  # within ATTITUDE_TOLERANCE
    assert float(ldp(skewed, np.zeros(n))[2]) == 1
    assert float(ldp(0.5 * np.eye(3), np.zeros(n))[2]) == 0  # two steps do not mend it


def test_the_least_distance_rows_norms_do_not_change_with_the_attitude():
    """``LdpTables.norms``, which the generated step writes its rows divided by (DAQP then does
    not normalise them at each solve), is each row's norm of ``[A; I] P`` at any attitude."""
    from casadi_am.allocation.mpc_qp import ldp_tables, mpc_ldp_functions

    al = ReferenceAllocator(ROBOT, dt=0.01, rotation_compensation=False)
    settings = MpcSettings(horizon=6)
    tables = ldp_tables(al, settings)
    assert tables is not None
    ldp, _ = mpc_ldp_functions(al, settings, tables)
    rng = np.random.default_rng(4)
    for _ in range(5):
        R_k = Rotation.from_rotvec(rng.normal(0, 0.6, 3)).as_matrix()
        Mt = np.array(ldp(R_k, np.zeros(6 * settings.horizon))[0])
        np.testing.assert_allclose(np.linalg.norm(Mt, axis=0), tables.norms, rtol=1e-14)
    assert np.all(tables.norms > 0)


def test_an_accepted_attitude_is_made_a_rotation_and_a_rotation_kept_to_the_bit():
    """The MPC's closed forms hold for a rotation: a float32 quaternion's matrix (orthonormal
    to 1e-7, which the steps accept) is taken to its nearest rotation by two Newton-Schulz
    steps, a rotation is used as it is."""
    from casadi_am.allocation.mpc_qp import orthonormal_attitude

    R = Rotation.from_rotvec([0.2, -0.4, 0.1]).as_matrix()
    f = ca.Function("o", [X := ca.SX.sym("R", 3, 3)], [orthonormal_attitude(X)])
    np.testing.assert_array_equal(np.array(f(R)), R)
    R32 = R.astype(np.float32).astype(float)
    assert np.max(np.abs(R32.T @ R32 - np.eye(3))) > 1e-9
    Q = np.array(f(R32))
    assert np.max(np.abs(Q.T @ Q - np.eye(3))) < 1e-15
    assert np.max(np.abs(Q - R32)) < 1e-7


def test_unconstrained_check_gives_the_backends_solution():
    """Along a closed loop with large targets (saturating periods and free ones), where the
    MPC takes the unconstrained minimiser the backend, asked for 1e-10, returns the same
    point; where it does not, the minimiser breaks a bound or row."""
    from casadi_am.backends.base import primal_violation

    R, p_B, q, p_E = _state()
    al = ReferenceAllocator(ROBOT, dt=0.01, rotation_compensation=False)
    mpc = MpcController(al, MpcSettings(horizon=10, tracking_weight=0.3, tolerance=1e-10))
    task = Task(p_E + np.array([1.0, -0.5, 0.4]), 5.0, np.full(3, 4.0), np.full(3, 0.02))
    mpc.reset(task, Measurement(0.0, p_E, p_B, R, np.zeros(3), q))
    taken = checked = 0
    for k in range(300):
        q_k = ROBOT.arm.ik(np.clip(al.s_d[3:], al.limits.arm_lower, al.limits.arm_upper))
        p_E = ROBOT.end_effector(al.s_d[:3], R, q_k)
        meas = Measurement(k * 0.01, p_E, al.s_d[:3], R, np.zeros(3), q_k)
        qp, _, free = mpc.build_qp(meas)
        sol = mpc.backend.solve(qp)
        assert sol.found
        if free is not None:
            taken += 1
            np.testing.assert_allclose(free, sol.x, rtol=0, atol=1e-7)
        else:
            H, g, _ = (
                np.array(v)
                for v in mpc_cost_function(al, mpc.settings)(
                    meas.R_B, meas.p_E - task.target, al.s_d
                )
            )
            checked += primal_violation(qp, np.linalg.solve(H, -g.ravel())) > 0
        cmd = mpc.step(meas)
        assert not cmd.fallback
    assert taken > 30 and checked > 30, (taken, checked)


def test_mpc_respects_every_hard_limit_at_every_step():
    """Closed loop on an ideal plant with large, changing targets: position, velocity and
    acceleration limits hold at every step (acceleration where no bound was relaxed)."""
    R, p_B, q, p_E = _state()
    al = ReferenceAllocator(ROBOT, dt=0.01, rotation_compensation=False)
    lim = al.limits
    mpc = MpcController(al, MpcSettings(horizon=10, tracking_weight=0.3))
    task = Task(p_E + np.array([3.0, -2.0, 1.5]), 5.0, np.full(3, 4.0), np.full(3, 0.02))
    mpc.reset(task, Measurement(0.0, p_E, p_B, R, np.zeros(3), q))
    prev = np.zeros(6)
    for k in range(600):
        p_E = ROBOT.end_effector(
            al.s_d[:3], R, ROBOT.arm.ik(np.clip(al.s_d[3:], lim.arm_lower, lim.arm_upper))
        )
        meas = Measurement(k * 0.01, p_E, al.s_d[:3], R, np.zeros(3), ROBOT.arm.ik(al.s_d[3:]))
        _, relaxed, _ = mpc.build_qp(meas)
        cmd = mpc.step(meas)
        sdot = al.sdot_prev
        assert lim.contains(al.s_d, tol=1e-9) or np.any(relaxed)
        assert np.all(np.abs(sdot) <= lim.v_max + 1e-9)
        ok = ~relaxed
        assert np.all((np.abs(sdot - prev) <= lim.a_max * 0.01 + 1e-9)[ok])
        assert not cmd.fallback
        prev = sdot.copy()
    assert np.max(np.abs(al.s_d[3:] - 0.5 * (lim.arm_lower + lim.arm_upper))) <= 0.081


def test_a_previous_command_outside_the_box_never_leaves_the_velocity_limit():
    """With ``sdot_prev`` outside the velocity box by more than one period's acceleration,
    the first move's acceleration window lies outside the velocity limit: its bounds used to
    cross, and the step then commanded up to that window (1.3 times the limit here). The
    velocity limit wins, as in the allocator: bounds that never cross, a command within it,
    for either sign and for the QP and its fallback alike."""
    from casadi_am.allocation.mpc_qp import mpc_qp_function

    R, p_B, q, p_E = _state()
    al = ReferenceAllocator(ROBOT, dt=0.01, rotation_compensation=False)
    lim = al.limits
    settings = MpcSettings(horizon=10, tracking_weight=0.3)
    f = mpc_qp_function(al, settings)
    for sign in (1.0, -1.0):
        prev = sign * 1.3 * lim.v_max
        mpc = MpcController(al, settings)
        offset = sign * np.array([1.0, -0.5, 0.4])
        meas = Measurement(0.0, p_E, p_B, R, np.zeros(3), q)
        mpc.reset(Task(p_E + offset, 5.0, np.full(3, 4.0), np.full(3, 0.02)), meas)
        out = f(R, -offset, al.s_d, prev)
        lb, ub = np.array(out[2]).ravel()[:6], np.array(out[3]).ravel()[:6]
        assert np.all(lb <= ub)
        assert np.all(np.abs(lb) <= lim.v_max) and np.all(np.abs(ub) <= lim.v_max)
        al.sdot_prev = prev.copy()
        mpc.step(meas)
        assert np.all(np.abs(al.sdot_prev) <= lim.v_max + 1e-9), al.sdot_prev


def test_methods_by_name():
    assert available_methods() == ["preset", "clik", "mpc"]
    al = ReferenceAllocator(ROBOT)
    from casadi_am import TrackingGains

    assert make_controller("clik", al, TrackingGains(), {"Kp": 1.5}).Kp[0] == 1.5
    with pytest.raises(ConfigurationError, match="available methods"):
        make_controller("pid", al, TrackingGains())


def test_parallel_runs_equal_serial_runs():
    sc = load_scenario("peg-in-hole")
    specs = [RunSpec(sc, m, s) for m in ("preset", "clik") for s in (0, 1)]
    serial = run_many(specs, jobs=1)
    parallel = run_many(specs, jobs=2)
    for a, b in zip(serial, parallel, strict=True):
        for key in ("mean_error_m", "convergence_time_s", "terminal_error_m", "max_delta_norm"):
            assert a[key] == b[key]


def test_compare_cli_writes_json_and_figures(tmp_path, capsys):
    from casadi_am.cli import main
    from casadi_am.studies.compare import EFFORT

    out = tmp_path / "cmp"
    js = tmp_path / "cmp.json"
    assert (
        main(
            [
                "compare",
                "--scenario",
                "peg-in-hole",
                "--runs",
                "2",
                "--jobs",
                "2",
                "--json",
                str(js),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    data = json.loads(js.read_text())
    assert set(data["methods"]) == {"preset", "clik", "mpc"}
    for m in data["methods"].values():
        assert set(m["mean_error_m"]) == {"median", "std", "n"}
        assert m["convergence_time_s"]["n"] <= 2
        assert 0 <= m["runs_inside_envelope"] <= 2
        assert all(m[k]["n"] == 2 for k in EFFORT if k.startswith("peak_"))  # effort, per run
        assert 0.0 < m["peak_tilt_deg"]["median"] < 90.0
    pre, clik = data["methods"]["preset"], data["methods"]["clik"]
    assert pre["terminal_residual_m"]["n"] >= 1 and clik["terminal_residual_m"]["n"] == 0
    table = capsys.readouterr().out
    assert "peak base tilt (deg)" in table and "first entry (s)" in table
    assert (out / "compare_error.png").stat().st_size > 5000
    assert (out / "compare_statistics.png").stat().st_size > 5000
    # Per-run rows: which seed of which method did what, in the JSON and in runs.csv.
    rows = data["per_run"]
    assert sorted((r["method"], r["seed"]) for r in rows) == sorted(
        (m, s) for m in ("preset", "clik", "mpc") for s in (0, 1)
    )
    import csv

    with (out / "runs.csv").open() as f:
        table_rows = list(csv.DictReader(f))
    assert len(table_rows) == 6
    assert {"seed", "method", "mean_error_m", "terminal_error_axes_m_x", "crashed"} <= set(
        table_rows[0]
    )
    by_run = {(r["method"], int(r["seed"])): r for r in table_rows}
    for r in rows:
        assert float(by_run[r["method"], r["seed"]]["mean_error_m"]) == r["mean_error_m"]


def test_sweep_tp_cli(tmp_path, capsys):
    from casadi_am.cli import main

    assert (
        main(
            [
                "sweep-tp",
                "--scenario",
                "peg-in-hole",
                "--t-p",
                "3",
                "6",
                "--runs",
                "1",
                "--jobs",
                "2",
                "--json",
                "-",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert set(data["t_p"]) == {"3.0", "6.0"}
    assert (tmp_path / "sweep_tp.png").exists()


@pytest.mark.parametrize("backend", ["c-daqp", "c-osqp"])
def test_mpc_through_its_generated_step_runs_the_python_mpcs_loop(backend):
    """``backend = "c-daqp"`` (or ``"c-osqp"``) runs the MPC's generated C step; the closed
    loop (Python loop and compiled loop) gives the Python MPC's run to the solvers'
    tolerance."""
    import dataclasses

    from casadi_am.controllers.mpc_generated import GeneratedMpcController

    sc = load_scenario("static-point")
    methods = dict(sc.methods)
    methods["mpc"] = {**methods.get("mpc", {}), "horizon": 6}
    sc = dataclasses.replace(sc, methods=methods, duration=4.0)
    sim = Simulator(ROBOT, compiled=True)
    ref = run_scenario(sc, "mpc", simulator=sim)
    for compiled in (False, True):
        run = run_scenario(sc, "mpc", backend=backend, simulator=sim, compiled=compiled)
        err = np.max(np.abs(run.series["e"] - ref.series["e"]))
        assert err < 1e-5, (compiled, err)  # the Python MPC solves to 1e-6, the C step to 1e-10
        assert run.metrics.fallbacks == 0
    al = ReferenceAllocator(ROBOT)
    from casadi_am import TrackingGains

    chosen = make_controller("mpc", al, TrackingGains(), {"backend": backend, "horizon": 6})
    assert isinstance(chosen, GeneratedMpcController)
    with pytest.raises(ConfigurationError, match="takes c-daqp or c-osqp"):
        GeneratedMpcController(al, MpcSettings(backend="c-qrqp"))


def test_generated_mpc_runs_start_cold_whatever_ran_before():
    """A study builds one controller per run and looks its step up once per process; each
    controller has its own workspace, and reset starts the solver's warm start afresh: the
    second run of a reused controller, and a run after another configuration's, are the
    first run's numbers."""
    from casadi_am.controllers.mpc_generated import GeneratedMpcController

    sc = load_scenario("static-point")
    sim = Simulator(ROBOT)
    task, start = sc.task(), sc.start

    def controller(horizon: int = 6) -> GeneratedMpcController:
        al = ReferenceAllocator(ROBOT, sim.limits, dt=sim.settings.dt, centric=sc.centric)
        return GeneratedMpcController(al, MpcSettings(horizon=horizon, backend="c-daqp"))

    first = controller()
    a = sim.run(first, task, start, 2.0, seed=3)
    sim.run(controller(8), task, start, 2.0, seed=4)
    b = sim.run(first, task, start, 2.0, seed=3)  # reused: its reset starts cold
    other = controller()
    c = sim.run(other, task, start, 2.0, seed=3)  # another instance of the same step
    assert first._step is not other._step
    for run in (b, c):
        np.testing.assert_array_equal(run.series["e"], a.series["e"])
