import json
import tomllib
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from casadi_am import ConfigurationError, PlatformParameters, UnreachableError
from casadi_am.allocation import ReferenceAllocator
from casadi_am.controllers import Measurement, PresetController
from casadi_am.fastfn import FastFunction
from casadi_am.sim import BUILT_IN, Simulator, load_scenario
from casadi_am.sim.flight_controller import FlightControllerGains
from casadi_am.sim.plant import (
    K_ARM,
    K_INERTIA,
    K_MASS,
    NU,
    PLANT_PARAMETERS,
    U_MP,
    U_PAR,
    U_PD,
    U_TH,
    U_WIND,
    X_P,
    X_Q,
    X_T,
    X_TH,
    X_THD,
    X_V,
    X_W,
    ServoParameters,
    arm_offset_rates,
    hover_state,
    plant_ode,
    plant_step_function,
)
from casadi_am.sim.runner import default_robot, run_scenario

from .factories import STATIC_POINT_FILE, static_point_with

ROBOT = default_robot()
PLAT = PlatformParameters()
STEP = FastFunction(
    plant_step_function(ROBOT, PLAT, ServoParameters(), FlightControllerGains(), 0.01, 5).expand()
)
THETA0 = ROBOT.arm.servos_from_joints(ROBOT.arm.ik(np.array([0.0, 0.0, 0.24])))


@pytest.fixture(scope="module")
def sim():
    return Simulator(ROBOT)


def _hover(p=(0.0, 0.0, -2.4)):
    x = hover_state(PLAT, np.array(p), THETA0)
    u = np.zeros(NU)
    u[U_PD] = p
    u[U_TH] = THETA0
    return x, u


def test_hover_equilibrium_holds_with_no_command():
    x, u = _hover()
    x0 = x.copy()
    for _ in range(500):
        x = STEP(x, u)[0]
    assert np.linalg.norm(x[X_P] - x0[X_P]) < 1e-3
    assert np.linalg.norm(x[X_V]) < 1e-3


def test_flight_controller_step_settles_without_steady_error():
    x, u = _hover()
    u[U_PD] = [1.0, 0.0, -2.4]
    traj = []
    for _ in range(1500):
        x = STEP(x, u)[0]
        traj.append(x[X_P].copy())
    traj = np.array(traj)
    assert traj[:, 0].max() < 1.25  # overshoot bounded
    assert np.max(np.abs(traj[-300:] - [1.0, 0.0, -2.4])) < 0.01  # last 3 s


def test_arm_reaction_pushes_the_base_the_other_way():
    """Swinging the arm's effector towards +x pushes the base towards -x at first."""
    x, u = _hover()
    target = ROBOT.arm.servos_from_joints(ROBOT.arm.ik(np.array([0.08, 0.0, 0.24])))
    u[U_TH] = target
    xs = [x]
    for _ in range(15):
        xs.append(STEP(xs[-1], u)[0])
    v_x = np.array([s[X_V][0] for s in xs])
    assert v_x[5] < 0.0 and v_x.min() < -1e-3


def test_the_frame_and_the_arm_conserve_momentum_when_no_force_acts():
    """With no thrust and no drag (the air moving with the base), the pair of the frame and
    the lumped arm and payload falls at ``g`` and keeps its angular momentum about its common
    centre of mass, however the arm and the attitude move; with the true vehicle's drawn
    parameters too. The plant before (which left out ``omega_dot x r`` in the translation)
    missed both by metres per second squared."""
    x_s, u_s, xdot = plant_ode(ROBOT, PLAT, ServoParameters(), FlightControllerGains())
    ode = ca.Function("ode", [x_s, u_s], [xdot])
    th, thd, thdd = (ca.SX.sym(n, 3) for n in ("th", "thd", "thdd"))
    arm = ca.Function("arm", [th, thd, thdd], list(arm_offset_rates(ROBOT, th, thd, thdd)))
    rng = np.random.default_rng(7)
    g = np.array([0.0, 0.0, PLAT.gravity])
    for payload in (0.0, 0.5):
        for _ in range(5):
            params = 0.1 * rng.standard_normal(len(PLANT_PARAMETERS))
            x = hover_state(PLAT, np.zeros(3), THETA0, payload, FlightControllerGains(), params)
            quat = rng.standard_normal(4)
            x[X_Q] = quat / np.linalg.norm(quat)
            x[X_W] = rng.standard_normal(3)
            x[X_V] = rng.standard_normal(3)
            x[X_T] = 0.0
            x[X_THD] = 2.0 * rng.standard_normal(3)
            u = np.zeros(NU)
            u[U_TH] = x[X_TH] + 0.3 * rng.standard_normal(3)
            u[U_WIND] = x[X_V]
            u[U_MP] = payload
            u[U_PAR] = params
            xd = np.asarray(ode(x, u)).ravel()
            w, w_dot, a_B = x[X_W], xd[X_W], xd[X_V]
            R = Rotation.from_quat(x[X_Q], scalar_first=True).as_matrix()
            r0, r1, r2 = (np.asarray(v).ravel() for v in arm(x[X_TH], x[X_THD], xd[X_THD]))
            k = 1.0 + params
            m_a = PLAT.arm_moving_mass * k[K_ARM] + payload
            m_b = (PLAT.quad_mass + PLAT.arm_base_mass) * k[K_MASS]
            m, mu = m_a + m_b, m_a * m_b / (m_a + m_b)
            J_b = np.diag(PLAT.inertia_diag) * k[K_INERTIA]
            rel = r2 + 2 * np.cross(w, r1) + np.cross(w_dot, r0) + np.cross(w, np.cross(w, r0))
            rel = R @ rel  # the effector's acceleration relative to the base, inertial
            np.testing.assert_allclose(a_B + m_a / m * rel, g, atol=1e-9)
            dL = R @ (J_b @ w_dot + np.cross(w, J_b @ w)) + mu * np.cross(R @ r0, rel)
            np.testing.assert_allclose(dL, 0.0, atol=1e-9)


def test_the_plants_shared_subexpressions_give_the_same_bits(sim):
    """The simulator's plant step (repeated subexpressions computed once) equals the plain
    expansion to the last bit, in fewer instructions."""
    plain = STEP.fn
    shared = sim.plant.step_function
    assert shared.n_instructions() < 0.9 * plain.n_instructions()
    fast = FastFunction(shared)
    rng = np.random.default_rng(4)
    x0, u0 = _hover()
    for _ in range(50):
        x = x0 + 0.05 * rng.standard_normal(x0.size)
        u = u0 + 0.1 * rng.standard_normal(NU)
        u[-1] = abs(u[-1])  # a payload is a mass
        assert np.array_equal(fast(x, u)[0], STEP(x, u)[0])


@pytest.mark.parametrize("name", BUILT_IN)
def test_experiments_converge_by_the_preset_time(sim, name):
    """Preset method, Lemma-1 c: convergence by t_p and an error within ||rho_inf|| at the end.

    Theorem 1's assumption does not hold in this plant: the measured ||Delta|| is far above
    its delta_E (the envelope is checked by the tests below and by the 21-run studies).
    """
    sc = load_scenario(name)
    res = run_scenario(sc, simulator=sim)
    m = res.metrics
    assert m.convergence_time_s is not None
    assert m.convergence_time_s <= sc.t_p + 0.5
    assert m.final_error_m < np.linalg.norm(sc.rho_inf)
    assert m.fallbacks == 0
    # Theorem 1's assumption (||Delta|| <= delta_E), measured not to hold: the peak is about
    # ten times delta_E (peg-in-hole 9.9 since its rho0_y is 0.15 m), so five times is the
    # bound that says "far above" for all three.
    assert m.max_delta_norm > 5 * sc.gains.delta_E


@pytest.mark.parametrize("name", ["static-point", "aerial-grasping"])
def test_envelope_holds_in_the_closed_loop(sim, name):
    """The method's promise in the honest plant, one seed: the error inside its envelope at
    every step (the 21-run figures are the studies', not the unit tests')."""
    res = run_scenario(load_scenario(name), simulator=sim)
    assert res.metrics.envelope_violation_steps == 0
    assert res.metrics.worst_envelope_ratio < 1.0


def test_base_reference_stays_within_its_band_in_a_run(sim):
    from casadi_am.allocation.update import EffectorCentric

    res = run_scenario(load_scenario("static-point"), simulator=sim)
    band = np.asarray(EffectorCentric().base_band)
    gap = np.abs(res.series["p_B_d"] - res.series["p_B"])  # against the measured base
    assert np.all(gap <= band + 1e-12)


@pytest.mark.parametrize("method", ["preset", "clik", "mpc"])
def test_delta_decomposition_is_exact(sim, method):
    """The six sources add up to the measured Delta at every step, for every method that
    allocates; the preset method also gets each source's share of z."""
    from casadi_am.sim.delta import DELTA_SOURCES, LAW_TERMS

    res = run_scenario(load_scenario("peg-in-hole"), method, simulator=sim)
    total = sum(res.series[f"delta_{n}"] for n in DELTA_SOURCES)
    np.testing.assert_allclose(total, res.series["delta"], atol=1e-9)
    summary = res.summary()["delta_sources"]
    law = set(LAW_TERMS) if method == "preset" else set()
    assert set(summary) == {*DELTA_SOURCES, "total", *law}
    assert summary["total"]["mean_m_s"] > 0
    has_shares = "z_peak_m" in summary["total"]
    assert has_shares == (method == "preset")
    names, _ = res.csv_columns()
    assert "delta_base_x [m/s]" in names and ("z_share_rotation_z [m]" in names) == has_shares


def test_envelope_holds_on_an_ideal_plant():
    """When the plant follows the references exactly (Delta ~ 0), the preset method with
    the allocator's limits keeps |e| < rho at every step of the static-point task."""
    sc = load_scenario("static-point")
    al = ReferenceAllocator(ROBOT, dt=0.01, backend="daqp", rotation_compensation=False)
    ctrl = PresetController(al, sc.gains)
    arm_c = 0.5 * (al.limits.arm_lower + al.limits.arm_upper)
    p_B = sc.start - (arm_c + ROBOT.p_C_B)
    q = ROBOT.arm.ik(arm_c)
    R, w = np.eye(3), np.zeros(3)
    task = sc.task()
    from casadi_am import Envelope

    env = Envelope.design(task.rho0, task.rho_inf, task.t_p)
    worst = 0.0
    for k in range(1200):
        p_E = ROBOT.end_effector(p_B, R, q)
        meas = Measurement(k * 0.01, p_E, p_B, R, w, q)
        if k == 0:
            ctrl.reset(task, meas)
        cmd = ctrl.step(meas)
        p_B, q = cmd.p_B_d, cmd.q_d
        e = ROBOT.end_effector(p_B, R, q) - task.target
        worst = max(worst, float(np.max(np.abs(e) / env.rho((k + 1) * 0.01))))
    assert worst < 1.0


def test_same_seed_same_run(sim):
    sc = load_scenario("peg-in-hole")
    a = run_scenario(sc, seed=3, simulator=sim)
    b = run_scenario(sc, seed=3, simulator=sim)
    for key in ("p_E", "p_B", "q", "delta"):
        np.testing.assert_array_equal(a.series[key], b.series[key])
    c = run_scenario(sc, seed=4, simulator=sim)
    assert not np.array_equal(a.series["p_E"], c.series["p_E"])


def test_unreachable_target_fails_before_the_run(sim):
    from dataclasses import replace

    sc = replace(load_scenario("static-point"), target=np.array([0.0, 0.0, 2.0]))
    with pytest.raises(UnreachableError, match="target"):
        run_scenario(sc, simulator=sim)


def test_paper_c_warns_and_is_reported(sim):
    res = run_scenario(load_scenario("static-point"), use_paper_c=True, simulator=sim)
    assert any("breaks Lemma 1" in w for w in res.warnings)


def test_scenario_files():
    for name in BUILT_IN:
        sc = load_scenario(name)
        assert sc.duration > sc.t_p + 5.0
        assert sc.paper_c is not None
    peg = load_scenario("peg-in-hole")
    assert peg.rho0[1] == pytest.approx(0.15)  # widened, see the file
    with pytest.raises(ConfigurationError, match="built-in"):
        load_scenario("no-such-scenario")


def test_user_scenario_file(tmp_path, sim):
    path = tmp_path / "mine.toml"
    path.write_text(
        'name = "mine"\nstart = [0.0, 0.0, -2.1]\ntarget = [0.05, 0.0, -2.0]\nduration = 8.0\n'
        "[envelope]\nt_p = 3.0\nrho0 = [0.2, 0.2, 0.3]\nrho_inf = [0.02, 0.02, 0.02]\n"
    )
    sc = load_scenario(path)
    assert sc.rotation_compensation is False
    res = run_scenario(sc, simulator=sim)
    assert res.metrics.convergence_time_s is not None
    assert res.metrics.convergence_time_s <= sc.t_p
    assert res.metrics.final_error_m < 0.01
    bad = tmp_path / "bad.toml"
    bad.write_text("start = [0, 0]\nduration = 10.0\n[envelope]\nt_p = 1\n")
    with pytest.raises(ConfigurationError, match="start"):
        load_scenario(bad)


def _small_scenario(path, extra: str = ""):
    """A short scenario file (a 5 cm move, t_p = 3 s) with ``extra`` TOML appended."""
    path.write_text(
        "start = [0.0, 0.0, -2.1]\ntarget = [0.05, 0.0, -2.0]\nduration = 8.0\n"
        "[envelope]\nt_p = 3.0\nrho0 = [0.2, 0.2, 0.3]\nrho_inf = [0.02, 0.02, 0.02]\n" + extra
    )
    return path


def test_rotation_compensation_oscillates_in_this_plant(sim):
    """The finding behind the scenarios' default, kept as a test so that it is re-checked:
    with the paper's rotation term (given to the arm alone) the static-point run is far
    worse than without it (docs/paper.md: through the base's acceleration feed-forward)."""
    sc = load_scenario("static-point")
    with_term = run_scenario(sc, simulator=sim, rotation_compensation=True).metrics
    without = run_scenario(sc, simulator=sim).metrics
    assert without.convergence_time_s is not None
    assert with_term.mean_error_m > 1.2 * without.mean_error_m


def test_simulate_cli_writes_outputs(tmp_path, capsys):
    from casadi_am.cli import main

    out = tmp_path / "run"
    assert main(["simulate", "--scenario", "peg-in-hole", "--json", "-", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "scenario",
        "method",
        "seed",
        "mean_error_m",
        "convergence_time_s",
        "terminal_error_m",
        "envelope_violation_steps",
        "worst_envelope_ratio",
        "fallbacks",
        "max_delta_norm",
        "sim_time_s",
        "wall_time_s",
    ):
        assert key in data
    for name in ("timeseries.csv", "trajectory.png", "errors.png", "references.png"):
        assert (out / name).stat().st_size > 1000
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],p_E_x [m],")
    assert "q_1 [rad]" in header and "roll [rad]" in header and "q_x" not in header
    assert "v_B_z [m/s]" in header and "sdot_arm_x [m/s]" in header
    assert "thrust_1 [N]" in header and "thrust_4 [N]" in header


@pytest.mark.parametrize("plant", ["casadi", "mujoco"])
def test_the_rotors_thrusts_are_recorded_on_every_path(plant):
    """``thrust`` (n, 4) [N]: the hover thrust at the start, within the motors' range
    throughout, and the compiled loop's the Python path's to rounding."""
    p = PlatformParameters()
    res = run_scenario("static-point", "preset", 0, plant=plant)
    th = res.series["thrust"]
    assert th.shape == (len(res.series["t"]), 4)
    np.testing.assert_allclose(th[0], p.total_mass * p.gravity / 4, rtol=1e-12)
    assert np.all((th >= 0) & (th <= p.max_thrust_per_motor)) and np.ptp(th[:200]) > 0.5
    if plant == "casadi":
        compiled = run_scenario("static-point", "preset", 0, compiled=True)
        np.testing.assert_allclose(compiled.series["thrust"], th, atol=1e-9)


def test_demo_writes_summary(tmp_path):
    from casadi_am.cli import main

    assert main(["demo", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [r["method"] for r in summary["runs"]] == ["preset", "clik", "mpc"]
    assert all(r["convergence_time_s"] is not None for r in summary["runs"])
    assert (tmp_path / "mpc_errors.png").exists()


def test_metrics_table_shows_its_units():
    """Rich reads "[m]" as markup and drops it; the labels must reach the terminal."""
    from rich.console import Console

    from casadi_am.report import metrics_table

    console = Console(record=True, width=120)
    console.print(metrics_table([{"method": "preset", "mean_error_m": 0.1}], title="t"))
    text = console.export_text()
    assert "mean error (m)" in text and "max ||Delta|| (m/s)" in text


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ("[methods.clik]\nKpp = 2.0", r"\[methods.clik\]: unknown key 'Kpp'; known keys: Kd, Kp"),
        ("[methods.mpc]\nhorizon = 2.5", r"horizon = 2.5: expected a int"),
        ('[methods.mpc]\ntracking_weight = "0.03"', "tracking_weight = '0.03': expected a float"),
        ("[methods.mpc]\nhorizon = true", "horizon = True: expected a int"),
        ("[methods.clk]\nKp = 2.0", "unknown method 'clk'; available methods: preset"),
        ("[methods.preset]\nK = 2.0", "takes no options"),
        ("[methods.clik]\nKp = -1.0", "Kp must be positive"),
    ],
)
def test_method_tables_are_validated(tmp_path, table, match):
    """A typo in a gain must not run the method with its default gain."""
    path = _small_scenario(tmp_path / "m.toml", f"{table}\n")
    with pytest.raises(ConfigurationError, match=match) as info:
        load_scenario(path)
    assert "m.toml" in str(info.value)


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ('[tuning]\nrule = "fastest"', "rule = 'fastest'; expected one of constrained"),
        ('[tuning]\nrule = "constrained"\n[tuning.constrained.clik]\nKp = 1.0', "unknown key"),
        ("[tuning.unconstrained.clik]\nKpp = 2.0", r"\[tuning.unconstrained\] \[methods.clik\]"),
        ("[tuning.lazy.clik]\nKp = 2.0", "unknown key 'lazy'; known keys: rule, t_p, relaxed"),
        ('[tuning]\nrule = "constrained"\nrelaxed = "clik"', "relaxed = 'clik': expected a list"),
        ("[tuning]\nt_p = 4.0", "unknown key 't_p'"),  # whose t_p? no rule named
        ('[tuning]\nrule = "constrained"\nt_p = -1', "t_p = -1: expected a preset time > 0"),
        ('[tuning]\nrule = "constrained"\nt_p = inf', "t_p = inf: expected a preset time > 0"),
    ],
)
def test_tuning_records_are_validated(tmp_path, table, match):
    """``[tuning]`` names the rule of ``[methods.*]`` and records another rule's gains,
    checked like ``[methods.*]``."""
    path = _small_scenario(tmp_path / "t.toml", f"{table}\n")
    with pytest.raises(ConfigurationError, match=match):
        load_scenario(path)


def test_each_rule_s_gains_are_read_back():
    sc = load_scenario("static-point")
    assert sc.tuning_rule == "constrained" and sc.methods_under("constrained") == sc.methods
    free = sc.methods_under("unconstrained")
    assert set(free) == {"clik", "mpc"} and free != sc.methods
    assert sc.tuned_t_p == {"constrained": 5.0, "unconstrained": 4.0}
    assert sc.tuning_relaxed == ()  # every method's point kept every constraint
    tuning = tomllib.loads(STATIC_POINT_FILE.read_text())["tuning"]
    relaxed = static_point_with(tuning={**tuning, "relaxed": ["clik", "mpc"]})  # as recorded
    assert relaxed.tuning_relaxed == ("clik", "mpc")
    with pytest.raises(ConfigurationError, match="expected one of constrained, unconstrained"):
        sc.methods_under("lazy")
    with pytest.raises(ConfigurationError, match="no settings recorded for the unconstrained"):
        replace(sc, tuned={}).methods_under("unconstrained")


def test_the_gains_table_turns_the_anti_windup_off(tmp_path):
    """``anti_windup = false`` is the paper's law; a string is not a boolean."""
    assert load_scenario(_small_scenario(tmp_path / "a.toml")).gains.anti_windup is True
    off = _small_scenario(tmp_path / "b.toml", "[gains]\nanti_windup = false\n")
    assert load_scenario(off).gains.anti_windup is False
    bad = _small_scenario(tmp_path / "c.toml", '[gains]\nanti_windup = "no"\n')
    with pytest.raises(ConfigurationError, match=r"c.toml \[gains\]: anti_windup = 'no' must be"):
        load_scenario(bad)


def test_built_in_scenarios_are_the_packaged_files():
    from importlib import resources

    files = {
        r.name.removesuffix(".toml")
        for r in resources.files("casadi_am.scenarios").iterdir()
        if r.name.endswith(".toml")
    }
    assert set(BUILT_IN) == files
    assert [load_scenario(n).example for n in BUILT_IN] == [1, 2, 3]


def test_a_plant_behind_the_interface_and_the_on_step_hook(sim):
    """A plant is anything with initial_state/step/outputs: a wrapper around the CasADi
    plant gives the same run as the built-in one, and on_step sees every period."""
    from casadi_am.sim.casadi_plant import CasadiPlant
    from casadi_am.sim.plant_base import Plant

    class Counting(Plant):
        def __init__(self, inner: CasadiPlant) -> None:
            self.inner, self.dt, self.calls = inner, inner.dt, 0

        def initial_state(self, p_B, theta, payload=0.0):
            return self.inner.initial_state(p_B, theta, payload)

        def step(self, x, u):
            self.calls += 1
            return self.inner.step(x, u)

        def outputs(self, x):
            return self.inner.outputs(x)

    assert isinstance(sim.plant, CasadiPlant)
    plant = Counting(sim.plant)
    other = Simulator(ROBOT, plant=plant)
    sc = load_scenario("peg-in-hole")
    seen = []
    res = run_scenario(sc, simulator=other)
    ref = run_scenario(sc, simulator=sim)
    np.testing.assert_array_equal(res.series["p_E"], ref.series["p_E"])
    assert plant.calls == len(res.series["t"])
    al = ReferenceAllocator(ROBOT, dt=0.01)
    sim.run(
        PresetController(al, sc.gains),
        sc.task(),
        sc.start,
        1.0,
        on_step=lambda meas, cmd: seen.append((meas.t, cmd.p_B_d.copy())),
    )
    assert [t for t, _ in seen] == pytest.approx(np.arange(100) * 0.01)
    with pytest.raises(ConfigurationError, match="control period"):
        Simulator(
            ROBOT, plant=plant, settings=__import__("casadi_am").sim.SimulationSettings(dt=0.02)
        )


DATA = __import__("pathlib").Path(__file__).parent / "data"


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("empty.toml", r"empty.toml: missing table \[envelope\]"),
        ("gains_not_a_table.toml", r"\[gains\]: expected a table, got 3"),
        ("unknown_top_level_key.toml", "unknown key 'durration'; known keys: allocation"),
        ("boolean_for_a_number.toml", r"\[envelope\]: t_p = True must be a finite number"),
        ("unknown_gain.toml", r"\[gains\]: unknown key 'Kappa'; known keys: K, Lambda"),
    ],
)
def test_broken_scenario_files(name, match, capsys):
    """Each broken file: a ConfigurationError naming file, table and key, and from the CLI
    one line with exit code 2 (brackets kept: Rich would read them as markup)."""
    from casadi_am.cli import main

    with pytest.raises(ConfigurationError, match=match):
        load_scenario(DATA / name)
    assert main(["simulate", "--scenario", str(DATA / name)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and name in err
    if name == "empty.toml":
        assert "[envelope]" in err


def test_animation_of_a_run(tmp_path, sim):
    """``simulate --animate``: a GIF with one frame per ``stride`` steps, whose legs end at
    the recorded end-effector."""
    from PIL import Image

    from casadi_am.plots import _leg_points, animate_run

    sc = load_scenario("peg-in-hole")
    res = sim.run(
        PresetController(ReferenceAllocator(ROBOT, dt=0.01), sc.gains), sc.task(), sc.start, 1.0
    )
    legs = _leg_points(ROBOT, res.series["p_B"][50], res.series["R_B"][50], res.series["q"][50])
    np.testing.assert_allclose(legs[:, 3], np.tile(res.series["p_E"][50], (3, 1)), atol=2e-4)
    calls = []
    path = animate_run(
        res, tmp_path / "run.gif", robot=ROBOT, stride=20, progress=lambda i, n: calls.append(n)
    )
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == 5
    assert calls and set(calls) == {5}  # a progress line for --animate


@pytest.mark.parametrize("compiled", [False, True])
def test_the_shares_add_up_to_the_true_z(compiled):
    """With the law's terms the shares of ``z`` add up to the true ``z = e - alpha`` at every
    step (to round-off), in a run where every term acts: the sensors' noise and biases, the
    anchor's share (0.5 kg at the effector keeps the base at its band's edge) and the
    observer; on the Python path and the compiled loop alike. Without the law's terms the
    gap was up to 2.7 cm on z in the same kind of run."""
    from casadi_am.sim.delta import DELTA_SOURCES, LAW_TERMS
    from casadi_am.studies.parallel import RunSpec, run_one

    sc = load_scenario("static-point").with_estimation(observer_bandwidth=0.5)
    spec = RunSpec(sc, "preset", 3, compiled=compiled, disturbances={"payload": 0.5})
    s = run_one(replace(spec, keep_result=True))["result"].series
    shares = {n: s[f"z_share_{n}"] for n in (*DELTA_SOURCES, *LAW_TERMS)}
    z = s["e"] - s["alpha"]
    np.testing.assert_allclose(sum(shares.values()), z, rtol=0, atol=1e-11)
    for name in ("sensor", "anchor", "observer"):
        assert np.abs(shares[name]).max() > 1e-4, name  # each term acts in this run (0.1 mm)
    assert np.abs(shares["anti_windup"]).max() == 0  # the request stays within the limit


def test_z_shares_are_the_law_error_dynamics():
    """The filter form of ``z_shares`` equals the forward-Euler recursion it stands for."""
    from casadi_am.sim.delta import z_shares

    rng = np.random.default_rng(3)
    lam, k, dt = np.array([0.2, 0.3, 0.25]), np.array([1.2, 1.0, 1.5]), 0.01
    sources = {"a": rng.standard_normal((400, 3)), "b": rng.standard_normal((400, 3))}
    got = z_shares(sources, lam, k, dt)
    for name, delta in sources.items():
        z, w = np.zeros(3), np.zeros(3)
        for i in range(delta.shape[0]):
            np.testing.assert_allclose(got[name][i], z, atol=1e-12)
            z, w = z + dt * (-lam * z - k * (z + lam * w) + delta[i]), w + dt * z


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            ("[envelope]\nt_p = 5.0", "[envelope]\nt_p = 0.0"),
            r"\[envelope\]: t_p = 0: the preset time",
        ),
        (("rho0 = [2.0, 2.0, 1.2]", "rho0 = [0.1, 2.0, 1.2]"), r"\[envelope\]: rho0 = .* exceed"),
        (("rho_inf = [0.02, 0.02, 0.02]", "rho_inf = [0.0, 0.02, 0.02]"), r"\[envelope\]: rho_inf"),
        (("duration = 15.0", "duration = 2.0"), r"duration = 2 s: expected at least t_p \+ 5 s"),
    ],
)
def test_semantic_scenario_errors_name_the_file(tmp_path, edit, match, capsys):
    """Errors that the file's values (not its syntax) cause are found when it is loaded and
    name the file, as syntax errors do: a run shorter than t_p and its terminal window used
    to be accepted (its convergence and terminal error shown as "-"), the envelope's errors
    came at run time without the file's name. From the CLI: one line, exit 2."""
    from importlib import resources

    from casadi_am.cli import main

    text = resources.files("casadi_am.scenarios").joinpath("static-point.toml").read_text()
    assert edit[0] in text
    path = tmp_path / "mine.toml"
    path.write_text(text.replace(edit[0], edit[1]))
    with pytest.raises(ConfigurationError, match=match) as info:
        load_scenario(path)
    assert str(path) in str(info.value)
    assert main(["simulate", "--scenario", str(path), "--no-figures"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and str(path) in err[0]


def test_run_limits_are_refused_before_any_work(sim):
    """A preset time whose run is longer than an hour (it asked for 1.07 TiB), and a latency
    not shorter than the run, are refused with what would be accepted."""
    sc = load_scenario("static-point")
    with pytest.raises(ConfigurationError, match=r"expected t_p <= 3590 s"):
        sc.task(t_p=1e9)
    with pytest.raises(ConfigurationError, match="at most 3600 s"):
        sim.prepare(sc.task(), sc.start, 4000.0, 0)
    from dataclasses import replace

    slow = sim.with_settings(replace(sim.settings, latency=2000))
    with pytest.raises(ConfigurationError, match="latency = 2000 periods"):
        slow.prepare(sc.task(), sc.start, sc.duration, 0)


def test_run_scenario_takes_a_name_or_says_what_it_takes():
    from casadi_am import run_scenario

    with pytest.raises(ConfigurationError, match="expected a Scenario, a built-in name"):
        run_scenario(42)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="neither a built-in name"):
        run_scenario("no-such-scenario")


def test_a_target_below_the_reachable_volume_says_so(sim):
    """Straight below the start, under the ground: the error names the volume and its
    lowest point, not "too far sideways"."""
    from casadi_am.exceptions import UnreachableError

    with pytest.raises(UnreachableError, match=r"lowest point") as info:
        sim.check_reachable(np.array([0.0, 0.0, 5.0]), "target")
    assert "sideways" not in str(info.value)


def test_a_vehicle_that_falls_is_a_crashed_run(sim):
    """An unmodelled 5 kg payload: the vehicle falls through the floor of its flight volume
    (it used to be a "finite" run, 800 m below ground, with no flag); the run says crashed,
    when, and the summary carries the flag."""
    from dataclasses import replace

    from casadi_am import run_scenario

    heavy = sim.with_settings(replace(sim.settings, payload=5.0))
    res = run_scenario("static-point", simulator=heavy)
    assert res.crashed and res.summary()["crashed"] is True
    assert any("left its flight volume" in w for w in res.warnings)
    assert not run_scenario("static-point", simulator=sim).crashed


def test_a_payload_the_vehicle_cannot_lift_is_refused_before_any_run(sim):
    """Beyond the rotors' full thrust no hover holds it, so the run's start (a hover with the
    integrator holding the weight) does not exist: a typed error, not a falling run."""
    from casadi_am.sim.settings import SimulationSettings

    with pytest.raises(ConfigurationError, match=r"payload = 6 kg: .* cannot hover"):
        sim.with_settings(replace(sim.settings, payload=6.0))
    with pytest.raises(ConfigurationError, match=r"expected a payload below 5\.59 kg"):
        Simulator(settings=SimulationSettings(payload=6.0), plant=sim.plant)
