"""The tuning protocol for the baselines (the paper gives no baseline gains).

Rule, applied to every method the same way: each method's free gains are chosen on a grid
to minimise the median of its own mean tracking error (time average of ``||e||``) over a set
of *tuning* seeds (1000, 1001, 1002 by default) that the evaluation seeds (0 to 20) never
use, with the same limits, allocator weights and plant for all. Ties (within 1 %) go to the
faster median convergence. The preset method has no free gains: ``Lambda`` and ``K`` are the
paper's and ``c`` comes from Lemma 1. ``casadi-am tune`` runs the protocol and prints the
``[methods.*]`` tables to record in the scenario files.

The allocation's own parameters (the effector-centric update's tilt gain, tilt lead and base
band, and the arm box's approach time) are shared by every method that ends in the
allocator, so they are chosen first, by a rule that favours no method: the allocation's job
is to make ``pdot_E`` follow ``pdot_E,d``, so the grid point with the smallest measured
``||Delta||`` wins (the mean over ``0..t_p`` of ``||pdot_E - pdot_E,d||``, median over the
tuning seeds, averaged over the three experiments and over the preset and CLIK methods;
ties within 1 % go to the smaller mean peak). The envelope is not looked at.
``casadi-am tune --allocation`` runs it and prints the ``[allocation]`` keys; the baselines
are then tuned on the chosen allocation.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from typing import Any

from ..sim.scenario import Scenario
from .parallel import Execution, RunSpec, run_many, statistics

TUNING_SEEDS = (1000, 1001, 1002)

GRIDS: dict[str, dict[str, list[Any]]] = {
    "clik": {"Kp": [0.5, 0.75, 1.0, 1.5, 2.0, 3.0]},
    "mpc": {"tracking_weight": [0.003, 0.01, 0.03, 0.1], "horizon": [5, 10, 20]},
}
"""The grids of free gains. CLIK: ``K_p`` [1/s]. MPC: the tracking weight ``q`` [1/s^2] (with
the allocator's effort weights, N = 1 gives an effective gain ``q dt / (q dt^2 + w)``, so
0.003 to 0.1 spans about 0.3 to 10 1/s) and the horizon ``N``."""


ALLOCATION_GRID: dict[str, list[Any]] = {
    "tilt_gain": [0.5, 0.75, 1.0],
    "tilt_lead": [0.0, 0.05, 0.1],
    "base_band": [0.02, 0.03, 0.05],
    "arm_approach_time": [0.3, 1.0, 2.0, 4.0],
}
"""The allocation grid: ``k_t`` [-], the tilt lead [s], the base band [m] and the arm box's
approach time [s] (see :mod:`casadi_am.allocation.update` and
:class:`~casadi_am.allocation.Limits`)."""

ALLOCATION_METHODS = ("preset", "clik")


def tune_allocation(
    scenarios: Sequence[Scenario],
    methods: Sequence[str] = ALLOCATION_METHODS,
    seeds: Sequence[int] = TUNING_SEEDS,
    grid: dict[str, list[Any]] | None = None,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run the allocation protocol (module docstring); returns the grid's scores and the
    chosen ``[allocation]`` keys."""
    grid = grid or ALLOCATION_GRID
    points = [dict(zip(grid, v, strict=True)) for v in itertools.product(*grid.values())]
    cells = [(sc, m) for sc in scenarios for m in methods]
    specs = [
        RunSpec(sc, m, seed, allocation=point)
        for point in points
        for sc, m in cells
        for seed in seeds
    ]
    results = iter(run_many(specs, jobs, progress))
    scored: list[dict[str, Any]] = []
    for point in points:
        means, peaks = [], []
        for _cell in cells:
            runs = [next(results) for _ in seeds]
            means.append(statistics([r["delta_sources"]["total"]["mean_m_s"] for r in runs]))
            peaks.append(statistics([r["delta_sources"]["total"]["peak_m_s"] for r in runs]))
        scored.append(
            {
                "allocation": point,
                "mean_delta_m_s": float(sum(m["median"] or 0.0 for m in means) / len(cells)),
                "peak_delta_m_s": float(sum(p["median"] or 0.0 for p in peaks) / len(cells)),
            }
        )
    best = min(e["mean_delta_m_s"] for e in scored)
    close = [e for e in scored if e["mean_delta_m_s"] <= 1.01 * best]
    chosen = min(close, key=lambda e: e["peak_delta_m_s"])
    return {
        "scenarios": [sc.name for sc in scenarios],
        "methods": list(methods),
        "seeds": list(seeds),
        "grid": scored,
        "chosen": chosen["allocation"],
    }


def tune(
    scenario: Scenario,
    methods: Sequence[str] = ("clik", "mpc"),
    seeds: Sequence[int] = TUNING_SEEDS,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run the protocol; returns per method the chosen options and the whole grid's scores."""
    plan: list[tuple[str, dict[str, Any]]] = []
    for method in methods:
        grid = GRIDS[method]
        for values in itertools.product(*grid.values()):
            plan.append((method, dict(zip(grid.keys(), values, strict=True))))
    specs = [RunSpec(scenario, m, s, options=opts) for m, opts in plan for s in seeds]
    results = run_many(specs, jobs, progress)
    out: dict[str, Any] = {"scenario": scenario.name, "seeds": list(seeds), "methods": {}}
    for i, (method, opts) in enumerate(plan):
        runs = results[i * len(seeds) : (i + 1) * len(seeds)]
        score = statistics([r["mean_error_m"] for r in runs])["median"]
        conv = statistics([r["convergence_time_s"] for r in runs])["median"]
        entry = out["methods"].setdefault(method, {"grid": []})
        entry["grid"].append({"options": opts, "mean_error_m": score, "convergence_time_s": conv})
    for entry in out["methods"].values():
        best = min(e["mean_error_m"] for e in entry["grid"])
        close = [e for e in entry["grid"] if e["mean_error_m"] <= 1.01 * best]
        chosen = min(
            close, key=lambda e: (e["convergence_time_s"] is None, e["convergence_time_s"] or 0.0)
        )
        entry["chosen"] = chosen["options"]
    return out


def toml_tables(result: dict[str, Any]) -> str:
    """The chosen options as TOML tables for a scenario file (``[methods.*]``, or
    ``[allocation]`` for :func:`tune_allocation`'s result)."""
    if "scenario" not in result:
        lines = [
            f"# chosen by `casadi-am tune --allocation` on {', '.join(result['scenarios'])}, "
            f"methods {', '.join(result['methods'])}, seeds {result['seeds']}",
            "[allocation]",
            *(f"{key} = {val!r}" for key, val in result["chosen"].items()),
        ]
        return "\n".join(lines) + "\n"
    lines = [
        f"# chosen by `casadi-am tune --scenario {result['scenario']}` on seeds {result['seeds']}"
    ]
    for method, entry in result["methods"].items():
        lines.append(f"[methods.{method}]")
        for key, val in entry["chosen"].items():
            lines.append(f"{key} = {val!r}")
    return "\n".join(lines) + "\n"


__all__ = [
    "ALLOCATION_GRID",
    "ALLOCATION_METHODS",
    "GRIDS",
    "TUNING_SEEDS",
    "toml_tables",
    "tune",
    "tune_allocation",
]
