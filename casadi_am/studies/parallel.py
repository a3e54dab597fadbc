"""Many closed-loop runs, with a progress callback, on one of three executors.

- in this process (``jobs=1``);
- a local process pool (the default, one process per core);
- a Dask distributed cluster (``dask=ADDRESS`` of its scheduler, or ``dask="local"`` for a
  :class:`distributed.LocalCluster` on this machine; the ``cluster`` extra). Each run is one
  task with retries, so a worker lost mid-study costs its runs a retry, not the study.

Each worker (process, or thread of an in-process cluster) builds its own
:class:`~casadi_am.sim.Simulator` once per plant (CasADi objects cross no process boundary
and are not shared between threads) and returns plain data: the run's summary and a thin
time series (time and error) for figures. A run depends only on its :class:`RunSpec`, so the
numbers do not depend on the executor, the number of workers or the order of completion.
Within :func:`kept_workers` a local pool serves every ``run_many`` of its size, so a study of
several stages (``reproduce``'s nine) starts its workers, and builds their simulators and
compiled loops, once.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import CancelledError, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from typing import Any, TypeVar

import numpy as np

from .._version import __version__
from ..exceptions import ClusterError, ConfigurationError, install_hint
from ..interrupts import ignore_interrupts
from ..sim.carry import CarryResult
from ..sim.dispersion import STUDY_SCALE, Dispersion
from ..sim.disturbances import disturbed_settings
from ..sim.plants import DEFAULT_PLANT
from ..sim.recording import SimulationResult
from ..sim.runner import deadline_settings, run_grasp_and_carry, run_scenario
from ..sim.scenario import Scenario
from ..sim.simulator import Simulator

_LOCAL = threading.local()
"""Each thread's simulators, by (plant, compiled)."""

T = TypeVar("T")

RETRIES = 3
"""Times a run is resubmitted on a Dask cluster when its worker dies."""

_KEPT: dict[int, ProcessPoolExecutor] | None = None
"""The local pools kept by :func:`kept_workers`, by size (``None``: outside it)."""


@dataclass(frozen=True)
class Execution:
    """Where and how a study's runs are executed, and the conditions every one of them
    shares: the QP deadline and the dispersion (what a run computes is otherwise its spec's
    alone).

    Attributes:
        jobs: processes of the local pool (1: in this process), or workers of a local Dask
            cluster; the core count by default.
        dask: a Dask scheduler address (``tcp://host:8786``), or ``"local"`` to start a
            ``LocalCluster`` of ``jobs`` worker processes here; ``None``: no Dask.
        compiled: the generated-C path (:func:`~casadi_am.sim.runner.run_scenario`): same
            numbers to rounding, faster.
        deadline: a QP deadline [s] for every run (``--deadline-ms``), to emulate a real-time
            budget: the one field whose numbers depend on the machine's load, since a solve
            stopped by the clock does; every miss is counted. ``None`` (the default): the
            runs are functions of their specs alone.
        dispersion: how much flights differ, a multiplier of
            :class:`~casadi_am.sim.dispersion.Dispersion`'s spreads given to every run (the
            ``dispersion`` disturbance; a spec that sets its own keeps it): 1 (the default,
            :data:`~casadi_am.sim.dispersion.STUDY_SCALE`) draws the default model per seed
            (a function of the seed, like the noise), 0 starts every run from the same hover
            on the nominal vehicle.
    """

    jobs: int | None = None
    dask: str | None = None
    compiled: bool = False
    deadline: float | None = None
    dispersion: float = STUDY_SCALE

    def __post_init__(self) -> None:
        if self.jobs is not None and self.jobs < 1:
            raise ConfigurationError(f"jobs = {self.jobs}: expected at least 1")
        deadline_settings(self.deadline, self.compiled)  # checks the deadline
        if self.dask is not None and not self.dask.strip():
            raise ConfigurationError("dask: expected a scheduler address or 'local'")
        Dispersion().scaled(self.dispersion)  # checks the multiplier


def execution(value: Execution | int | None) -> Execution:
    """``value`` as an :class:`Execution` (an int is a number of jobs)."""
    return value if isinstance(value, Execution) else Execution(jobs=value)


@dataclass(frozen=True)
class RunSpec:
    """One run: a scenario, a method, a seed, and overrides.

    Attributes:
        scenario: the scenario.
        method: ``preset``, ``clik`` or ``mpc``.
        seed: noise seed.
        t_p: preset time override [s].
        options: method options overriding the scenario's ``[methods.<method>]``.
        allocation: ``[allocation]`` keys overriding the scenario's.
        keep_result: also return the run itself (its
            :class:`~casadi_am.sim.recording.SimulationResult`, under ``"result"``), for figures.
        plant: the plant to run on (:data:`~casadi_am.sim.plants.PLANTS`).
        compiled: the generated-C path (:func:`~casadi_am.sim.runner.run_scenario`).
        disturbances: values of :data:`~casadi_am.sim.disturbances.DISTURBANCES` (wind,
            gust, payload, latency, noise) applied to the simulation settings.
        deadline: the QP deadline [s] (:func:`~casadi_am.sim.runner.run_scenario`); ``None``:
            none, and the run's numbers are a function of this spec alone.
        carry: fly the scenario's ``[carry]`` after its task
            (:func:`~casadi_am.sim.runner.run_grasp_and_carry`): the summary is the
            mission's (each leg's under ``grasp`` and ``carry``), the result a
            :class:`~casadi_am.sim.carry.CarryResult`.
    """

    scenario: Scenario
    method: str
    seed: int
    t_p: float | None = None
    options: dict[str, Any] = field(default_factory=dict)
    keep_result: bool = False
    allocation: dict[str, Any] = field(default_factory=dict)
    plant: str = DEFAULT_PLANT
    compiled: bool = False
    disturbances: dict[str, float] = field(default_factory=dict)
    deadline: float | None = None
    carry: bool = False


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Run ``spec`` in this process (its plant's simulator is built on first use)."""

    sims: dict[tuple[str, bool, str], Simulator] = _LOCAL.__dict__.setdefault("simulators", {})
    vehicle = spec.scenario.vehicle
    key = (spec.plant, spec.compiled, vehicle.key)
    sim = sims.get(key)
    if sim is None:
        parts = vehicle.simulator_parts()
        sim = sims[key] = Simulator(**parts, plant=spec.plant, compiled=spec.compiled)
    if spec.disturbances:
        sim = sim.with_settings(disturbed_settings(sim.settings, spec.disturbances))
    scenario = spec.scenario
    if spec.options:
        methods = dict(scenario.methods)
        methods[spec.method] = {**methods.get(spec.method, {}), **spec.options}
        scenario = replace(scenario, methods=methods)
    if spec.allocation:
        scenario = scenario.with_allocation(spec.allocation)
    res: SimulationResult | CarryResult
    if spec.carry:
        if spec.t_p is not None:
            raise ConfigurationError(
                "a grasp-and-carry run takes both legs' preset times from its scenario "
                "([envelope] and [carry]); expected no t_p in its spec"
            )
        res = run_grasp_and_carry(
            scenario,
            spec.method,
            spec.seed,
            simulator=sim,
            compiled=spec.compiled,
            deadline=spec.deadline,
        )
        out: dict[str, Any] = {"scenario": scenario.name, **res.summary()}
    else:
        res = run_scenario(
            scenario,
            spec.method,
            spec.seed,
            t_p=spec.t_p,
            simulator=sim,
            compiled=spec.compiled,
            deadline=spec.deadline,
        )
        out = {"scenario": scenario.name, "t_p": res.task.t_p, **res.summary()}
    if spec.keep_result:
        out["result"] = res
    return out


def default_jobs() -> int:
    """The number of processes to use by default: the machine's cores."""
    return max(1, os.cpu_count() or 1)


def run_many(
    specs: Sequence[RunSpec],
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every spec; results in the order of ``specs``.

    Args:
        specs: the runs.
        jobs: an :class:`Execution`, or a number of processes (1 runs in this process);
            the core count by default.
        progress: called as ``progress(done, total)`` as runs finish, whatever the executor.

    Raises:
        ConfigurationError: a bad execution (``--dask`` without the ``cluster`` extra, say).
    """
    ex = execution(jobs)
    if ex.compiled:  # the compiled path is the CasADi plant's (MuJoCo's is compiled already)
        specs = [replace(s, compiled=s.plant == DEFAULT_PLANT) for s in specs]
    if ex.deadline is not None:
        specs = [replace(s, deadline=ex.deadline) for s in specs]
    if ex.dispersion:
        shared = {"dispersion": ex.dispersion}
        specs = [replace(s, disturbances={**shared, **s.disturbances}) for s in specs]
    if ex.dask is not None:
        return _run_dask(specs, ex, progress)
    n = ex.jobs or default_jobs()
    results: list[dict[str, Any] | None] = [None] * len(specs)
    if n == 1:
        for i, spec in enumerate(specs):
            results[i] = run_one(spec)
            if progress:
                progress(i + 1, len(specs))
    else:
        pool = _local_pool(n)
        try:
            order = sorted(range(len(specs)), key=lambda i: -_expected_cost(specs[i]))
            futures = {pool.submit(run_one, specs[i]): i for i in order}
            for done, fut in enumerate(as_completed(futures), start=1):
                results[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(specs))
        except BaseException:  # an error, Ctrl-C or SIGTERM: stop now, not after the queue
            if _KEPT is not None:
                _KEPT.pop(n, None)
            _stop_pool(pool)
            raise
        if _KEPT is None:
            pool.shutdown()
    return [r for r in results if r is not None]


def _expected_cost(spec: RunSpec) -> float:
    """A run's expected cost, to submit the longest first (so that no worker is left with
    one long run after the others finished): its simulated time, times the MPC's horizon
    over 5 (its QP grows with it). It orders submissions only: every result keeps its
    spec's place."""
    duration = spec.scenario.duration_for(spec.t_p)
    if spec.carry and spec.scenario.carry is not None:
        duration += spec.scenario.carry.duration
    if spec.method != "mpc":
        return duration
    horizon = {**spec.scenario.methods.get("mpc", {}), **spec.options}.get("horizon", 10)
    return duration * (1.0 + float(horizon) / 5.0)


def _local_pool(n: int) -> ProcessPoolExecutor:
    """A pool of ``n`` worker processes: the kept one within :func:`kept_workers`."""
    if _KEPT is not None and n in _KEPT:
        return _KEPT[n]
    pool = ProcessPoolExecutor(max_workers=n, initializer=ignore_interrupts)
    if _KEPT is not None:
        _KEPT[n] = pool
    return pool


def in_background(
    jobs: Execution | int | None, fn: Callable[..., T], *args: Any
) -> Callable[[], T]:
    """Start ``fn(*args)`` on a worker of the kept local pool of ``jobs``' size (within
    :func:`kept_workers`, queued with the runs: a study's figures drawn while its next runs
    go on) and return the function that waits for its result. Elsewhere (outside
    :func:`kept_workers`, one job, or a Dask cluster) ``fn`` runs here, now. ``fn`` and
    ``args`` must pickle; an error ``fn`` raises is raised by the returned function."""
    ex = execution(jobs)
    n = ex.jobs or default_jobs()
    if _KEPT is None or n == 1 or ex.dask is not None:
        value = fn(*args)
        return lambda: value
    future = _local_pool(n).submit(fn, *args)
    return future.result


@contextlib.contextmanager
def kept_workers() -> Iterator[None]:
    """Within it, the local pool :func:`run_many` starts is kept for the next call of the
    same size, with its workers' simulators, compiled loops and loaded steps (``reproduce``:
    the pools of its nine stages cost 2 s each to start, measured); ended on leaving. Nested
    uses share the outer one's pools. The numbers are those of fresh pools (a run depends
    on its spec alone). An exception leaving it (an interrupt while a figure is awaited, say)
    ends the workers at once, without the queued work."""
    global _KEPT
    if _KEPT is not None:
        yield
        return
    _KEPT = {}
    try:
        yield
    except BaseException:  # an error, Ctrl-C or SIGTERM outside a run_many: stop at once
        pools, _KEPT = list(_KEPT.values()), None
        for pool in pools:
            _stop_pool(pool)
        raise
    pools, _KEPT = list(_KEPT.values()), None
    for pool in pools:
        pool.shutdown()


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued runs and end the workers (no orphans), within about a second."""
    # No public way to reach the workers before Python 3.14's terminate_workers(); both are
    # taken before shutdown(), which drops the pool's references to them.
    workers = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    results = getattr(pool, "_result_queue", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for p in workers:
        p.terminate()
    for p in workers:
        p.join(timeout=1.0)
        if p.is_alive():
            p.kill()
            p.join(timeout=1.0)
    # A worker ended while it was sending a result leaves half a message in the result pipe,
    # and the manager thread waits for the rest in recv(): this process holds the pipe's write
    # end too, so no end of file ever comes, and the interpreter's exit, which joins that
    # thread, hung (measured: 9 of 10 pools stopped while their workers returned 10 MB each;
    # `casadi-am reproduce` stopped by SIGTERM once in four CI runs). With the workers gone,
    # closing our write end gives the manager its end of file: it then marks the pool broken
    # and ends.
    writer = getattr(results, "_writer", None)
    if writer is not None:
        with contextlib.suppress(OSError):
            writer.close()
    # The pool's manager thread closes its wake-up pipe as it ends; if it is still ending
    # when the interpreter exits, concurrent.futures' exit hook can write to the pipe as it
    # closes ("Exception ignored ... Bad file descriptor" after the one-line stop, seen
    # in test runs of a SIGTERM): let it end first.
    if manager is not None:
        manager.join(timeout=1.0)


CONNECT_TIMEOUT_S = 10.0
"""How long connecting to a Dask scheduler, and waiting for its first worker, may take [s]."""
LOST_TIMEOUT_S = 30.0
"""How long a study waits for a scheduler it lost to come back before it gives up [s]."""


def _run_dask(
    specs: Sequence[RunSpec], ex: Execution, progress: Callable[[int, int], None] | None
) -> list[dict[str, Any]]:
    """``run_many`` on a Dask cluster: one task per run, ``RETRIES`` retries each.

    Raises:
        ConfigurationError: no ``distributed``, or a malformed address (before connecting).
        ClusterError: the scheduler cannot be reached or has no worker within
            :data:`CONNECT_TIMEOUT_S`; a worker lacks casadi-am, runs another version, or
            (with ``compiled``) has no C compiler; a run's worker died ``RETRIES`` times; the
            scheduler went away for :data:`LOST_TIMEOUT_S`.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError as err:
        raise ConfigurationError(
            "--dask needs Dask's distributed scheduler: "
            + install_hint("dask distributed", "cluster")
        ) from err
    assert ex.dask is not None
    cluster = None
    if ex.dask == "local":
        cluster = LocalCluster(
            n_workers=ex.jobs or default_jobs(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        client = Client(cluster)
    else:
        client = _connect(Client, ex.dask)
    try:
        _check_workers(client, ex)
        # The local workers' processes, to end at once on an interrupt (their nannies would
        # wait 4 s for a worker busy in C before killing it).
        local = list(client.run(os.getpid).values()) if cluster is not None else []
        futures = client.map(run_one, list(specs), pure=False, retries=RETRIES)
        try:
            return _gather(client, futures, progress)
        except BaseException:  # an error, Ctrl-C or SIGTERM: nothing left queued
            client.cancel(futures)
            for pid in local:
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
            raise
    except (CancelledError, OSError, TimeoutError) as exc:
        raise ClusterError(
            f"the Dask scheduler at {ex.dask} went away mid-study ({type(exc).__name__}: "
            f"{_first_line(exc)}); restart it and the study"
        ) from exc
    finally:
        client.close(timeout=2)
        if cluster is not None:
            cluster.close(timeout=5)


def _connect(client_type: Any, address: str) -> Any:
    """A client of the scheduler at ``address``, checked before any work."""
    from distributed.comm.addressing import parse_address

    try:
        scheme, location = parse_address(address, strict=True)
        if not location or (scheme in ("tcp", "tls") and ":" not in location):
            raise ValueError("expected a host and a port")
    except ValueError as exc:
        raise ConfigurationError(
            f"--dask {address!r}: not a scheduler address ({exc}); expected "
            "tcp://HOST:PORT (a scheduler's port is 8786 by default) or 'local'"
        ) from None
    try:
        return client_type(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(
            f"no Dask scheduler answered at {address} within {CONNECT_TIMEOUT_S:g} s "
            f"({type(exc).__name__}: {_first_line(exc)}); start one (dask scheduler) or use "
            "--dask local"
        ) from None


def _check_workers(client: Any, ex: Execution) -> None:
    """Every worker imports the same casadi-am (and has gcc for ``compiled``)."""
    import importlib.metadata
    import shutil

    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError):
        raise ClusterError(
            f"the Dask scheduler at {ex.dask} has no worker (none joined within "
            f"{CONNECT_TIMEOUT_S:g} s); start one with `dask worker {ex.dask}`"
        ) from None
    # Standard-library functions: they unpickle on a worker that lacks casadi-am.
    versions = client.run(importlib.metadata.version, "casadi-am", on_error="return")
    for worker, got in sorted(versions.items()):
        if isinstance(got, BaseException):
            raise ClusterError(
                f"Dask worker {worker} cannot import casadi-am ({type(got).__name__}: "
                f"{_first_line(got)}); "
                f"install casadi-am {__version__} (with its cluster extra) on every worker"
            )
        if got != __version__:
            raise ClusterError(
                f"Dask worker {worker} has casadi-am {got}, this process {__version__}: "
                "install the same version on every worker"
            )
    if ex.compiled:
        compilers = client.run(shutil.which, "gcc", on_error="return")
        for worker, got in sorted(compilers.items()):
            if not isinstance(got, str):
                raise ClusterError(
                    f"Dask worker {worker} has no C compiler (gcc), which --compiled needs: "
                    "install gcc there, or pass --python (the Python path)"
                )


def _first_line(exc: BaseException) -> str:
    """The first line of an exception's message (the study's error is one line)."""
    return (str(exc).strip().splitlines() or [""])[0]


def _gather(
    client: Any, futures: list[Any], progress: Callable[[int, int], None] | None
) -> list[dict[str, Any]]:
    """The futures' results in order, as they complete; a run whose workers kept dying, and a
    scheduler lost for :data:`LOST_TIMEOUT_S`, end the study with a :class:`ClusterError`."""
    from distributed import KilledWorker
    from distributed import as_completed as dask_completed

    index = {f.key: i for i, f in enumerate(futures)}
    results: list[dict[str, Any] | None] = [None] * len(futures)
    pending = dask_completed(futures)
    done, lost_since = 0, None
    while done < len(futures):
        batch = pending.next_batch(block=False)
        if not batch:
            lost_since = None if client.status == "running" else lost_since or time.monotonic()
            if lost_since is not None and time.monotonic() - lost_since > LOST_TIMEOUT_S:
                raise ClusterError(
                    f"lost the Dask scheduler (client {client.status}) for "
                    f"{LOST_TIMEOUT_S:g} s; restart it and the study"
                )
            time.sleep(0.05)
            continue
        for fut in batch:
            try:
                results[index[fut.key]] = fut.result()
            except KilledWorker as exc:
                raise ClusterError(
                    f"run {index[fut.key]} of the study killed its Dask worker "
                    f"{RETRIES + 1} times ({_first_line(exc)}); see the workers' logs"
                ) from None
            done += 1
            if progress:
                progress(done, len(futures))
    return [r for r in results if r is not None]


def statistics(values: Sequence[float | None]) -> dict[str, float | int | None]:
    """Median, standard deviation, and count of the defined values (``None`` = undefined)."""
    arr = np.array([v for v in values if v is not None], dtype=float)
    if arr.size == 0:
        return {"median": None, "std": None, "n": 0}
    return {"median": float(np.median(arr)), "std": float(np.std(arr)), "n": int(arr.size)}


__all__ = [
    "RETRIES",
    "Execution",
    "RunSpec",
    "default_jobs",
    "execution",
    "in_background",
    "kept_workers",
    "run_many",
    "run_one",
    "statistics",
]
