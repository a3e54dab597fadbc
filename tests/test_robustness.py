"""The robustness study: disturbances by name, a grid of cells, its metrics and outputs."""

import csv
import json

import numpy as np
import pytest

from casadi_am import ConfigurationError
from casadi_am.cli import main
from casadi_am.sim import load_scenario
from casadi_am.sim.disturbances import DISTURBANCES, check_disturbance, disturbed_settings
from casadi_am.sim.simulator import SimulationSettings
from casadi_am.studies.parallel import Execution
from casadi_am.studies.robustness import (
    METRICS,
    cell_metrics,
    limits_of_promise,
    robustness,
    write_results,
)


def test_disturbances_map_onto_the_settings():
    base = SimulationSettings()
    s = disturbed_settings(
        base, {"wind": 3.0, "gust": 0.5, "payload": 0.2, "latency": 2.0, "noise": 4.0}
    )
    assert s.wind.mean == (3.0, 0.0, 0.0) and s.wind.gust_std == 0.5
    assert s.payload == 0.2 and s.latency == 2
    assert s.noise.position == pytest.approx(4 * base.noise.position)
    assert s.noise.velocity == pytest.approx(4 * base.noise.velocity)
    assert disturbed_settings(base, {}) == base  # every disturbance off by default


@pytest.mark.parametrize(
    ("name", "values", "match"),
    [
        ("rain", [1.0], "unknown disturbance"),
        ("wind", [-1.0], ">= 0"),
        ("latency", [0.5], "whole periods"),
        ("payload", [], "at least one value"),
    ],
)
def test_bad_disturbances_are_refused(name, values, match):
    with pytest.raises(ConfigurationError, match=match):
        check_disturbance(name, values)


def test_the_same_disturbance_on_both_axes_is_refused():
    with pytest.raises(ConfigurationError, match="both axes"):
        robustness(load_scenario("peg-in-hole"), ("wind", [0.0]), ("wind", [1.0]), runs=1)


def test_a_payload_the_vehicle_cannot_lift_is_refused_before_any_run():
    started = []
    with pytest.raises(ConfigurationError, match=r"payload = 6 kg: .* cannot hover"):
        robustness(
            load_scenario("peg-in-hole"),
            ("wind", [0.0]),
            ("payload", [0.0, 6.0]),
            runs=1,
            progress=lambda done, total: started.append(done),
        )
    assert not started


def test_cell_metrics():
    runs = [
        {
            "envelope_violation_steps": 0,
            "convergence_time_s": 3.0,
            "terminal_error_m": 0.01,
            "worst_envelope_ratio": 0.8,
            "fallbacks": 0,
            "deadline_misses": 0,
            "max_delta_error_norm": 0.5,
            "z_envelope_share": 0.4,
            "peak_tilt_deg": 30.0,
        },
        {
            "envelope_violation_steps": 4,
            "convergence_time_s": 6.0,
            "terminal_error_m": 0.03,
            "worst_envelope_ratio": 1.2,
            "fallbacks": 2,
            "deadline_misses": 0,
            "max_delta_error_norm": 0.7,
            "z_envelope_share": None,
            "peak_tilt_deg": 20.0,
        },
        {
            "envelope_violation_steps": 0,
            "convergence_time_s": None,
            "terminal_error_m": None,
            "worst_envelope_ratio": 0.9,
            "fallbacks": 1,
            "deadline_misses": 3,
            "max_delta_error_norm": 0.6,
            "z_envelope_share": 0.8,
            "peak_tilt_deg": 35.5,
        },
    ]
    m = cell_metrics(runs, t_p=5.0)
    assert m["inside_fraction"] == pytest.approx(2 / 3)
    assert m["converged_fraction"] == pytest.approx(1 / 3)
    assert m["terminal_median_m"] == pytest.approx(0.02)
    assert m["terminal_p95_m"] == pytest.approx(np.percentile([0.01, 0.03], 95))
    assert m["fallbacks"] == 3 and m["deadline_misses"] == 3
    assert m["terminal_defined"] == 2 and m["worst_envelope_ratio"] == 1.2
    assert m["max_delta_error_norm"] == pytest.approx(0.6)
    assert m["z_envelope_share"] == pytest.approx(0.6)  # of the runs that define it
    # The promise judged with the vehicle: the first run is inside and within the 35 deg
    # tilt limit, the second within it but outside the envelope, the third inside but past it.
    assert m["within_tilt_fraction"] == pytest.approx(2 / 3)
    assert m["inside_within_tilt_fraction"] == pytest.approx(1 / 3)
    assert m["peak_tilt_max_deg"] == 35.5
    # A run that records no tilt is not counted within the limit.
    unknown = cell_metrics([{**runs[0], "peak_tilt_deg": None}], t_p=5.0)
    assert unknown["within_tilt_fraction"] == 0.0 and unknown["peak_tilt_max_deg"] is None


def test_a_small_grid_finds_where_the_promise_breaks(tmp_path):
    """The preset method holds its envelope without a payload and loses it with an
    unmodelled 0.8 kg (a finding of this project, docs/robustness.md: with the flights'
    dispersion, the studies' default, it keeps every run to 0.5 kg, 75-80 % at 0.6 kg, and
    none of seeds 0-19 at 0.8 kg; 0.6 kg broke every run on the plant before its two-body
    coupling)."""
    result = robustness(
        load_scenario("static-point"),
        ("wind", [0.0, 2.0]),
        ("payload", [0.0, 0.8]),
        methods=["preset"],
        runs=2,
        jobs=Execution(jobs=1, compiled=True),
    )
    cells = {(c["wind"], c["payload"]): c for c in result["cells"]}
    assert cells[(0.0, 0.0)]["inside_fraction"] == 1.0
    assert cells[(0.0, 0.8)]["inside_fraction"] < 1.0
    for c in cells.values():  # each run's own peak tilt, judged against the vehicle's limit
        assert c["inside_within_tilt_fraction"] <= min(
            c["inside_fraction"], c["within_tilt_fraction"]
        )
        assert 0.0 < c["peak_tilt_max_deg"] < 90.0
    limits = limits_of_promise(result)
    assert limits[0]["first_wind_outside"] is None
    assert limits[1]["first_wind_outside"] == 0.0
    paths = write_results(result, tmp_path)
    assert {p.name for p in paths} == {
        "robustness.json",
        "robustness.csv",
        "runs.csv",
        *(f"robustness_{m}.png" for m in METRICS),
    }
    rows = list(csv.DictReader((tmp_path / "robustness.csv").open()))
    assert len(rows) == 4 and float(rows[0]["inside_fraction"]) == 1.0
    # A row per run, with its cell's disturbances: which seeds broke the envelope.
    runs = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert len(runs) == 8 == len(result["per_run"])
    heavy = [r for r in runs if float(r["payload"]) == 0.8 and float(r["wind"]) == 0.0]
    broke = sum(int(r["envelope_violation_steps"]) > 0 for r in heavy)
    assert broke == round(2 * (1 - cells[(0.0, 0.8)]["inside_fraction"]))
    assert json.loads((tmp_path / "robustness.json").read_text())["runs_per_cell"] == 2


def test_robustness_cli(capsys):
    # The compiled loops of these cells are those test_compiled builds (a loop is compiled
    # once per configuration and latency; the cache keeps them).
    argv = ["robustness", "--scenario", "peg-in-hole", "--x", "latency", "0", "2"]
    argv += ["--y", "noise", "1", "3", "--methods", "preset", "--runs", "1"]
    assert main([*argv, "--jobs", "1", "--compiled", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["x"] == {"name": "latency", "values": [0.0, 2.0], "unit": "periods"}
    assert len(data["cells"]) == 4


def test_robustness_cli_unknown_disturbance(capsys):
    assert main(["robustness", "--x", "rain", "1"]) == 2
    assert "known: " + ", ".join(DISTURBANCES) in capsys.readouterr().err
