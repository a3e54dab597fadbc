"""The studies give the same numbers on every executor, and survive a lost Dask worker."""

import json
import os
import signal
import sys
import threading

import pytest

from casadi_am import ConfigurationError
from casadi_am.cli import main
from casadi_am.sim import load_scenario
from casadi_am.studies.parallel import Execution, RunSpec, run_many

# What a run's summary holds that depends on the machine, not on the run.
TIMING = {"wall_time_s", "realtime_factor", "qp_solve_us_median", "qp_solve_us_max"}


def _specs(n_seeds: int = 2) -> list[RunSpec]:
    sc = load_scenario("peg-in-hole")
    return [RunSpec(sc, m, s) for m in ("preset", "clik") for s in range(n_seeds)]


def _numbers(results: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in results]


def test_same_numbers_serially_on_the_pool_and_on_an_in_process_cluster():
    from distributed import LocalCluster

    specs = _specs()
    serial = run_many(specs, 1)
    pool = run_many(specs, 2)
    with LocalCluster(
        n_workers=2, processes=False, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        seen: list[int] = []
        dask = run_many(
            specs, Execution(dask=cluster.scheduler_address), lambda d, n: seen.append(d)
        )
    assert _numbers(serial) == _numbers(pool) == _numbers(dask)
    assert seen == list(range(1, len(specs) + 1))  # progress with every executor


def test_a_lost_worker_costs_a_retry_not_the_study():
    from distributed import Client, LocalCluster

    specs = _specs(4)
    serial = run_many(specs, 1)
    with (
        LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = client.run(os.getpid)
        started = threading.Event()
        out: dict[str, list] = {}

        def study() -> None:
            out["results"] = run_many(
                specs,
                Execution(dask=cluster.scheduler_address),
                lambda d, n: started.set() if d >= 2 else None,
            )

        worker = threading.Thread(target=study)
        worker.start()
        assert started.wait(timeout=240), "the study made no progress"
        os.kill(next(iter(pids.values())), signal.SIGKILL)  # a worker dies mid-study
        worker.join(timeout=300)
        assert not worker.is_alive(), "the study did not finish after losing a worker"
    assert _numbers(out["results"]) == _numbers(serial)


def test_dask_without_its_package_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ConfigurationError, match=r"casadi-am\[cluster\]"):
        run_many(_specs(1), Execution(dask="local"))


def test_bad_execution_is_a_clear_error():
    with pytest.raises(ConfigurationError, match="jobs"):
        Execution(jobs=0)
    with pytest.raises(ConfigurationError, match="address"):
        Execution(dask=" ")


def test_compare_on_a_local_cluster_from_the_cli(capsys):
    argv = ["compare", "--scenario", "peg-in-hole", "--runs", "1", "--methods", "preset"]
    assert main([*argv, "--dask", "local", "--jobs", "1", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["methods"]["preset"]["runs"] == 1
