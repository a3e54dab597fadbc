"""``casadi-am carry``: the grasp-and-carry mission (:mod:`casadi_am.sim.carry`) with every
method, many seeds, each leg's statistics and the mission's promise (both legs inside their
envelopes), with a figure of one run per method across both legs."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

import matplotlib.pyplot as plt

from ..exceptions import ConfigurationError
from ..io import save_figure
from ..report import fmt
from ..sim.carry import Carry, CarryResult
from ..sim.plants import DEFAULT_PLANT
from ..sim.recording import AXES
from ..sim.scenario import Scenario
from .compare import method_runs, run_row, summarise
from .parallel import Execution, execution

LEGS = ("grasp", "carry")
"""The mission's legs, in the order they are flown."""


def grasp_and_carry(
    scenario: Scenario,
    runs: int = 21,
    methods: Sequence[str] | None = None,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    plant: str = DEFAULT_PLANT,
) -> tuple[dict[str, Any], dict[str, CarryResult]]:
    """Every method (the registered ones when ``None``) on ``scenario``'s grasp-and-carry
    mission, seeds ``0 .. runs-1``, on ``plant``.

    Returns ``(summary, first)``: per method each leg's statistics
    (:func:`~casadi_am.studies.compare.summarise`) and ``runs_inside_both``, every leg's row
    (``per_run``: :func:`~casadi_am.studies.compare.run_row` with the mission's ``seed``,
    the ``leg`` and the seed of its draws, ``leg_seed``), and per method the mission of seed
    0, for figures.

    Raises:
        ConfigurationError: a scenario without ``[carry]``.
        UnknownPlantError: ``plant`` is not registered.
    """
    scenario.carry_leg()  # raises without [carry], naming the file
    c = cast(Carry, scenario.carry)
    groups = method_runs(scenario, runs, methods, jobs, progress, plant, carry=True)
    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "plant": plant,
        "runs": runs,
        "payload_kg": c.payload,
        "carry_target": c.target.tolist(),
        "carry_t_p": c.t_p,
        "dispersion": execution(jobs).dispersion,
        "methods": {},
        "per_run": [
            {**run_row(r[leg]), "seed": r["seed"], "leg": leg, "leg_seed": r[leg]["seed"]}
            for group in groups.values()
            for r in group
            for leg in LEGS
        ],
    }
    first: dict[str, CarryResult] = {}
    for m, group in groups.items():
        summary["methods"][m] = {
            **{leg: summarise([r[leg] for r in group]) for leg in LEGS},
            "runs": runs,
            "runs_inside_both": sum(r["inside_both"] for r in group),
            "runs_crashed": sum(r["crashed"] for r in group),
        }
        first[m] = group[0]["result"]
    return summary, first


def plot_carry(summary: dict[str, Any], first: dict[str, CarryResult], out: Path) -> Path:
    """Each axis' error over both legs of each method's mission of seed 0, with the
    envelope ``+-rho`` of each leg and the grasp marked: ``carry_<plant>.png`` in ``out``."""
    if not first:
        raise ConfigurationError("no mission to draw: expected at least one method's run")
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.4), sharex=True)
    switch = 0.0
    for k, (method, mission) in enumerate(first.items()):
        switch = float(mission.grasp.series["t"][-1] + mission.grasp.series["t"][1])
        for offset, leg in ((0.0, mission.grasp), (switch, mission.carry)):
            t, e, rho = leg.series["t"] + offset, leg.series["e"], leg.series["rho"]
            for i, ax in enumerate(axes):
                ax.plot(t, e[:, i], color=f"C{k}", lw=1.0, label=method if offset else None)
                if k == 0:
                    ax.plot(t, rho[:, i], "k--", lw=0.8)
                    ax.plot(t, -rho[:, i], "k--", lw=0.8)
    for i, ax in enumerate(axes):
        ax.axvline(switch, color="0.4", ls=":", lw=0.9)
        ax.set_ylabel(f"$e_{AXES[i]}$ [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("t [s] (dotted: the grasp; the object attached, the carry's task set)")
    fig.suptitle(
        f"{summary['scenario']}: grasp, then carry {summary['payload_kg']:g} kg on "
        f"{summary['plant']} (seed 0; dashed: each leg's envelope)",
        fontsize=9,
    )
    fig.tight_layout()
    path = save_figure(fig, out / f"carry_{summary['plant']}.png")
    plt.close(fig)
    return path


def carry_section(per_plant: dict[str, dict[str, Any]]) -> list[str]:
    """The report's grasp-and-carry section (Markdown lines): per plant and method, the
    mission's promise and the carry leg's medians, from :func:`grasp_and_carry`'s summaries
    (``per_run`` not needed)."""
    if not per_plant:
        return []
    one = next(iter(per_plant.values()))
    target = ", ".join(f"{v:g}" for v in one["carry_target"])
    lines = [
        f"## Beyond the paper: grasp and carry ({one['runs']} runs per method and plant)",
        "",
        f"Example 2's grasp, then the object ({one['payload_kg']:g} kg, unknown to the flight",
        f"controller and to the kinematic controllers) carried to [{target}] m within",
        f"t_p = {one['carry_t_p']:g} s inside the carry's own envelope, flown on from the",
        "grasp's final state (not re-trimmed: the flight controller's integrator takes up the",
        "weight as it comes). The promise is both legs inside their envelopes.",
        "",
        "| plant | method | both legs inside | grasp inside | carry inside |"
        " carry mean error [cm] | carry convergence [s] | carry terminal [cm] |"
        " carry worst e/rho | carry peak tilt [deg] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for plant, summary in per_plant.items():
        for m, s in summary["methods"].items():
            g, c = s["grasp"], s["carry"]
            tilt = c["peak_tilt_max_deg"]
            lines.append(
                f"| {plant} | {m} | {s['runs_inside_both']}/{s['runs']} | "
                f"{g['runs_inside_envelope']}/{g['runs']} | "
                f"{c['runs_inside_envelope']}/{c['runs']} | "
                f"{fmt(c['mean_error_m']['median'], 100)} |"
                f" {fmt(c['convergence_time_s']['median'])} | "
                f"{fmt(c['terminal_error_m']['median'], 100)} | {c['worst_envelope_ratio']:.2f} | "
                f"{'-' if tilt is None else f'{tilt:.1f}'} |"
            )
    lines += ["", *(f"![grasp and carry on {p}](carry_{p}.png)" for p in per_plant), ""]
    return lines


__all__ = ["LEGS", "carry_section", "grasp_and_carry", "plot_carry"]
