"""Same inputs, same numbers: a study's every recorded figure but its timings
(:data:`casadi_am.timing.TIMING_KEYS`) is a function of its inputs and seeds, whatever the
machine's load and the executor. Each test runs while other processes keep both cores
busy (``busy_cores``): under the 10 ms wall-clock limit the QP solvers had before, the MPC's
runs fell back a different number of times on every repetition."""

from __future__ import annotations

import json
from dataclasses import replace
from importlib.resources import files

import pytest

from casadi_am.cli import main
from casadi_am.sim import load_scenario
from casadi_am.studies.compare import compare
from casadi_am.studies.parallel import Execution
from casadi_am.timing import without_timings

SHORT = 2.0
"""[s] of static-point simulated: the start of the move, where the MPC's QPs are hardest (its
velocity and acceleration rows are active) and where the old limit made it fall back."""


def _scenario():
    return replace(load_scenario("static-point"), duration=SHORT)


def _numbers(summary: dict) -> str:
    return json.dumps(without_timings(summary), sort_keys=True)


def test_a_study_under_load_gives_the_same_json_on_every_executor(busy_cores):
    """The comparison of every method (the MPC included), serially, on the process pool and on
    a local Dask cluster of worker processes, under load: the same JSON to the last digit."""
    sc = _scenario()
    seen: dict[str, list[int]] = {"serial": [], "pool": [], "cluster": []}

    def progress(name):
        return lambda done, total: seen[name].append(done)

    serial, _ = compare(sc, runs=2, jobs=Execution(jobs=1), progress=progress("serial"))
    pool, _ = compare(sc, runs=2, jobs=Execution(jobs=2), progress=progress("pool"))
    cluster, _ = compare(
        sc, runs=2, jobs=Execution(jobs=2, dask="local"), progress=progress("cluster")
    )
    assert set(serial["methods"]) == {"preset", "clik", "mpc"}
    assert _numbers(serial) == _numbers(pool) == _numbers(cluster)
    assert all(s == list(range(1, 7)) for s in seen.values()), seen  # progress everywhere
    assert all(m["deadline_misses"] == 0 for m in serial["methods"].values())


def test_a_runs_timeseries_is_byte_identical_twice_under_load(busy_cores, tmp_path):
    """``timeseries.csv`` holds the run's data only; its timings go to ``timings.csv``."""
    sc_file = tmp_path / "short.toml"
    text = files("casadi_am.scenarios").joinpath("static-point.toml").read_text()
    # The shortest run a file may ask for: t_p and the terminal window (10 s).
    sc_file.write_text(text.replace("duration = 15.0", "duration = 10.0"))
    outs = []
    for i in range(2):
        out = tmp_path / f"run{i}"
        argv = ["simulate", "--scenario", str(sc_file), "--method", "mpc", "--out", str(out)]
        argv += ["--no-figures"]  # the data is the subject; test_sim draws the figures
        assert main(argv) == 0
        outs.append(out)
    a, b = ((o / "timeseries.csv").read_bytes() for o in outs)
    assert a == b
    header = a.split(b"\n", 1)[0].decode()
    assert "solve_time" not in header and "deadline" not in header
    timing_header = (outs[0] / "timings.csv").read_text().splitlines()[0]
    assert timing_header == "t,solve_time,deadline_missed"
    assert not list(outs[0].glob("*.png"))


def test_a_deadline_is_counted_and_reported(capsys):
    """``--deadline-ms`` emulates a real-time budget: a deadline no solve can meet is missed
    in every period, every miss is counted, and the table shows them."""
    sc = _scenario()
    summary, _ = compare(sc, runs=1, methods=["preset"], jobs=Execution(jobs=1, deadline=1e-9))
    periods = round(SHORT / 0.01)
    assert summary["deadline_s"] == 1e-9
    assert summary["methods"]["preset"]["deadline_misses"] == periods


def test_a_deadline_with_the_compiled_path_is_refused():
    from casadi_am import ConfigurationError

    with pytest.raises(ConfigurationError, match="deadline"):
        Execution(compiled=True, deadline=0.01)


def test_a_dispersed_study_under_load_gives_the_same_json_serially_and_on_the_pool(busy_cores):
    """With the dispersion each seed draws its flight (hover, vehicle, biases): still a
    function of the seed, whatever the executor and the load."""
    sc = _scenario()
    serial, _ = compare(sc, runs=2, methods=["preset"], jobs=Execution(jobs=1, dispersion=1.0))
    pool, _ = compare(sc, runs=2, methods=["preset"], jobs=Execution(jobs=2, dispersion=1.0))
    nominal, _ = compare(sc, runs=2, methods=["preset"], jobs=Execution(jobs=1, dispersion=0))
    assert _numbers(serial) == _numbers(pool) != _numbers(nominal)
    assert serial["dispersion"] == 1.0 and nominal["dispersion"] == 0.0
