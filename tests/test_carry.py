"""The grasp-and-carry mission: the ``[carry]`` table, the flying start, the two legs, the
study and its command."""

import json
from dataclasses import replace

import numpy as np
import pytest

from casadi_am import ConfigurationError
from casadi_am.cli.main import main
from casadi_am.sim import Simulator, load_scenario
from casadi_am.sim.carry import Carry, carry_seed
from casadi_am.sim.runner import run_grasp_and_carry, run_scenario
from casadi_am.sim.scenario import parse_scenario
from casadi_am.studies.carry import carry_section, grasp_and_carry

GRASP = load_scenario("aerial-grasping")
FILES = ("timeseries.csv", "timings.csv", "summary.json")


@pytest.fixture(scope="module")
def sim():
    return Simulator(**GRASP.vehicle.simulator_parts(), compiled=True)


@pytest.fixture(scope="module")
def mission(sim):
    """The preset method's mission of seed 0 on the compiled path."""
    return run_grasp_and_carry(GRASP, "preset", 0, simulator=sim, compiled=True)


def _file(**carry):
    """The shipped grasping file's table with ``[carry]`` replaced by ``carry``."""
    import tomllib
    from importlib import resources

    text = resources.files("casadi_am.scenarios").joinpath("aerial-grasping.toml").read_text()
    data = tomllib.loads(text)
    data["carry"] = carry
    return data


def test_the_shipped_grasp_carries_a_third_of_a_kilo_to_its_drop_off():
    c = GRASP.carry
    assert c is not None and c.payload == 0.3 and c.t_p == 10.0 and c.duration == 20.0
    leg = GRASP.carry_leg()
    np.testing.assert_array_equal(leg.start, GRASP.target)
    np.testing.assert_array_equal(leg.target, c.target)
    assert leg.carry is None and leg.gains == GRASP.gains and leg.methods == GRASP.methods
    # The vehicle can fly the carry's schedule (the designer's verdict, before any run).
    assert leg.feasibility().feasible


@pytest.mark.parametrize(
    ("carry", "match"),
    [
        ({"payload": 0.3}, "missing key 'target'"),
        ({"target": [1.0, 0.0, -1.6], "mass": 0.3}, "unknown key 'mass'"),
        ({"target": [1.0, 0.0, -1.6], "payload": -0.1}, "expected a mass >= 0"),
        ({"target": [1.0, 0.0], "payload": 0.3}, "a list of 3 finite numbers"),
        ({"target": [1.0, 0.0, -1.6], "t_p": 10.0, "duration": 12.0}, r"\[carry\]: duration"),
        ({"target": [1.0, 0.0, -1.6], "rho0": [0.5, 0.5, 0.5]}, r"\[carry\]"),
    ],
)
def test_a_bad_carry_table_names_the_key_and_what_it_takes(carry, match):
    with pytest.raises(ConfigurationError, match=match):
        parse_scenario(_file(**carry), "grasp.toml")


def test_a_scenario_without_carry_is_refused_by_name():
    with pytest.raises(ConfigurationError, match="no \\[carry\\] table"):
        run_grasp_and_carry("static-point")


def test_the_grasp_leg_is_the_paper_experiment_and_the_carry_flies_on_from_it(sim, mission):
    """The grasp leg is Example 2's run of the same seed, to the bit; the carry starts where
    the grasp ended (its first effector position is the grasp's final state's), not from a
    hover, and draws its own noise."""
    alone = run_scenario(GRASP, "preset", 0, simulator=sim, compiled=True)
    np.testing.assert_array_equal(alone.series["e"], mission.grasp.series["e"])
    end = sim.plant.outputs(mission.grasp.final_state)
    np.testing.assert_array_equal(mission.carry.series["p_E"][0], end.p_E)
    assert mission.carry.seed == carry_seed(0) != 0
    hover = sim.initial_state(GRASP.target)
    assert np.abs(hover - mission.grasp.final_state).max() > 1e-3  # flying, not re-trimmed


def test_the_preset_method_keeps_both_envelopes_with_the_object_on(mission):
    """The mission's promise for the preset method on the CasADi plant, with the shipped
    0.3 kg: both legs inside, converged, and the carry's terminal error within rho_inf."""
    assert mission.inside and not mission.grasp.crashed and not mission.carry.crashed
    carry = mission.carry.metrics
    assert carry.convergence_time_s is not None and carry.convergence_time_s < GRASP.carry.t_p
    assert carry.terminal_error_m < np.linalg.norm(GRASP.carry.rho_inf)


def test_the_object_weighs_on_the_carry_alone(sim, mission):
    """The payload reaches the plant at the grasp: the grasp leg is the same without it,
    the carry leg is not (the base sags under the weight the flight controller does not
    know: the vertical base part of Delta grows)."""
    light = replace(GRASP, carry=replace(GRASP.carry, payload=0.0))
    empty = run_grasp_and_carry(light, "preset", 0, simulator=sim, compiled=True)
    np.testing.assert_array_equal(empty.grasp.series["e"], mission.grasp.series["e"])
    sag = [np.abs(m.carry.series["delta_base"][:, 2]).mean() for m in (empty, mission)]
    assert sag[1] > 1.2 * sag[0]


def test_a_mission_gives_the_same_legs_on_the_python_and_compiled_loops(mission):
    py = run_grasp_and_carry(GRASP, "preset", 0)
    for leg in ("grasp", "carry"):
        a, b = getattr(py, leg).series["e"], getattr(mission, leg).series["e"]
        assert np.abs(a - b).max() < 1e-9


def test_a_start_that_is_not_a_plant_state_is_refused(sim):
    task, start = GRASP.task(), np.zeros(7)
    with pytest.raises(ConfigurationError, match="not a state of the casadi plant"):
        sim.prepare(task, start, 1.0, 0)
    with pytest.raises(ConfigurationError, match="finite plant state"):
        sim.prepare(task, np.full(29, np.nan), 1.0, 0)


def test_the_study_counts_missions_inside_both_legs_and_reports_them():
    summary, first = grasp_and_carry(GRASP, runs=2, methods=["preset"], jobs=1)
    s = summary["methods"]["preset"]
    assert s["runs"] == 2 and s["runs_inside_both"] == 2
    assert s["grasp"]["runs_inside_envelope"] == s["carry"]["runs_inside_envelope"] == 2
    assert [(r["seed"], r["leg"]) for r in summary["per_run"]] == [
        (0, "grasp"),
        (0, "carry"),
        (1, "grasp"),
        (1, "carry"),
    ]
    assert first["preset"].inside
    section = "\n".join(carry_section({"casadi": summary}))
    assert "| casadi | preset | 2/2 | 2/2 | 2/2 |" in section


def test_the_carry_command_writes_its_figure_table_and_json(tmp_path, capsys):
    out = tmp_path / "carry"
    argv = ["carry", "--runs", "1", "--methods", "preset", "--compiled", "--payload", "0.2"]
    assert main([*argv, "--out", str(out), "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["payload_kg"] == 0.2 and data["methods"]["preset"]["runs_inside_both"] == 1
    assert set(data["vehicle_verdict"]) == {"grasp", "carry"}
    legs = {f"preset_{leg}_{f}" for leg in ("grasp", "carry") for f in FILES}
    assert {p.name for p in out.iterdir()} == {"carry_casadi.png", "runs.csv", *legs}
    carry = (out / "preset_carry_timeseries.csv").read_text().splitlines()
    assert carry[0].startswith("t [s],p_E_x [m]") and len(carry) == 1 + 2000


def test_the_carry_command_refuses_a_negative_payload(capsys):
    assert main(["carry", "--payload", "-1"]) == 2
    assert "--payload -1" in capsys.readouterr().err


def test_the_carry_command_refuses_a_payload_the_vehicle_cannot_lift(capsys):
    assert main(["carry", "--payload", "50", "--runs", "1", "--methods", "preset"]) == 2
    err = capsys.readouterr().err
    assert "payload = 50 kg" in err and "cannot hover" in err and "5.59 kg" in err
    with pytest.raises(ConfigurationError, match="cannot hover"):  # before the grasp is flown
        run_grasp_and_carry(replace(GRASP, carry=replace(GRASP.carry, payload=6.0)), "preset")


def test_carry_defaults_are_those_documented():
    c = Carry(target=np.array([1.0, 0.0, -1.6]))
    assert (c.payload, c.t_p, c.duration, c.eps_ratio) == (0.3, 10.0, 20.0, 0.1)


def test_a_mission_spec_takes_its_preset_times_from_its_scenario():
    from casadi_am.studies.parallel import RunSpec, run_one

    with pytest.raises(ConfigurationError, match="no t_p"):
        run_one(RunSpec(GRASP, "preset", 0, t_p=5.0, carry=True))
