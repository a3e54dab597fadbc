"""The estimators as a user switches them on: the scenario file, ``Scenario.with_estimation``,
the CLI options, the summaries that report ``||Delta - Delta_hat||``."""

import json
from pathlib import Path

import pytest

from casadi_am import ConfigurationError
from casadi_am.cli import main
from casadi_am.sim import load_scenario
from casadi_am.sim.runner import run_scenario
from casadi_am.studies.robustness import robustness

SC = load_scenario("static-point")


def test_the_scenario_file_turns_them_on(tmp_path):
    text = Path(load_scenario("static-point").source).read_text()
    body = text.replace("[gains]", "[gains]\nobserver_bandwidth = 0.5", 1)
    body += "\n[flight_controller]\nhover_thrust_gain = 2.0\nhover_thrust_handover = false\n"
    path = tmp_path / "estimated.toml"
    path.write_text(body)
    sc = load_scenario(path)
    assert sc.gains.observer_bandwidth == 0.5
    fc = sc.vehicle.flight_controller
    assert fc.hover_thrust_gain == 2.0 and fc.hover_thrust_handover is False
    bad = tmp_path / "bad.toml"
    bad.write_text(body.replace("hover_thrust_gain = 2.0", "hover_thrust_gain = -1.0"))
    with pytest.raises(ConfigurationError, match=r"\[flight_controller\].*hover_thrust_gain"):
        load_scenario(bad)


def test_the_scenario_file_sets_the_anchors_share_per_axis(tmp_path):
    """``[gains] anchor_unwind`` is one share for every axis or one per axis, as ``Lambda``
    and ``K`` are; a share past 1 names the key."""
    text = Path(load_scenario("static-point").source).read_text()
    path = tmp_path / "axes.toml"
    path.write_text(text.replace("[gains]", "[gains]\nanchor_unwind = [0.4, 0.4, 0.9]", 1))
    assert load_scenario(path).gains.anchor_unwind.tolist() == [0.4, 0.4, 0.9]
    path.write_text(text.replace("[gains]", "[gains]\nanchor_unwind = 0.2", 1))
    assert load_scenario(path).gains.anchor_unwind.tolist() == [0.2] * 3
    path.write_text(text.replace("[gains]", "[gains]\nanchor_unwind = [0.4, 0.4, 1.9]", 1))
    with pytest.raises(ConfigurationError, match=r"\[gains\].*anchor_unwind"):
        load_scenario(path)


def test_with_estimation_keeps_the_vehicles_apart():
    """The hover-thrust estimator is part of the vehicle: its key differs (a study's cache of
    simulators must not hand one configuration another's plant)."""
    on = SC.with_estimation(hover_thrust_gain=1.0, observer_bandwidth=0.2)
    assert on.vehicle.flight_controller.hover_thrust_gain == 1.0
    assert on.gains.observer_bandwidth == 0.2
    assert on.vehicle.key != SC.vehicle.key
    assert SC.with_estimation() is SC
    assert SC.with_estimation(hover_thrust_gain=0.0).vehicle.flight_controller == (
        SC.vehicle.flight_controller
    )
    with pytest.raises(ConfigurationError, match="observer_bandwidth"):
        SC.with_estimation(observer_bandwidth=-1.0)


def test_a_run_reports_the_estimation_error_and_the_envelope_share():
    off = run_scenario(SC, "preset", 0, compiled=True)
    on = run_scenario(SC.with_estimation(observer_bandwidth=0.5), "preset", 0, compiled=True)
    m_off, m_on = off.metrics, on.metrics
    assert m_off.max_delta_error_norm == m_off.max_delta_norm  # no estimate: Delta itself
    assert m_on.max_delta_error_norm != m_on.max_delta_norm
    assert 0 < m_off.z_envelope_share < 1 and m_on.z_envelope_share > 0
    assert run_scenario(SC, "clik", 0, compiled=True).metrics.z_envelope_share is None


def test_compare_and_robustness_take_the_options(capsys):
    argv = ["compare", "--runs", "1", "--methods", "preset", "--compiled", "--jobs", "1"]
    assert main([*argv, "--observer-bandwidth", "0.5", "--json", "-"]) == 0
    s = json.loads(capsys.readouterr().out)["methods"]["preset"]
    assert s["max_delta_error_norm"] > 0 and s["z_envelope_share"] > 0
    assert main([*argv, "--hover-thrust-gain", "-2"]) == 2
    assert "--hover-thrust-gain / --observer-bandwidth" in capsys.readouterr().err
    grid = robustness(
        SC, ("wind", [0.0]), ("payload", [0.0]), ["preset"], runs=1, jobs=1, first_seed=1000
    )
    assert grid["first_seed"] == 1000 and grid["per_run"][0]["seed"] == 1000
    assert grid["cells"][0]["max_delta_error_norm"] > 0
