"""``casadi-am pareto``: what each method's error costs the vehicle, over its own knob.

Each method's knobs are swept over their grids (:data:`PARETO_GRIDS`: the tuning grids,
CLIK's ``K_p`` and ``K_d`` and the MPC's ``q`` and ``N``, and for the preset method its
``t_p`` and a factor on ``rho0``, whose Lemma 1 ``c`` sets how hard the start is), every
point run on the same seeds; a point's figures are the medians over its seeds of the paper's
metrics (:data:`METRICS`) and of the effort measures (:data:`EFFORT`). For a metric against an
effort measure (both: lower is better) a method's **front** is its points that no other point
of the same method beats on both (sorted by effort, the running minimum of the metric). A
comparison at equal effort reads the fronts at the same abscissa: a method whose front lies
below another's gives less error for the same tilt, acceleration or speed.

A point **keeps the envelope** when every seed's run stays inside it at every step; the figure
draws those filled and the others hollow.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ..io import save_figure, to_json, write_csv, write_text
from ..sim.scenario import Scenario
from .parallel import Execution, statistics
from .tuning import GRIDS, TILT_LIMIT_DEG, grid_runs

PARETO_GRIDS: dict[str, dict[str, list[Any]]] = {
    **GRIDS,
    "preset": {"t_p": GRIDS["preset"]["t_p"], "rho0_scale": [0.75, 1.0, 1.5]},
}
"""The tuning grids (:data:`~casadi_am.studies.tuning.GRIDS`), the preset method's with a
second axis: ``rho0_scale`` [-], a factor on the task's ``rho0`` (a tighter start makes Lemma
1's ``c`` larger, the start harder and the error smaller; a looser one the other way)."""
METRICS = ("mean_error_m", "convergence_time_s", "terminal_error_m")
"""The figures on the fronts' ordinate."""
EFFORT = ("peak_tilt_deg", "peak_base_acceleration_m_s2", "peak_effector_speed_m_s")
"""The effort measures on the fronts' abscissa (:mod:`casadi_am.sim.effort`)."""
LABELS = {
    "mean_error_m": "mean error [m]",
    "convergence_time_s": "convergence time [s]",
    "terminal_error_m": "terminal error [m]",
    "peak_tilt_deg": "peak base tilt [deg]",
    "peak_base_acceleration_m_s2": "peak base acceleration [m/s^2]",
    "peak_effector_speed_m_s": "peak effector speed [m/s]",
}


def pareto(
    scenario: Scenario,
    methods: Sequence[str] = tuple(PARETO_GRIDS),
    seeds: Sequence[int] = (0, 1, 2),
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    grids: dict[str, dict[str, list[Any]]] | None = None,
) -> dict[str, Any]:
    """Sweep ``methods`` over their grids on ``seeds`` (module docstring): every point's
    medians, whether it kept the envelope, and each method's fronts per metric and effort
    measure (indices into its points).

    Raises:
        ConfigurationError: a method without a grid.
    """
    points: list[dict[str, Any]] = []
    grids = grids or PARETO_GRIDS
    for method, opts, runs in grid_runs(scenario, methods, seeds, jobs, progress, grids):
        row: dict[str, Any] = {"method": method, "options": opts}
        for key in (*METRICS, *EFFORT):
            row[key] = statistics([r.get(key) for r in runs])["median"]
        row["runs"] = len(runs)
        row["runs_inside_envelope"] = sum(r["envelope_violation_steps"] == 0 for r in runs)
        row["kept_envelope"] = row["runs_inside_envelope"] == len(runs)
        points.append(row)
    fronts = {
        m: {
            f"{metric}:{effort}": front([p for p in points if p["method"] == m], metric, effort)
            for metric in METRICS
            for effort in EFFORT
        }
        for m in dict.fromkeys(p["method"] for p in points)
    }
    return {
        "scenario": scenario.name,
        "seeds": list(seeds),
        "tilt_limit_deg": TILT_LIMIT_DEG,
        "points": points,
        "fronts": fronts,
    }


def front(points: Sequence[dict[str, Any]], metric: str, effort: str) -> list[int]:
    """Indices (into ``points``) of the points no other beats on both ``metric`` and
    ``effort`` (lower is better for both; a point without a value is on no front), sorted
    by effort."""
    defined = [i for i, p in enumerate(points) if p[metric] is not None and p[effort] is not None]
    order = sorted(defined, key=lambda i: (points[i][effort], points[i][metric]))
    out, best = [], np.inf
    for i in order:
        if points[i][metric] < best:
            out.append(i)
            best = points[i][metric]
    return out


def _options(opts: dict[str, Any]) -> str:
    return " ".join(f"{k}={v}" for k, v in opts.items())


def write_results(result: dict[str, Any], out: Path) -> list[Path]:
    """``pareto.json``, ``pareto.csv`` (a row per point) and ``pareto.png`` (each metric
    against each effort measure, a colour per method, its front drawn; filled points kept the
    envelope in every seed, hollow ones did not; the tilt limit marked) in ``out``."""
    paths = [write_text(out / "pareto.json", to_json(result) + "\n")]
    cols = ["method", "options", *METRICS, *EFFORT, "runs", "runs_inside_envelope"]
    rows = [{**p, "options": _options(p["options"])} for p in result["points"]]
    paths.append(write_csv(out / "pareto.csv", rows, cols))
    fig, grid = plt.subplots(len(METRICS), len(EFFORT), figsize=(13, 10))
    methods = list(result["fronts"])
    for r, metric in enumerate(METRICS):
        for c, effort in enumerate(EFFORT):
            ax = grid[r, c]
            for k, m in enumerate(methods):
                pts = [p for p in result["points"] if p["method"] == m]
                _draw_method(
                    ax, pts, result["fronts"][m][f"{metric}:{effort}"], metric, effort, k, m
                )
            if metric == "terminal_error_m":  # centimetres beside a few runs that diverge
                ax.set_yscale("log")
            if effort == "peak_tilt_deg":
                ax.axvline(result["tilt_limit_deg"], color="k", ls=":", lw=1.0)
            ax.set_xlabel(LABELS[effort])
            ax.set_ylabel(LABELS[metric])
            ax.grid(alpha=0.3)
    grid[0, 0].legend(fontsize=8)
    fig.suptitle(
        f"{result['scenario']}: each method over its knobs, medians of {len(result['seeds'])} "
        "seeds (filled: envelope kept in every seed; dotted: the tilt limit)",
        fontsize=10,
    )
    fig.tight_layout()
    paths.append(save_figure(fig, out / "pareto.png"))
    plt.close(fig)
    return paths


def _draw_method(
    ax: Any,
    pts: list[dict[str, Any]],
    on_front: list[int],
    metric: str,
    effort: str,
    k: int,
    name: str,
) -> None:
    """One method's points (filled where the envelope was kept) and its front on ``ax``."""
    color = f"C{k}"
    drawn = [p for p in pts if p[metric] is not None and p[effort] is not None]
    for kept in (True, False):  # one collection each (a scatter call per point took 1 s)
        group = [p for p in drawn if bool(p["kept_envelope"]) == kept]
        if group:
            ax.scatter(
                [p[effort] for p in group],
                [p[metric] for p in group],
                s=28,
                facecolors=color if kept else "none",
                edgecolors=color,
            )
    xs = [pts[i][effort] for i in on_front]
    ys = [pts[i][metric] for i in on_front]
    ax.plot(xs, ys, color=color, lw=1.2, label=name)


__all__ = ["EFFORT", "METRICS", "PARETO_GRIDS", "front", "pareto", "write_results"]
