"""A scenario's own vehicle: the ``[robot]``, ``[platform]``, ``[limits]``, ``[servo]`` and
``[flight_controller]`` tables (casadi_am/sim/vehicle.py)."""

from pathlib import Path

import numpy as np
import pytest

from casadi_am import ConfigurationError, Simulator, default_robot, run_scenario
from casadi_am.cli import main
from casadi_am.sim.scenario import load_scenario
from casadi_am.studies.parallel import RunSpec, run_one

from .factories import static_point_with

EXAMPLE = Path(__file__).parents[1] / "examples" / "small-quad.toml"


def _envelope(sc):
    return {"t_p": sc.t_p, "rho0": list(sc.rho0), "rho_inf": list(sc.rho_inf)}


def test_without_tables_the_default_robot_flies():
    sc = load_scenario("static-point")
    assert sc.vehicle.key == "" and sc.vehicle.robot.arm.linkage is not None
    # Simulator()'s default robot is default_robot(): the four-bar linkages included.
    assert Simulator().robot.arm.linkage == default_robot().arm.linkage


def test_the_second_robot_is_read_and_flown():
    sc = load_scenario(EXAMPLE)
    v = sc.vehicle
    assert v.robot.arm.linkage is None and v.robot.arm.geometry.upper_arm == 0.08
    assert v.platform.quad_mass == 1.6 and v.platform.inertia_diag == (0.02, 0.02, 0.04)
    np.testing.assert_array_equal(v.limits.arm_upper, [0.05, 0.05, 0.19])
    np.testing.assert_array_equal(v.limits.arm_velocity, [0.4, 0.4, 0.4])  # broadcast
    np.testing.assert_array_equal(v.robot.p_C_B, [0.0, 0.0, 0.05])
    res = run_scenario(sc, "preset", seed=0)
    assert not res.crashed and res.metrics.envelope_violation_steps == 0
    # The same task on the default vehicle is another flight (the effector's error is the
    # preset trajectory's in both, to 4e-5 m on the mean: the base and the arm share it
    # differently).
    same_task = {k: list(getattr(sc, k)) for k in ("start", "target")}
    default = run_scenario(static_point_with(**same_task, envelope=_envelope(sc)), "preset", 0)
    assert np.max(np.abs(default.series["p_B"] - res.series["p_B"])) > 1e-2


def test_a_limit_is_one_number_for_every_axis_or_three():
    v = static_point_with(limits={"arm_velocity": [0.3, 0.3, 0.2], "base_velocity": 1.2}).vehicle
    np.testing.assert_array_equal(v.limits.arm_velocity, [0.3, 0.3, 0.2])
    np.testing.assert_array_equal(v.limits.base_velocity, [1.2, 1.2, 1.2])
    with pytest.raises(ConfigurationError, match=r"expected a finite number \(every axis\)"):
        static_point_with(limits={"arm_velocity": [0.3, 0.3]})


def test_studies_fly_each_scenario_s_own_vehicle_in_one_process():
    """run_one keeps a simulator per vehicle: two specs in one process, two vehicles."""
    mine, shipped = load_scenario(EXAMPLE), load_scenario("static-point")
    a = run_one(RunSpec(mine, "preset", 0))
    b = run_one(RunSpec(shipped, "preset", 0))
    c = run_one(RunSpec(mine, "preset", 0))
    assert a["mean_error_m"] == c["mean_error_m"] != b["mean_error_m"]


@pytest.mark.parametrize(
    ("tables", "message"),
    [
        ({"platform": {"mass": 2.0}}, "mine.toml [platform]: unknown key 'mass'; known keys:"),
        ({"platform": {"quad_mass": -1.0}}, "[platform]: quad_mass = -1.0: expected a finite"),
        ({"platform": {"quad_mass": "heavy"}}, "quad_mass = 'heavy': expected a finite number"),
        ({"platform": {"max_thrust_per_motor": 5.0}}, "it cannot hover"),
        ({"platform": {"inertia_diag": [0.1, 0.1]}}, "expected a list of 3 finite numbers"),
        ({"robot": {"delta": {"forearm": -0.2}}}, "[robot.delta]: forearm = -0.2 m"),
        ({"robot": {"four_bar": 3}}, "four_bar = 3: expected a table ([robot.four_bar]) or false"),
        ({"robot": {"arm": {}}}, "[robot]: unknown key 'arm'"),
        ({"limits": {"base_velocity": [1.0, 1.0, -1.0]}}, "mine.toml [limits]:"),
        ({"limits": {"arm_upper": [0.3, 0.3, 0.4]}}, "mine.toml [limits]:"),
        ({"servo": {"rate_limit": 0.0}}, "[servo]: servo rate_limit = 0.0"),
        ({"flight_controller": {"tilt": 0.5}}, "[flight_controller]: unknown key 'tilt'"),
        ({"platform": 3}, "mine.toml [platform]: expected a table"),
    ],
)
def test_a_bad_vehicle_names_file_table_and_key(tables, message):
    with pytest.raises(ConfigurationError) as err:
        static_point_with(**tables)
    assert message in str(err.value)


def test_the_cli_flies_the_second_robot(capsys):
    assert main(["simulate", "--scenario", str(EXAMPLE)]) == 0
    assert "envelope violations (steps)" in capsys.readouterr().out
    argv = ["compare", "--scenario", str(EXAMPLE), "--runs", "1", "--methods", "preset"]
    assert main([*argv, "--jobs", "1"]) == 0


def test_a_bad_vehicle_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(EXAMPLE.read_text().replace("quad_mass = 1.6", "quad_mass = 0"))
    assert main(["simulate", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad} [platform]: quad_mass = 0.0" in err and len(err.strip().splitlines()) == 1


def test_codegen_generates_and_checks_the_second_robot(tmp_path):
    """``codegen --scenario FILE``: the step of that vehicle (another model than the default
    robot's), checked against its model and flown in its closed loop."""
    import json

    out = tmp_path / "json"
    argv = ["codegen", "--target", "allocator", "--check", "--json", str(out)]
    assert main([*argv, "--scenario", str(EXAMPLE), "--out", str(tmp_path / "mine")]) == 0
    mine = json.loads(out.read_text())
    assert main([*argv, "--out", str(tmp_path / "default")]) == 0
    default = json.loads(out.read_text())
    assert mine["passed"] and mine["scenario"] == str(EXAMPLE)
    assert list(mine["max_abs_diff_closed_loop"]) == [str(EXAMPLE)]
    assert mine["model_hash"] != default["model_hash"] and default["scenario"] is None


def test_two_vehicles_compiled_in_one_process_keep_their_own_plants():
    """Every compiled plant's library was ``libcam_plant.so`` with a ``plant_step``: after a
    compiled study of the second robot, a compiled loop of the default robot in the same
    process linked the second robot's plant (its errors 0.12 m from the Python path's). Each
    plant's library and symbols now carry a hash of its model."""
    from casadi_am.studies.parallel import Execution, run_many

    run_many([RunSpec(load_scenario(EXAMPLE), "preset", 0)], Execution(jobs=1, compiled=True))
    shipped = load_scenario("static-point")
    a = run_scenario(shipped, "preset", 7, simulator=Simulator(default_robot()))
    b = run_scenario(
        shipped, "preset", 7, simulator=Simulator(default_robot(), compiled=True), compiled=True
    )
    np.testing.assert_allclose(b.series["e"], a.series["e"], atol=1e-9, rtol=0)


def test_a_vehicle_s_capacity_is_its_own_limits_on_the_plant_asked():
    """``Vehicle.capacity``: the scenario's own ``[limits]`` reach the designer (where the
    default vehicle's would have), and an unknown plant is named."""
    from dataclasses import asdict

    from casadi_am.exceptions import UnknownPlantError
    from casadi_am.sim.plants import plant_capacity

    own = static_point_with(limits={"base_acceleration": 2.5}).vehicle
    default = load_scenario("static-point").vehicle
    assert own.capacity().base_acceleration[0] > default.capacity().base_acceleration[0]
    np.testing.assert_equal(asdict(default.capacity("mujoco")), asdict(plant_capacity("mujoco")))
    with pytest.raises(UnknownPlantError):
        own.capacity("gazebo")
