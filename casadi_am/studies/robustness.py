"""``casadi-am robustness``: where the envelope promise holds, over a grid of disturbances.

The disturbances and their units are :data:`casadi_am.sim.disturbances.DISTURBANCES`.

For each cell of a two-dimensional grid and each method, ``runs`` seeded runs; per cell: the
fraction of runs inside the envelope at every step, the fraction converged by ``t_p``, the
median and 95th percentile of the terminal error (over the runs that converged), and, the
promise judged with the vehicle, the fraction of runs whose peak tilt stays within the flight
controller's limit (:data:`~casadi_am.model.platform.FLIGHT_CONTROLLER_TILT_DEG`, the
criterion of ``compare`` and ``carry``), the fraction both inside and within it, and the
cell's largest peak tilt.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers.registry import available_methods
from ..exceptions import ConfigurationError
from ..io import save_figure, to_json, write_csv, write_text
from ..model.platform import FLIGHT_CONTROLLER_TILT_DEG
from ..sim.disturbances import DISTURBANCES, check_disturbance
from ..sim.plants import DEFAULT_PLANT, require_plant
from ..sim.scenario import Scenario
from .compare import peak_tilt_max, run_row, within_tilt_limit
from .parallel import Execution, RunSpec, execution, run_many, statistics

METRICS = {
    "inside_fraction": "fraction of runs inside the envelope at every step",
    "converged_fraction": "fraction of runs converged by t_p",
    "terminal_median_m": "median terminal error [m]",
    "terminal_p95_m": "95th percentile of the terminal error [m]",
    "within_tilt_fraction": f"fraction of runs within the {FLIGHT_CONTROLLER_TILT_DEG:g} deg tilt",
    "inside_within_tilt_fraction": "fraction of runs inside the envelope and within the tilt",
}


def robustness(
    scenario: Scenario,
    x: tuple[str, Sequence[float]],
    y: tuple[str, Sequence[float]],
    methods: Sequence[str] | None = None,
    runs: int = 20,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    plant: str = DEFAULT_PLANT,
    first_seed: int = 0,
) -> dict[str, Any]:
    """The grid ``x`` by ``y`` (each ``(name, values)``) for every method, ``runs`` seeds per
    cell (``first_seed .. first_seed + runs - 1``; a tuning protocol takes its own seeds,
    1000 and up, apart from the evaluation's).

    Raises:
        ConfigurationError: a bad disturbance, the same one on both axes, an unknown method,
            a payload the scenario's vehicle cannot hover with.
    """
    xn, xv = x[0], check_disturbance(*x)
    yn, yv = y[0], check_disturbance(*y)
    if xn == yn:
        raise ConfigurationError(f"both axes are {xn!r}: choose two different disturbances")
    if "payload" in (xn, yn):  # before any run: a mass the vehicle cannot lift
        scenario.vehicle.platform.check_lift(max(xv if xn == "payload" else yv))
    methods = list(methods) if methods else available_methods()
    for m in methods:
        if m not in available_methods():
            raise ConfigurationError(
                f"unknown method {m!r}; available methods: {', '.join(available_methods())}"
            )
    require_plant(plant)
    cells = [(m, a, b) for m in methods for a in xv for b in yv]
    specs = [
        RunSpec(scenario, m, seed, plant=plant, disturbances={xn: a, yn: b})
        for m, a, b in cells
        for seed in range(first_seed, first_seed + runs)
    ]
    t0 = time.perf_counter()
    results = run_many(specs, jobs, progress)
    wall = time.perf_counter() - t0
    rows, per_run = [], []
    for i, (m, a, b) in enumerate(cells):
        group = results[i * runs : (i + 1) * runs]
        rows.append({"method": m, xn: a, yn: b, "runs": runs, **cell_metrics(group, scenario.t_p)})
        per_run += [{**run_row(r), xn: a, yn: b} for r in group]
    return {
        "scenario": scenario.name,
        "plant": plant,
        "methods": methods,
        "x": {"name": xn, "values": list(xv), "unit": DISTURBANCES[xn].unit},
        "y": {"name": yn, "values": list(yv), "unit": DISTURBANCES[yn].unit},
        "runs_per_cell": runs,
        "first_seed": first_seed,
        "deadline_s": execution(jobs).deadline,
        "cells": rows,
        "per_run": per_run,
        "wall_time_s": wall,
        "runs_per_second": len(specs) / wall,
    }


def cell_metrics(group: Sequence[dict[str, Any]], t_p: float) -> dict[str, Any]:
    """The metrics of one cell (see :data:`METRICS`) from its runs' summaries."""
    n = len(group)
    terminal = np.array([r["terminal_error_m"] for r in group if r["terminal_error_m"] is not None])
    conv = [r["convergence_time_s"] for r in group]
    inside = [r["envelope_violation_steps"] == 0 for r in group]
    within = [within_tilt_limit(r) for r in group]
    kept = [a and b for a, b in zip(inside, within, strict=True)]  # the promise, with the vehicle
    return {
        "inside_fraction": sum(inside) / n,
        "converged_fraction": sum(c is not None and c <= t_p + 1e-9 for c in conv) / n,
        "terminal_median_m": float(np.median(terminal)) if terminal.size else None,
        "terminal_p95_m": float(np.percentile(terminal, 95)) if terminal.size else None,
        "terminal_defined": int(terminal.size),
        "worst_envelope_ratio": float(max(r["worst_envelope_ratio"] for r in group)),
        # Theorem 1's quantity (||Delta - hat Delta||, ||Delta|| without an estimate) and the
        # share of the envelope its response z takes, medians over the cell's runs.
        "max_delta_error_norm": float(np.median([r["max_delta_error_norm"] for r in group])),
        "z_envelope_share": statistics([r.get("z_envelope_share") for r in group])["median"],
        "within_tilt_fraction": sum(within) / n,
        "inside_within_tilt_fraction": sum(kept) / n,
        "peak_tilt_max_deg": peak_tilt_max(group),
        "fallbacks": int(sum(r["fallbacks"] for r in group)),
        "deadline_misses": int(sum(r["deadline_misses"] for r in group)),
    }


def limits_of_promise(result: dict[str, Any], method: str = "preset") -> list[dict[str, Any]]:
    """For each value on the y axis, the smallest x at which ``method`` leaves its envelope in
    some run (``None``: it holds over the whole x range)."""
    xn, yn = result["x"]["name"], result["y"]["name"]
    out = []
    for b in result["y"]["values"]:
        broken = [
            c[xn]
            for c in result["cells"]
            if c["method"] == method and c[yn] == b and c["inside_fraction"] < 1.0
        ]
        out.append({yn: b, f"first_{xn}_outside": min(broken) if broken else None})
    return out


def write_results(result: dict[str, Any], out: Path) -> list[Path]:
    """``robustness.json``, ``robustness.csv`` (a row per cell), ``runs.csv`` (a row per
    run, with its cell's disturbances) and one heat map per metric in ``out`` (each written
    atomically)."""
    paths = [write_text(out / "robustness.json", to_json(result) + "\n")]
    paths.append(write_csv(out / "robustness.csv", result["cells"]))
    paths.append(write_csv(out / "runs.csv", result["per_run"]))
    for metric in METRICS:
        paths.append(plot_metric(result, metric, out / f"robustness_{metric}.png"))
    return paths


def plot_metric(result: dict[str, Any], metric: str, path: Path) -> Path:
    """A heat map of ``metric`` over the grid, one panel per method."""
    import matplotlib.pyplot as plt

    xn, yn = result["x"]["name"], result["y"]["name"]
    xv, yv = result["x"]["values"], result["y"]["values"]
    methods = result["methods"]
    fraction = metric.endswith("fraction")
    fig, axes = plt.subplots(
        1,
        len(methods),
        figsize=(3.4 * len(methods) + 1.2, 3.6),
        squeeze=False,
        layout="constrained",
    )
    grids = []
    for m in methods:
        grid = np.full((len(yv), len(xv)), np.nan)
        for c in result["cells"]:
            if c["method"] == m and c[metric] is not None:
                grid[yv.index(c[yn]), xv.index(c[xn])] = c[metric] * (1.0 if fraction else 100.0)
        grids.append(grid)
    finite = np.concatenate([g[np.isfinite(g)] for g in grids]) if grids else np.array([])
    vmin, vmax = (0.0, 1.0) if fraction else (0.0, float(finite.max()) if finite.size else 1.0)
    cmap = "RdYlGn" if fraction else "viridis"
    for ax, m, grid in zip(axes[0], methods, grids, strict=True):
        im = ax.imshow(grid, origin="lower", cmap=cmap, vmin=vmin, vmax=vmax, aspect="auto")
        for i in range(len(yv)):
            for j in range(len(xv)):
                if np.isfinite(grid[i, j]):
                    txt = f"{grid[i, j]:.2f}" if fraction else f"{grid[i, j]:.1f}"
                    ax.text(j, i, txt, ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(xv)), [f"{v:g}" for v in xv])
        ax.set_yticks(range(len(yv)), [f"{v:g}" for v in yv])
        ax.set_xlabel(f"{DISTURBANCES[xn].meaning} [{DISTURBANCES[xn].unit}]", fontsize=8)
        ax.set_title(m, fontsize=9)
    axes[0][0].set_ylabel(f"{DISTURBANCES[yn].meaning} [{DISTURBANCES[yn].unit}]", fontsize=8)
    label = METRICS[metric].replace("[m]", "[cm]")
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.9)
    fig.suptitle(
        f"{result['scenario']}: {label}, {result['runs_per_cell']} runs per cell", fontsize=9
    )
    path = save_figure(fig, path)
    plt.close(fig)
    return path


__all__ = [
    "METRICS",
    "cell_metrics",
    "limits_of_promise",
    "plot_metric",
    "robustness",
    "write_results",
]
