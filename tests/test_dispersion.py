"""How flights differ: the draws, their way into both plants and both loops, and the
nominal runs left as they were."""

from dataclasses import replace

import numpy as np
import pytest

from casadi_am import ConfigurationError, PlatformParameters
from casadi_am.cli.main import main
from casadi_am.sim import Simulator, load_scenario
from casadi_am.sim.dispersion import TRUNCATION, Dispersion
from casadi_am.sim.disturbances import disturbed_settings
from casadi_am.sim.flight_controller import FlightControllerGains
from casadi_am.sim.plant import PLANT_PARAMETERS, ServoParameters
from casadi_am.sim.plant_base import PlantInput
from casadi_am.sim.plants import make_plant
from casadi_am.sim.runner import default_robot, run_scenario
from casadi_am.sim.settings import SimulationSettings
from casadi_am.studies.parallel import Execution

SC = load_scenario("static-point")
ZERO = Dispersion(**dict.fromkeys(Dispersion().spreads(), 0.0))


@pytest.fixture(scope="module")
def sim():
    return Simulator(default_robot(), compiled=True)


def test_a_seed_draws_one_flight_and_other_seeds_others():
    d = Dispersion()
    a, b, c = d.draw(4), d.draw(4), d.draw(5)
    for f in ("position", "attitude", "velocity", "params", "bias"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert not np.array_equal(a.params, c.params)
    # A mission's legs fly one vehicle: a dispersion with its own seed draws that flight.
    np.testing.assert_array_equal(replace(d, seed=4).draw(123).params, a.params)


def test_the_draws_have_the_stated_spreads_truncated_at_three():
    d = Dispersion()
    params = np.array([d.draw(s).params for s in range(3000)])
    spreads = {"mass": d.mass, "inertia_x": d.inertia, "motor_constant": d.motor_constant}
    for name, spread in spreads.items():
        col = params[:, PLANT_PARAMETERS.index(name)]
        assert abs(col.std() / spread - 1.0) < 0.06, name
        assert np.abs(col).max() <= TRUNCATION * spread + 1e-15
    bias = np.array([d.draw(s).bias for s in range(300)])
    # One position sensor: the same bias on every position measured.
    np.testing.assert_array_equal(bias[:, 0], bias[:, 4])
    np.testing.assert_array_equal(bias[:, 2], bias[:, 6])


def test_zero_spreads_give_the_nominal_run_to_the_bit(sim):
    """The dispersion's path with nothing drawn (identity attitude, zero offsets and
    parameters) is the nominal run: the plumbing itself changes no number."""
    nominal = run_scenario(SC, "preset", 2, simulator=sim, compiled=True)
    zero = sim.with_settings(SimulationSettings(dispersion=ZERO))
    again = run_scenario(SC, "preset", 2, simulator=zero, compiled=True)
    np.testing.assert_array_equal(nominal.series["e"], again.series["e"])


def test_the_dispersion_leaves_the_seed_noise_and_adds_the_flight(sim):
    task = SC.task()
    plain = sim.prepare(task, SC.start, 2.0, 7)
    drawn = sim.with_settings(SimulationSettings(dispersion=Dispersion())).prepare(
        task, SC.start, 2.0, 7
    )
    flight = Dispersion().draw(7)
    np.testing.assert_array_equal(drawn[3], plain[3] + flight.bias[None])  # noise + biases
    np.testing.assert_array_equal(drawn[5].params, flight.params)
    assert plain[5] is None  # the nominal vehicle
    assert not np.array_equal(drawn[2], plain[2])  # another hover


def test_a_run_records_its_flight_and_a_mission_flies_one_vehicle(sim):
    """The summary names what was drawn (the rows of runs.csv as ``flight_<name>``); the
    carry after a grasp flies the grasp's vehicle, from its state, with no hover drawn."""
    from casadi_am.sim.runner import run_grasp_and_carry
    from casadi_am.studies.compare import run_row

    drawn = sim.with_settings(SimulationSettings(dispersion=Dispersion()))
    run = run_scenario(SC, "preset", 5, simulator=drawn, compiled=True)
    record = run.summary()["flight"]
    assert record["mass"] == Dispersion().draw(5).params[0]
    assert run_row(run.summary())["flight_motor_time_constant"] == record["motor_time_constant"]
    assert run_scenario(SC, "preset", 5, simulator=sim, compiled=True).summary()["flight"] is None
    mission = run_grasp_and_carry("aerial-grasping", "preset", 5, simulator=drawn, compiled=True)
    np.testing.assert_array_equal(mission.grasp.flight.params, mission.carry.flight.params)
    np.testing.assert_array_equal(mission.grasp.flight.bias, mission.carry.flight.bias)
    assert not np.any(mission.carry.flight.position) and np.any(mission.grasp.flight.position)


@pytest.mark.parametrize("plant", ["casadi", "mujoco"])
def test_the_true_vehicle_hovers_where_its_trimmed_start_says(plant):
    """A heavier vehicle with weaker motors, trimmed at the start (motors at the command
    that holds its true weight, the flight controller's integrator holding the rest): it
    stays put, so both plants carry the parameters the draw gave."""
    robot, plat = default_robot(), PlatformParameters()
    p = make_plant(plant, robot, plat, ServoParameters(), FlightControllerGains(), 0.01, 5)
    params = np.zeros(len(PLANT_PARAMETERS))
    params[PLANT_PARAMETERS.index("mass")] = 0.06
    params[PLANT_PARAMETERS.index("motor_constant")] = -0.05
    params[PLANT_PARAMETERS.index("arm_mass")] = 0.1
    theta = robot.arm.servos_from_joints(robot.arm.ik(robot.arm.centre()))
    p_B = np.array([0.0, 0.0, -2.0])
    x = p.initial_state(p_B, theta, 0.0, params)
    z = np.zeros(3)
    u = PlantInput(p_B, z, z, 0.0, theta, z, z, z, z, 0.0, params)
    for _ in range(200):
        x = p.step(x, u)
    assert np.linalg.norm(p.outputs(x).p_B - p_B) < 2e-3
    # Untrimmed (the nominal start) the same vehicle sags before the integrator catches up.
    x = p.initial_state(p_B, theta, 0.0)
    for _ in range(50):
        x = p.step(x, u)
    assert p.outputs(x).p_B[2] - p_B[2] > 5e-3


def test_a_dispersed_run_is_the_same_on_both_loops(sim):
    drawn = SimulationSettings(dispersion=Dispersion())
    py = run_scenario(SC, "preset", 3, simulator=Simulator(default_robot(), settings=drawn))
    c = run_scenario(SC, "preset", 3, simulator=sim.with_settings(drawn), compiled=True)
    assert np.abs(py.series["e"] - c.series["e"]).max() < 1e-9


def test_the_studies_and_the_robustness_grid_take_the_dispersion():
    s = disturbed_settings(SimulationSettings(), {"dispersion": 2.0})
    assert s.dispersion is not None and s.dispersion.mass == 2 * Dispersion().mass
    assert disturbed_settings(SimulationSettings(), {"dispersion": 0.0}).dispersion is None
    assert Execution(dispersion=1.0).dispersion == 1.0


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Dispersion(mass=-0.01), "expected a spread >= 0"),
        (lambda: Dispersion(motor_time_constant=0.4), "below 0.33"),
        (lambda: Dispersion().scaled(-1.0), "expected a number >= 0"),
        (lambda: Dispersion().scaled(3.0), "below 0.33"),
        (lambda: Execution(dispersion=float("nan")), "expected a number >= 0"),
    ],
)
def test_a_bad_dispersion_says_what_it_takes(make, match):
    with pytest.raises(ConfigurationError, match=match):
        make()


def test_the_studies_draw_the_flights_by_default_and_nominal_says_not():
    from casadi_am.cli.main import build_parser
    from casadi_am.sim.dispersion import STUDY_SCALE

    assert STUDY_SCALE == 1.0 and Execution().dispersion == STUDY_SCALE
    parser = build_parser()
    studies = [[c] for c in ("compare", "sweep-tp", "tune", "carry", "soundness", "pareto")]
    for argv in [*studies, ["reproduce", "--out", "o"], ["robustness", "--x", "wind"]]:
        assert parser.parse_args(argv).dispersion == STUDY_SCALE, argv
        assert parser.parse_args([*argv, "--nominal"]).dispersion == 0.0, argv
    assert parser.parse_args(["simulate"]).dispersion == 0.0  # one run: nominal unless asked
    with pytest.raises(SystemExit):  # one or the other
        parser.parse_args(["compare", "--nominal", "--dispersion", "1"])


def test_the_cli_refuses_a_negative_dispersion_before_any_run(capsys):
    assert main(["compare", "--runs", "1", "--dispersion", "-1"]) == 2
    assert "dispersion" in capsys.readouterr().err


def test_simulate_draws_the_flight_of_its_seed(capsys):
    import json

    argv = ["simulate", "--seed", "1", "--compiled", "--json", "-"]
    assert main(argv) == 0
    nominal = json.loads(capsys.readouterr().out)
    assert main([*argv, "--dispersion", "1"]) == 0
    drawn = json.loads(capsys.readouterr().out)
    assert drawn["mean_error_m"] != nominal["mean_error_m"]
    assert main([*argv, "--dispersion", "1"]) == 0  # the same seed, the same flight
    assert json.loads(capsys.readouterr().out)["mean_error_m"] == drawn["mean_error_m"]
