"""Many closed-loop runs, in parallel processes, with a progress callback.

Each worker process builds its own :class:`~casadi_am.sim.Simulator` once (CasADi objects
do not cross process boundaries) and returns plain data: the run's summary and a thin time
series (time and error) for figures. A run depends only on its :class:`RunSpec`, so the
numbers do not depend on the number of processes or the order of completion.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..sim.plants import DEFAULT_PLANT
from ..sim.scenario import Scenario
from ..sim.simulator import Simulator

_SIMULATORS: dict[str, Simulator] = {}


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
    """

    scenario: Scenario
    method: str
    seed: int
    t_p: float | None = None
    options: dict[str, Any] = field(default_factory=dict)
    keep_series: bool = False
    allocation: dict[str, Any] = field(default_factory=dict)
    plant: str = DEFAULT_PLANT


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Run ``spec`` in this process (its plant's simulator is built on first use)."""
    from ..model.chain import default_robot
    from ..sim.runner import run_scenario

    sim = _SIMULATORS.get(spec.plant)
    if sim is None:
        sim = _SIMULATORS[spec.plant] = Simulator(default_robot(), plant=spec.plant)
    scenario = spec.scenario
    if spec.options:
        methods = dict(scenario.methods)
        methods[spec.method] = {**methods.get(spec.method, {}), **spec.options}
        scenario = replace(scenario, methods=methods)
    if spec.allocation:
        scenario = scenario.with_allocation(spec.allocation)
    res = run_scenario(scenario, spec.method, spec.seed, t_p=spec.t_p, simulator=sim)
    out: dict[str, Any] = {"scenario": scenario.name, "t_p": res.task.t_p, **res.summary()}
    if spec.keep_series:
        out["series"] = {"t": res.series["t"], "e": res.series["e"], "rho": res.series["rho"]}
    return out


def default_jobs() -> int:
    """The number of processes to use by default: the machine's cores."""
    return max(1, os.cpu_count() or 1)


def run_many(
    specs: Sequence[RunSpec],
    jobs: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every spec; results in the order of ``specs``.

    Args:
        specs: the runs.
        jobs: processes (1 runs in this process); the core count by default.
        progress: called as ``progress(done, total)``.
    """
    jobs = jobs or default_jobs()
    results: list[dict[str, Any] | None] = [None] * len(specs)
    if jobs == 1:
        for i, spec in enumerate(specs):
            results[i] = run_one(spec)
            if progress:
                progress(i + 1, len(specs))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(run_one, spec): i for i, spec in enumerate(specs)}
            for done, fut in enumerate(as_completed(futures), start=1):
                results[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(specs))
    return [r for r in results if r is not None]


def statistics(values: Sequence[float | None]) -> dict[str, float | int | None]:
    """Median, standard deviation, and count of the defined values (``None`` = undefined)."""
    arr = np.array([v for v in values if v is not None], dtype=float)
    if arr.size == 0:
        return {"median": None, "std": None, "n": 0}
    return {"median": float(np.median(arr)), "std": float(np.std(arr)), "n": int(arr.size)}


__all__ = ["RunSpec", "default_jobs", "run_many", "run_one", "statistics"]
