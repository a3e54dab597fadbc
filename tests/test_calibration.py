"""The designer's closed-loop numbers measured for a vehicle (casadi_am/studies/calibration.py)
and the scenario file's ``[calibration.<plant>]`` table that carries them
(casadi_am/sim/calibration_table.py)."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from casadi_am.exceptions import ConfigurationError
from casadi_am.sim.plants import PLANTS
from casadi_am.sim.scenario import load_scenario
from casadi_am.studies.calibration import (
    COUPLING_GRID,
    calibrate,
    calibration_table,
    diagonal_family,
    family_scale,
    hold_task,
)
from casadi_am.studies.parallel import Execution
from casadi_am.tracking.feasibility import check_feasibility

from .factories import static_point_with


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"casadi": {"steady_error": 0.001}}, r"steady_error = 0.001: expected a list of 3"),
        ({"casadi": {"steady_error": [0.001, -1e-3, 0.0]}}, "expected a list of 3 numbers >= 0"),
        ({"casadi": {"tilt_coupling": True}}, r"tilt_coupling = True: expected a number >= 0"),
        ({"casadi": {"tilt_copling": 0.0}}, "unknown key 'tilt_copling'; known keys: steady"),
        ({"gazebo": {"tilt_coupling": 0.0}}, "unknown plant 'gazebo'; registered plants: casadi"),
        ({"casadi": 3}, r"\[calibration.casadi\]: expected a table, got 3"),
    ],
)
def test_a_bad_calibration_table_is_named_with_what_it_accepts(table, match):
    with pytest.raises(ConfigurationError, match=match) as info:
        static_point_with(calibration=table)
    assert "mine.toml [calibration" in str(info.value)


def test_the_table_replaces_the_plants_numbers_for_that_plant_only():
    plain = static_point_with()
    own = static_point_with(calibration={"casadi": {"steady_error": [0.004, 0.004, 0.002]}})
    cap, mujoco = own.vehicle.capacity("casadi"), own.vehicle.capacity("mujoco")
    np.testing.assert_array_equal(cap.steady_error, [0.004, 0.004, 0.002])
    assert cap.tilt_coupling == plain.vehicle.capacity("casadi").tilt_coupling  # kept
    np.testing.assert_array_equal(
        mujoco.steady_error, plain.vehicle.capacity("mujoco").steady_error
    )
    assert own.vehicle.key == plain.vehicle.key  # no flight changes: the same vehicle


def test_the_designer_judges_the_vehicle_with_its_calibration():
    """A steady error larger than the task's ``rho_inf`` makes the designer refuse it, saying
    so; the same task without the table is accepted."""
    plain = static_point_with()
    assert plain.feasibility().feasible
    own = static_point_with(calibration={"casadi": {"steady_error": [0.03, 0.0, 0.0]}})
    verdict = own.feasibility()
    assert not verdict.feasible and "steady error" in verdict.reason


def test_the_family_and_the_hold():
    sc = static_point_with()
    hold = hold_task(sc)
    np.testing.assert_array_equal(hold.start, sc.target)
    family = diagonal_family(sc)
    assert len(family) == 72 and len({f.name for f in family}) == 72
    moves = np.array([f.target - sc.start for f in family])
    np.testing.assert_allclose(np.abs(moves[:, 0]), np.abs(moves[:, 1]))  # diagonals
    np.testing.assert_allclose(moves[:, 2], sc.target[2] - sc.start[2])  # the scenario's climb
    assert {f.t_p for f in family} == {4.0, 5.0, 6.0}
    assert all(f.duration >= f.t_p + 5 for f in family)
    assert all(np.array_equal(f.rho0, sc.rho0) for f in family)  # static point's holds them
    # A scenario whose rho0 would not contain the longer moves (examples/small-quad.toml's):
    # widened where needed, so that every task has an envelope.
    small = load_scenario(Path(__file__).parents[1] / "examples" / "small-quad.toml")
    for f in diagonal_family(small):
        assert np.all(f.rho0 > np.abs(f.start - f.target)) and np.all(f.rho0 >= small.rho0)
        f.task().envelope()


def test_calibrating_the_default_vehicle_gives_the_plants_numbers():
    """One nominal flight per task on the default vehicle: the rule gives the CasADi plant's
    tilt coupling (0 at the default limits), with the family's counts of docs/feasibility.md
    (judged with the nominal vehicle's steady error, the family's scale is 1.1: 40 accepted
    and kept, 24 refused that broke), and a steady error of the plant's size."""
    sc = static_point_with()
    nominal = Execution(jobs=2, compiled=True, dispersion=0.0)
    result = calibrate(sc, seeds=1, first_seed=0, jobs=nominal, hold_seeds=3)
    assert result["tilt_coupling_s2"] == PLANTS["casadi"].tilt_coupling == 0.0
    assert result["family_scale"] == 1.1
    first = result["grid"][0]
    assert (first["accepted_kept"], first["accepted_broke"], first["refused_broke"]) == (40, 0, 24)
    assert [g["tilt_coupling_s2"] for g in result["grid"]] == list(COUPLING_GRID)
    steady = np.array(result["steady_error_m"])
    assert np.all(steady > 0) and np.all(steady < 1e-3)  # the nominal vehicle: noise alone
    table = tomllib.loads(calibration_table(result))["calibration"]["casadi"]
    np.testing.assert_allclose(table["steady_error"], steady, rtol=1e-2)
    assert table["tilt_coupling"] == 0.0
    again = static_point_with(calibration={"casadi": table})  # the table reads back
    np.testing.assert_allclose(again.vehicle.capacity().steady_error, steady, rtol=1e-2)


def test_the_result_names_the_dispersion_its_flights_were_drawn_with(monkeypatch):
    """A number of jobs is the studies' default execution: drawn flights, dispersion 1, and
    the result says so (the measurements stood in for)."""
    from casadi_am.studies import calibration

    hold = {"steady_error_m": [0.0] * 3}
    monkeypatch.setattr(calibration, "measure_steady_error", lambda *a: hold)
    coupling = {"tasks": 72, "scale": 1.0, "tilt_coupling_s2": 0.0, "grid": []}
    monkeypatch.setattr(calibration, "calibrate_tilt_coupling", lambda *a: coupling)
    assert calibrate(static_point_with(), jobs=1)["dispersion"] == 1.0
    nominal = Execution(jobs=1, dispersion=0.0)
    assert calibrate(static_point_with(), jobs=nominal)["dispersion"] == 0.0


def test_the_command_writes_the_table_and_the_json(tmp_path, monkeypatch, capsys):
    """``casadi-am calibrate``'s outputs, from a stand-in for the measurement (the real one
    is the test above)."""
    from casadi_am.cli import calibrate as cli
    from casadi_am.cli import main

    fake = {
        "scenario": "static-point",
        "plant": "casadi",
        "seeds": [0, 1],
        "hold_seeds": [0, 1, 2],
        "dispersion": 1.0,
        "steady_error_m": [0.004, 0.005, 0.003],
        "residual_m": [0.001, 0.002, 0.0],
        "bias_bound_m": [0.003, 0.003, 0.003],
        "observed_m": [0.002, 0.003, 0.001],
        "per_seed_m": [],
        "tilt_coupling_s2": None,
        "grid": [
            {
                "tilt_coupling_s2": v,
                "accepted_kept": 1,
                "accepted_broke": 1,
                "refused_broke": 0,
                "refused_kept": 0,
            }
            for v in COUPLING_GRID
        ],
        "family_tasks": 72,
        "family_scale": 1.0,
        "in_use": {"steady_error_m": [6e-4, 5.4e-4, 2.2e-4], "tilt_coupling_s2": 0.0},
    }
    monkeypatch.setattr(cli, "calibrate", lambda *a, **k: fake)
    out = tmp_path / "cal"
    assert (
        main(["calibrate", "--seeds", "2", "--out", str(out), "--json", str(tmp_path / "c.json")])
        == 0
    )
    shown = capsys.readouterr().out
    assert "residual, worst |e + b|" in shown and "1.00, 2.00, 0.00" in shown
    assert "largest position bias drawn" in shown and "3.00, 3.00, 3.00" in shown
    assert "0.85-1.70 m: scale 1" in shown
    text = (out / "calibration.toml").read_text()
    assert "[calibration.casadi]" in text and "above 0.01 s^2" in text
    assert tomllib.loads(text)["calibration"]["casadi"] == {"steady_error": [0.004, 0.005, 0.003]}
    assert json.loads((tmp_path / "c.json").read_text())["tilt_coupling_s2"] is None


def test_the_shipped_steady_error_is_what_the_hold_measures():
    """The CasADi plant's steady error (the designer's default) is the hold's bound over the
    tuning seeds 1000-1019 in drawn flights, rounded to 0.01 mm: ``casadi-am calibrate``'s
    measurement, not a typed-in number. It is the loop's worst residual ``|e + b|`` plus the
    largest position-sensor bias a flight draws, so it bounds the hold on seeds it never saw:
    the evaluation seeds 0-19, whose worst ``|e|`` passed the worst ``|e|`` of the tuning seeds
    by more than 1 mm on x or y (5.90, 5.52 against 4.78, 4.53 mm on the plant before its
    two-body coupling), the rule before."""
    from casadi_am.sim.dispersion import TRUNCATION, Dispersion
    from casadi_am.studies.calibration import FIRST_SEED, HOLD_SEEDS, measure_steady_error
    from casadi_am.tracking.feasibility import STEADY_ERROR

    seeds = range(FIRST_SEED, FIRST_SEED + HOLD_SEEDS)
    drawn = Execution(jobs=2, compiled=True, dispersion=1.0)
    got = measure_steady_error(static_point_with(), seeds, "casadi", drawn)
    np.testing.assert_allclose(got["steady_error_m"], STEADY_ERROR, rtol=0, atol=5e-6)
    np.testing.assert_array_equal(PLANTS["casadi"].steady_error, STEADY_ERROR)
    bound = TRUNCATION * Dispersion().position_bias
    np.testing.assert_array_equal(got["bias_bound_m"], [bound] * 3)
    np.testing.assert_allclose(
        got["steady_error_m"], np.add(got["residual_m"], bound), rtol=0, atol=1e-15
    )
    assert np.all(np.array(got["residual_m"]) < 2e-3)  # noise and the drawn vehicle
    held = measure_steady_error(static_point_with(), range(HOLD_SEEDS), "casadi", drawn)
    assert np.all(np.array(held["observed_m"]) <= STEADY_ERROR)
    assert np.max(np.array(held["observed_m"])[:2] - np.array(got["observed_m"])[:2]) > 1e-3


def test_the_family_is_scaled_to_what_the_vehicle_can_do():
    """The diagonal family asks each vehicle for moves about half of which the designer
    accepts: the default vehicle's scale is 1 on both plants (the family of the shipped
    calibration, 0.85-1.7 m), the smaller quadcopter's 0.7 (0.60-1.19 m), where at its
    unscaled family the designer accepted 16 of 72 moves (docs/vehicles.md)."""
    sc = static_point_with()
    for plant in ("casadi", "mujoco"):
        assert family_scale(sc, sc.vehicle.capacity(plant)) == 1.0
    small = load_scenario(Path(__file__).parents[1] / "examples" / "small-quad.toml")
    cap = small.vehicle.capacity()
    assert family_scale(small, cap) == 0.7

    def accepted(scale):
        tasks = diagonal_family(small, scale)
        return sum(
            check_feasibility(t.trajectory()[0], cap, gains=small.gains).feasible for t in tasks
        )

    assert accepted(0.7) >= 36 > accepted(0.8)
    assert accepted(1.0) < 18
    first = diagonal_family(sc)[0]  # the unscaled family is the shipped one
    np.testing.assert_allclose(np.hypot(*(first.target - first.start)[:2]), 0.85)
