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
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError, install_hint
from ..sim.plants import DEFAULT_PLANT
from ..sim.scenario import Scenario
from ..sim.simulator import Simulator

_LOCAL = threading.local()
"""Each thread's simulators, by (plant, compiled)."""

RETRIES = 3
"""Times a run is resubmitted on a Dask cluster when its worker dies."""


@dataclass(frozen=True)
class Execution:
    """Where and how a study's runs are executed (never what they compute).

    Attributes:
        jobs: processes of the local pool (1: in this process), or workers of a local Dask
            cluster; the core count by default.
        dask: a Dask scheduler address (``tcp://host:8786``), or ``"local"`` to start a
            ``LocalCluster`` of ``jobs`` worker processes here; ``None``: no Dask.
        compiled: the generated-C path (:func:`~casadi_am.sim.runner.run_scenario`): same
            numbers to rounding, faster.
    """

    jobs: int | None = None
    dask: str | None = None
    compiled: bool = False

    def __post_init__(self) -> None:
        if self.jobs is not None and self.jobs < 1:
            raise ConfigurationError(f"jobs = {self.jobs}: expected at least 1")
        if self.dask is not None and not self.dask.strip():
            raise ConfigurationError("dask: expected a scheduler address or 'local'")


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
        keep_series: also return the time and the error (for figures).
        plant: the plant to run on (:data:`~casadi_am.sim.plants.PLANTS`).
        compiled: the generated-C path (:func:`~casadi_am.sim.runner.run_scenario`).
        disturbances: values of :data:`~casadi_am.studies.robustness.DISTURBANCES` (wind,
            gust, payload, latency, noise) applied to the simulation settings.
    """

    scenario: Scenario
    method: str
    seed: int
    t_p: float | None = None
    options: dict[str, Any] = field(default_factory=dict)
    keep_series: bool = False
    allocation: dict[str, Any] = field(default_factory=dict)
    plant: str = DEFAULT_PLANT
    compiled: bool = False
    disturbances: dict[str, float] = field(default_factory=dict)


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Run ``spec`` in this process (its plant's simulator is built on first use)."""
    from ..model.chain import default_robot
    from ..sim.runner import run_scenario

    sims: dict[tuple[str, bool], Simulator] = _LOCAL.__dict__.setdefault("simulators", {})
    key = (spec.plant, spec.compiled)
    sim = sims.get(key)
    if sim is None:
        sim = sims[key] = Simulator(default_robot(), plant=spec.plant, compiled=spec.compiled)
    if spec.disturbances:
        from .robustness import disturbed_settings

        sim = sim.with_settings(disturbed_settings(sim.settings, spec.disturbances))
    scenario = spec.scenario
    if spec.options:
        methods = dict(scenario.methods)
        methods[spec.method] = {**methods.get(spec.method, {}), **spec.options}
        scenario = replace(scenario, methods=methods)
    if spec.allocation:
        scenario = scenario.with_allocation(spec.allocation)
    res = run_scenario(
        scenario, spec.method, spec.seed, t_p=spec.t_p, simulator=sim, compiled=spec.compiled
    )
    out: dict[str, Any] = {"scenario": scenario.name, "t_p": res.task.t_p, **res.summary()}
    if spec.keep_series:
        out["series"] = {"t": res.series["t"], "e": res.series["e"], "rho": res.series["rho"]}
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
        with ProcessPoolExecutor(max_workers=n) as pool:
            futures = {pool.submit(run_one, spec): i for i, spec in enumerate(specs)}
            for done, fut in enumerate(as_completed(futures), start=1):
                results[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(specs))
    return [r for r in results if r is not None]


def _run_dask(
    specs: Sequence[RunSpec], ex: Execution, progress: Callable[[int, int], None] | None
) -> list[dict[str, Any]]:
    """``run_many`` on a Dask cluster: one task per run, ``RETRIES`` retries each."""
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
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
        client = Client(ex.dask)
    try:
        futures = client.map(run_one, list(specs), pure=False, retries=RETRIES)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[dict[str, Any] | None] = [None] * len(specs)
        for done, fut in enumerate(dask_completed(futures), start=1):
            results[index[fut.key]] = fut.result()
            if progress:
                progress(done, len(specs))
        return [r for r in results if r is not None]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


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
    "run_many",
    "run_one",
    "statistics",
]
