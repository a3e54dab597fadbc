"""``casadi-am compare`` and ``sweep-tp``: the paper's comparison and preset-time sweep."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ..controllers.registry import available_methods
from ..io import save_figure
from ..model.platform import FLIGHT_CONTROLLER_TILT_DEG
from ..sim.effort import EffortMetrics
from ..sim.plants import DEFAULT_PLANT, require_plant
from ..sim.recording import AXES, SimulationResult
from ..sim.scenario import Scenario
from .parallel import Execution, RunSpec, execution, run_many, statistics

METRICS = ("mean_error_m", "convergence_time_s", "terminal_error_m")
EFFORT = ("first_entry_s", *(f.name for f in fields(EffortMetrics)))
"""The figures beside :data:`METRICS` in a group's statistics: the other convergence
definition, effort and safety, and the terminal error's split (:mod:`casadi_am.sim.effort`)."""


def within_tilt_limit(run: dict[str, Any]) -> bool:
    """Whether a run's summary records a peak tilt within the flight controller's limit
    (:data:`~casadi_am.model.platform.FLIGHT_CONTROLLER_TILT_DEG`); a run that records none
    is not counted within it. The criterion by which the studies judge a run with the
    vehicle, beside its envelope."""
    tilt = run.get("peak_tilt_deg")
    return tilt is not None and tilt <= FLIGHT_CONTROLLER_TILT_DEG


def peak_tilt_max(runs: Sequence[dict[str, Any]]) -> float | None:
    """The largest peak tilt [deg] the runs' summaries record (``None``: none records one)."""
    return max(
        (r["peak_tilt_deg"] for r in runs if r.get("peak_tilt_deg") is not None), default=None
    )


def summarise(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Statistics of a group of runs (median, std, count per metric; envelope and QP facts)."""
    out: dict[str, Any] = {m: statistics([r[m] for r in runs]) for m in METRICS}
    out.update({m: statistics([r.get(m) for r in runs]) for m in EFFORT})
    out["runs"] = len(runs)
    out["runs_inside_envelope"] = sum(r["envelope_violation_steps"] == 0 for r in runs)
    out["runs_converged"] = sum(r["convergence_time_s"] is not None for r in runs)
    out["worst_envelope_ratio"] = max(r["worst_envelope_ratio"] for r in runs)
    out["peak_tilt_max_deg"] = peak_tilt_max(runs)
    out["runs_within_tilt_limit"] = sum(within_tilt_limit(r) for r in runs)
    out["fallbacks"] = sum(r["fallbacks"] for r in runs)
    out["deadline_misses"] = sum(r["deadline_misses"] for r in runs)
    out["qp_solve_us_median"] = float(np.median([r["qp_solve_us_median"] for r in runs]))
    out["max_delta_norm"] = float(np.median([r["max_delta_norm"] for r in runs]))
    out["max_delta_error_norm"] = float(np.median([r["max_delta_error_norm"] for r in runs]))
    out["z_envelope_share"] = statistics([r.get("z_envelope_share") for r in runs])["median"]
    out["delta_sources"] = _delta_medians([r.get("delta_sources") for r in runs])
    designed = [r["preset_trajectory"] for r in runs if r.get("preset_trajectory")]
    out["preset_trajectory"] = (
        {m: statistics([d[m] for d in designed]) for m in METRICS} if designed else None
    )
    return out


def run_row(run: dict[str, Any]) -> dict[str, Any]:
    """One run's summary as a flat row: its scalar entries (seed, method, plant, every
    metric) as they are, a 3-vector as three columns ``<name>_x, _y, _z``, the drawn flight
    (``flight``, with a dispersion) as ``flight_<name>`` columns; other nested records
    (``delta_sources``, ``preset_trajectory``, ``warnings``) and the run itself left out."""
    row: dict[str, Any] = {}
    for key, value in run.items():
        if key == "flight" and isinstance(value, dict):
            row.update({f"flight_{name}": v for name, v in value.items()})
        if isinstance(value, bool | int | float | str) or value is None:
            row[key] = value
        elif isinstance(value, list | tuple) and len(value) == 3 and key != "warnings":
            row.update({f"{key}_{ax}": v for ax, v in zip(AXES, value, strict=True)})
    return row


def _delta_medians(summaries: Sequence[dict[str, Any] | None]) -> dict[str, Any] | None:
    """Per source of ``Delta``, the median over runs of each figure of
    :func:`casadi_am.sim.delta.summarize` (``None`` when no run has a decomposition)."""
    present = [d for d in summaries if d]
    if not present:
        return None
    return {
        source: {
            key: float(np.median([d[source][key] for d in present])) for key in present[0][source]
        }
        for source in present[0]
    }


def compare(
    scenario: Scenario,
    runs: int = 21,
    methods: Sequence[str] | None = None,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    plant: str = DEFAULT_PLANT,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Every method (the registered ones when ``None``) on ``scenario`` with seeds
    ``0 .. runs-1``, on ``plant``.

    Returns ``(summary, first)``: the JSON-ready summary (each method's statistics, and
    ``per_run``: every run's row, :func:`run_row`) and, per method, the run of seed 0
    (:class:`~casadi_am.sim.recording.SimulationResult`), for figures.
    """
    groups = method_runs(scenario, runs, methods, jobs, progress, plant)
    results = [r for group in groups.values() for r in group]
    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "plant": plant,
        "runs": runs,
        "deadline_s": execution(jobs).deadline,
        "dispersion": execution(jobs).dispersion,
        "methods": {},
    }
    summary["per_run"] = [run_row(r) for r in results]
    first: dict[str, SimulationResult] = {}
    for m, group in groups.items():
        summary["methods"][m] = summarise(group)
        first[m] = group[0]["result"]
    return summary, first


def method_runs(
    scenario: Scenario,
    runs: int,
    methods: Sequence[str] | None,
    jobs: Execution | int | None,
    progress: Callable[[int, int], None] | None,
    plant: str,
    carry: bool = False,
) -> dict[str, list[dict[str, Any]]]:
    """Every method's runs (the registered methods when ``None``) on ``scenario``, seeds
    ``0 .. runs-1``, on ``plant``, in one batch (``carry``: its grasp-and-carry missions):
    per method, the run summaries in seed order, seed 0's with its ``"result"``.

    Raises:
        UnknownPlantError: ``plant`` is not registered.
    """
    names = list(methods) if methods else available_methods()
    require_plant(plant)
    specs = [
        RunSpec(scenario, m, s, keep_result=(s == 0), plant=plant, carry=carry)
        for m in names
        for s in range(runs)
    ]
    results = run_many(specs, jobs, progress)
    return {m: results[i * runs : (i + 1) * runs] for i, m in enumerate(names)}


def sweep_tp(
    scenario: Scenario,
    t_ps: Sequence[float],
    runs: int = 21,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    plant: str = DEFAULT_PLANT,
) -> dict[str, Any]:
    """The preset method on ``scenario`` for each preset time, seeds ``0 .. runs-1``, on
    ``plant``: each preset time's statistics, and every run's row (``per_run``,
    :func:`run_row`)."""
    require_plant(plant)
    specs = [
        RunSpec(scenario, "preset", s, t_p=float(t), plant=plant) for t in t_ps for s in range(runs)
    ]
    results = run_many(specs, jobs, progress)
    out: dict[str, Any] = {"scenario": scenario.name, "plant": plant, "runs": runs, "t_p": {}}
    for i, t in enumerate(t_ps):
        out["t_p"][str(float(t))] = summarise(results[i * runs : (i + 1) * runs])
    out["per_run"] = [run_row(r) for r in results]
    return out


def plot_comparison(
    summary: dict[str, Any], runs: dict[str, SimulationResult], out: Path
) -> list[Path]:
    """As the paper's Fig. 3 (b) and (c): ``||e||`` over time per method (``runs``: each
    method's run of seed 0, as :func:`compare` returns them), and the statistics of mean error
    and convergence time."""
    paths = []
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for m, r in runs.items():
        ax.semilogy(r.series["t"], np.linalg.norm(r.series["e"], axis=1), label=m)
    first = next(iter(runs.values())).series
    ax.semilogy(
        first["t"],
        np.linalg.norm(first["rho"], axis=1),
        "k--",
        lw=0.9,
        label=r"envelope $\|\rho(t)\|$",
    )
    rho_inf = float(np.linalg.norm(first["rho"][-1]))
    ax.axhline(rho_inf, color="k", ls=":", lw=0.8, label=r"$\|\rho_\infty\|$")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\|e\|$ [m]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"{summary['scenario']}: tracking error (seed 0)")
    fig.tight_layout()
    paths.append(save_figure(fig, out / "compare_error.png"))
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.4))
    names = list(summary["methods"])
    for ax, key, label in zip(
        axes,
        ("mean_error_m", "convergence_time_s"),
        ("median mean error [m]", "median convergence time [s]"),
        strict=True,
    ):
        med = [summary["methods"][m][key]["median"] or np.nan for m in names]
        sd = [summary["methods"][m][key]["std"] or 0.0 for m in names]
        ax.bar(names, med, yerr=sd, color=["C0", "C1", "C2"][: len(names)], capsize=4)
        ax.set_title(label, fontsize=9)  # a short title: a long one ran past the figure
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(
        f"{summary['scenario']} on {summary['plant']}, {summary['runs']} runs per method "
        "(bars: median; error bars: standard deviation)",
        fontsize=9,
    )
    fig.tight_layout()
    paths.append(save_figure(fig, out / "compare_statistics.png"))
    plt.close(fig)
    return paths


def plot_sweep(result: dict[str, Any], out: Path, paper: dict[float, float]) -> Path:
    """Terminal tracking error against preset time (as the paper's Fig. 3 (d))."""
    t_ps = [float(t) for t in result["t_p"]]
    med = [result["t_p"][str(t)]["terminal_error_m"]["median"] or np.nan for t in t_ps]
    sd = [result["t_p"][str(t)]["terminal_error_m"]["std"] or 0.0 for t in t_ps]
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.errorbar(
        t_ps,
        np.array(med) * 100,
        yerr=np.array(sd) * 100,
        marker="o",
        capsize=4,
        label="this simulator (median, error bar: sd)",
    )
    # The paper reports two values (5 s and 20 s): drawn as points, not as a line through
    # values it never gave.
    ax.plot(list(paper), [v * 100 for v in paper.values()], "ks", label="paper (Gazebo)")
    ax.set_xlabel("preset time t_p [s]")
    ax.set_ylabel("terminal error [cm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = save_figure(fig, out / "sweep_tp.png")
    plt.close(fig)
    return path


__all__ = [
    "compare",
    "method_runs",
    "plot_comparison",
    "plot_sweep",
    "run_row",
    "summarise",
    "sweep_tp",
]
