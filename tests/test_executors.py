"""The studies survive a lost Dask worker and refuse a cluster that cannot run them (that
they give the same numbers on every executor: ``test_determinism.py``)."""

import json
import os
import signal
import sys
import threading
from dataclasses import replace

import pytest

from casadi_am import ConfigurationError, EnvelopeError
from casadi_am.cli import main
from casadi_am.sim import load_scenario
from casadi_am.studies.parallel import Execution, RunSpec, run_many
from casadi_am.timing import without_timings


def _specs(n_seeds: int = 2, duration: float | None = None) -> list[RunSpec]:
    sc = load_scenario("peg-in-hole")
    sc = sc if duration is None else replace(sc, duration=duration)
    return [RunSpec(sc, m, s) for m in ("preset", "clik") for s in range(n_seeds)]


def _numbers(results: list[dict]) -> list[dict]:
    return without_timings(results)


def test_a_lost_worker_costs_a_retry_not_the_study():
    from distributed import Client, LocalCluster

    # Runs of 3 s (about a second each): the worker is killed while two of them run.
    specs = _specs(2, duration=3.0)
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


def test_a_bad_dask_address_is_refused_before_any_work(capsys):
    assert main(["compare", "--runs", "1", "--dask", "foo"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "tcp://HOST:PORT" in err


def test_no_scheduler_at_the_address_is_one_line_and_exit_2(capsys):
    """A port nobody listens on: refused within the connect timeout, not a traceback."""
    assert main(["compare", "--runs", "1", "--dask", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no Dask scheduler answered" in err


def test_a_worker_with_another_casadi_am_is_named(monkeypatch):
    """Every worker must import the casadi-am this process runs: checked before any run."""
    from distributed import LocalCluster

    from casadi_am import ClusterError
    from casadi_am.studies import parallel

    monkeypatch.setattr(parallel, "__version__", "9.9.9")  # what this process says it runs
    with (
        LocalCluster(
            n_workers=1, processes=False, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        pytest.raises(ClusterError, match=r"Dask worker .* has casadi-am .*9\.9\.9"),
    ):
        run_many(_specs(1), Execution(dask=cluster.scheduler_address))


def test_a_worker_without_casadi_am_or_a_compiler_is_named(monkeypatch):
    """What a worker lacks is checked with standard-library calls, which run on a worker that
    cannot import casadi-am (where the study used to hang)."""
    import importlib.metadata
    import shutil

    from casadi_am import ClusterError
    from casadi_am.studies.parallel import _check_workers

    class Client:
        def __init__(self, answers):
            self.answers = answers

        def wait_for_workers(self, n, timeout):
            pass

        def run(self, fn, *args, on_error):
            assert on_error == "return" and fn in self.answers
            return {"tcp://worker-7:4000": self.answers[fn]}

    missing = importlib.metadata.PackageNotFoundError("casadi-am")
    lacking = Client({importlib.metadata.version: missing})
    with pytest.raises(ClusterError, match=r"tcp://worker-7:4000 cannot import casadi-am"):
        _check_workers(lacking, Execution(dask="tcp://x:1"))
    import casadi_am

    no_gcc = Client({importlib.metadata.version: casadi_am.__version__, shutil.which: None})
    _check_workers(no_gcc, Execution(dask="tcp://x:1"))  # not needed without --compiled
    with pytest.raises(ClusterError, match="no C compiler"):
        _check_workers(no_gcc, Execution(dask="tcp://x:1", compiled=True))


def test_a_lost_scheduler_ends_the_study_with_one_error():
    """The scheduler killed mid-study: the study ends with a ClusterError (the CLI: one line,
    exit 2) within the client's reconnect time, instead of hanging."""
    import socket
    import subprocess
    import time

    from casadi_am import ClusterError

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    sched = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--port", str(port),
         "--no-dashboard"], **quiet,
    )  # fmt: skip
    worker = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
         "--no-dashboard"], **quiet,
    )  # fmt: skip
    try:
        started = threading.Event()
        out: dict[str, BaseException] = {}

        def study() -> None:
            try:
                run_many(_specs(6), Execution(dask=address), lambda d, n: started.set())
            except BaseException as exc:  # noqa: BLE001 - handed to the test thread
                out["error"] = exc

        runner = threading.Thread(target=study)
        runner.start()
        assert started.wait(timeout=240), "the study made no progress"
        sched.kill()
        t0 = time.monotonic()
        runner.join(timeout=120)
        assert not runner.is_alive(), "the study hangs after losing its scheduler"
        assert isinstance(out.get("error"), ClusterError), out
        assert "\n" not in str(out["error"]) and time.monotonic() - t0 < 60
    finally:
        for p in (sched, worker):
            p.kill()
            p.wait()


def _pid(_: object = None) -> int:
    return os.getpid()


def _fail() -> None:
    raise ConfigurationError("drawn badly")


def test_kept_workers_serve_every_study_stage_with_the_numbers_of_fresh_pools():
    """Within kept_workers two run_many calls share one pool (the same worker processes),
    give the numbers of fresh pools, and the pool ends on leaving."""
    from casadi_am.studies import parallel

    specs = _specs(duration=1.0)
    fresh = run_many(specs, 2)
    with parallel.kept_workers():
        first = run_many(specs, 2)
        (pool,) = parallel._KEPT.values()
        pids = set(pool._processes)
        second = run_many(specs[::-1], 2)
        assert set(pool._processes) == pids  # the same workers, kept
        assert parallel.in_background(2, _pid)() in pids
    assert parallel._KEPT is None and pool._shutdown_thread
    assert _numbers(first) == _numbers(fresh) == _numbers(second[::-1])


def test_in_background_runs_here_outside_kept_workers_and_raises_what_it_raised():
    from casadi_am.studies import parallel

    assert parallel.in_background(2, _pid)() == os.getpid()
    with parallel.kept_workers():
        wait = parallel.in_background(2, _fail)
        with pytest.raises(ConfigurationError, match="drawn badly"):
            wait()
        assert parallel.in_background(1, _pid)() == os.getpid()  # one job: here


def test_a_failed_stage_ends_the_kept_pool_and_the_next_starts_afresh():
    from casadi_am.studies import parallel

    bad = [replace(_specs()[0], t_p=-1.0)]
    with parallel.kept_workers():
        run_many(_specs(duration=0.5)[:2], 2)
        (pool,) = parallel._KEPT.values()
        with pytest.raises(EnvelopeError, match="t_p = -1"):
            run_many(bad, 2)
        assert parallel._KEPT == {}
        run_many(_specs(duration=0.5)[:2], 2)
        assert list(parallel._KEPT.values()) != [pool]


def test_long_runs_are_submitted_first_and_results_keep_their_order():
    from casadi_am.studies.parallel import _expected_cost

    sc = load_scenario("static-point")
    mpc20 = RunSpec(sc, "mpc", 0, options={"horizon": 20})
    mpc5 = RunSpec(sc, "mpc", 0, options={"horizon": 5})
    long_preset = RunSpec(sc, "preset", 0, t_p=20.0)
    assert _expected_cost(mpc20) > _expected_cost(mpc5) > _expected_cost(RunSpec(sc, "preset", 0))
    assert _expected_cost(long_preset) > _expected_cost(RunSpec(sc, "preset", 0))


def _sleep(seconds: float) -> float:
    import time

    time.sleep(seconds)
    return seconds


def test_an_error_inside_kept_workers_ends_the_workers_without_their_queue():
    """An exception raised in the study (not in run_many) stops the kept pool at once: the
    queued work is dropped, not waited for."""
    import time

    from casadi_am.studies import parallel

    pools = []

    def study() -> None:
        with parallel.kept_workers():
            for _ in range(6):
                parallel.in_background(2, _sleep, 2.0)
            pools.extend(parallel._KEPT.values())
            raise KeyboardInterrupt

    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        study()
    assert time.monotonic() - t0 < 4.0  # not the 6 s the queue holds
    (pool,) = pools
    assert parallel._KEPT is None and not pool._processes


def test_a_stopped_pool_has_ended_its_manager_thread_as_well_as_its_workers():
    """Stopping a pool mid-run ends its manager thread before returning: one still closing
    its wake-up pipe when the interpreter exits made concurrent.futures' exit hook print
    "Exception ignored ... Bad file descriptor" after a SIGTERM's one-line stop."""
    import time
    from concurrent.futures import ProcessPoolExecutor

    from casadi_am.studies import parallel

    pool = ProcessPoolExecutor(max_workers=2)
    for _ in range(4):
        pool.submit(_sleep, 5.0)
    time.sleep(0.5)  # the workers are busy
    manager, workers = pool._executor_manager_thread, list(pool._processes.values())
    parallel._stop_pool(pool)
    assert manager is not None and not manager.is_alive()
    assert not any(p.is_alive() for p in workers)


_BIG_RESULTS = """
import time
from concurrent.futures import ProcessPoolExecutor

from casadi_am.studies import parallel


def big(n):
    return b"y" * n


if __name__ == "__main__":
    pool = ProcessPoolExecutor(max_workers=2)
    for _ in range(500):
        pool.submit(big, 10_000_000)
    time.sleep(1.0)  # the workers are sending their results now, most of the time
    parallel._stop_pool(pool)
"""


def test_a_pool_stopped_while_its_workers_send_results_lets_the_process_exit(tmp_path):
    """A worker ended in the middle of sending a result left the pool's manager thread
    waiting for the rest of the message, and the interpreter's exit, which joins that thread,
    waited with it (a stopped ``reproduce`` did not exit). Before the fix 9 of 10 such
    processes hung; three in a row would all exit by chance once in a thousand."""
    import subprocess

    script = tmp_path / "big_results.py"
    script.write_text(_BIG_RESULTS)
    for _ in range(3):
        proc = subprocess.run(
            [sys.executable, str(script)], capture_output=True, text=True, timeout=30
        )
        assert proc.returncode == 0, proc.stderr
        assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
