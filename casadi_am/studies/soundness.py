"""``casadi-am soundness``: how often the designer's verdict (:mod:`casadi_am.tracking.feasibility`)
is right in closed loop.

``N`` reachable tasks are drawn from a seeded generator around the static-point experiment's
start (a target 0.2-3 m away, at most 20 deg above or below the horizontal; ``t_p`` 2-15 s;
``rho_inf`` 1-5 cm; ``rho0 = (1 + f) |e0| + 2 rho_inf`` with ``f`` 0.05-1.5, from tight to
loose).
The designer judges each; every task runs with the preset method for ``K`` seeds (the refused
ones too, to see whether refusing was right), and each refused task once more at the preset
time the designer suggested (``SUGGESTION_FACTOR`` times the smallest feasible one). Reported:

- **accepted**: the fraction of tasks the designer accepts;
- **soundness**: the fraction of accepted tasks that kept their envelope in every seed;
- **precision of refusal**: the fraction of refused tasks that broke it in some seed;
- **soundness at the suggested preset time**: the fraction of refused tasks that kept it at
  the suggested ``t_p`` in every seed;
- each of the soundness figures **within the tilt limit** too, the verdict judged with the
  vehicle: a task counts only where every seed also kept its peak tilt within the flight
  controller's limit (:func:`~casadi_am.studies.compare.within_tilt_limit`), with each task's
  largest peak tilt in its row.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ..exceptions import ConfigurationError, EnvelopeError
from ..io import save_figure, to_json, write_csv, write_text
from ..sim.plants import DEFAULT_PLANT, require_plant
from ..sim.scenario import Scenario, load_scenario
from .compare import peak_tilt_max, within_tilt_limit
from .parallel import Execution, RunSpec, run_many

DISTANCE = (0.2, 3.0)
"""Range of the target's distance from the start [m]."""
ELEVATION = np.deg2rad(20.0)
"""Largest angle of the move above or below the horizontal [rad] (keeps every target inside
the flight volume from the static point's start)."""
T_P = (2.0, 15.0)
"""Range of the preset time [s]."""
RHO_INF = (0.01, 0.05)
"""Range of the steady-state half-width [m] (the same on every axis)."""
RHO0_FACTOR = (0.05, 1.5)
"""Range of ``f`` in ``rho0 = (1 + f) |e0| + 2 rho_inf``."""
SETTLE = 7.0
"""[s] simulated after ``t_p``: the terminal window (5 s) and a margin."""


def draw_tasks(n: int, seed: int = 0, template: Scenario | None = None) -> list[Scenario]:
    """``n`` tasks (module docstring), each a copy of ``template`` (static-point by default)
    with another target, preset time and envelope, named ``task-<i>``."""
    if n < 1:
        raise ConfigurationError(f"--tasks {n}: expected at least 1 task")
    base = template or load_scenario("static-point")
    rng = np.random.default_rng(seed)
    tasks = []
    for i in range(n):
        azimuth = rng.uniform(0.0, 2 * np.pi)
        elevation = rng.uniform(-ELEVATION, ELEVATION)
        u = np.array(
            [
                np.cos(elevation) * np.cos(azimuth),
                np.cos(elevation) * np.sin(azimuth),
                np.sin(elevation),
            ]
        )
        target = base.start + rng.uniform(*DISTANCE) * u
        t_p = float(rng.uniform(*T_P))
        rho_inf = np.full(3, rng.uniform(*RHO_INF))
        rho0 = (1.0 + rng.uniform(*RHO0_FACTOR)) * np.abs(base.start - target) + 2.0 * rho_inf
        tasks.append(
            replace(
                base,
                name=f"task-{i}",
                description="drawn by casadi-am soundness",
                target=target,
                t_p=t_p,
                rho0=rho0,
                rho_inf=rho_inf,
                duration=t_p + SETTLE,
                paper_c=None,
                example=None,
            )
        )
    return tasks


def _verdicts(tasks: list[Scenario], plant: str) -> list[dict[str, Any] | None]:
    """The designer's verdict on each task for the vehicle on ``plant`` (``None`` where no
    envelope can be designed)."""
    out: list[dict[str, Any] | None] = []
    for sc in tasks:
        try:
            out.append(sc.feasibility(plant=plant).as_dict())
        except EnvelopeError:
            out.append(None)
    return out


def soundness(
    n_tasks: int = 200,
    seeds: int = 5,
    seed: int = 0,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    plant: str = DEFAULT_PLANT,
) -> dict[str, Any]:
    """Draw ``n_tasks`` tasks (generator seed ``seed``), judge them, run each for ``seeds``
    noise seeds (and the refused ones at the suggested preset time), and report (module
    docstring)."""
    require_plant(plant)
    if seeds < 1:
        raise ConfigurationError(f"--seeds {seeds}: expected at least 1 seed")
    tasks = draw_tasks(n_tasks, seed)
    verdicts = _verdicts(tasks, plant)
    runs: list[tuple[int, str, Scenario]] = []  # (task, "asked" | "suggested", scenario)
    for i, (sc, v) in enumerate(zip(tasks, verdicts, strict=True)):
        if v is None:
            continue
        runs.append((i, "asked", sc))
        suggested = v["suggested_t_p_s"]
        if not v["feasible"] and suggested is not None:
            runs.append((i, "suggested", replace(sc, t_p=suggested, duration=suggested + SETTLE)))
    specs = [RunSpec(sc, "preset", s, plant=plant) for _, _, sc in runs for s in range(seeds)]
    results = run_many(specs, jobs, progress)
    rows = []
    for j, (i, kind, sc) in enumerate(runs):
        group = results[j * seeds : (j + 1) * seeds]
        v = verdicts[i]
        assert v is not None
        rows.append(
            {
                "task": sc.name,
                "kind": kind,
                "distance_m": float(np.linalg.norm(sc.start - sc.target)),
                "t_p_s": sc.t_p,
                "rho_inf_m": float(sc.rho_inf[0]),
                "feasible": bool(v["feasible"]),
                "min_feasible_t_p_s": v["min_feasible_t_p_s"],
                "suggested_t_p_s": v["suggested_t_p_s"],
                "kept": all(r["envelope_violation_steps"] == 0 for r in group),
                "worst_envelope_ratio": max(r["worst_envelope_ratio"] for r in group),
                "within_tilt": all(within_tilt_limit(r) for r in group),
                "peak_tilt_max_deg": peak_tilt_max(group),
            }
        )
    return {
        "tasks": n_tasks,
        "seeds": seeds,
        "generator_seed": seed,
        "plant": plant,
        "no_design": sum(v is None for v in verdicts),
        **summarise(rows),
        "rows": rows,
    }


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The four fractions of the module docstring from the per-task rows (``None`` where
    there is nothing to count)."""

    def fraction(sel: list[bool]) -> float | None:
        return None if not sel else float(np.mean(sel))

    def flown(r: dict[str, Any]) -> bool:  # kept the envelope within the tilt limit
        return bool(r["kept"] and r["within_tilt"])

    asked = [r for r in rows if r["kind"] == "asked"]
    accepted = [r for r in asked if r["feasible"]]
    refused = [r for r in asked if not r["feasible"]]
    suggested = [r for r in rows if r["kind"] == "suggested"]
    return {
        "accepted": len(accepted),
        "refused": len(refused),
        "accepted_fraction": fraction([r["feasible"] for r in asked]),
        "soundness": fraction([r["kept"] for r in accepted]),
        "precision_of_refusal": fraction([not r["kept"] for r in refused]),
        "soundness_at_suggested_t_p": fraction([r["kept"] for r in suggested]),
        "soundness_within_tilt": fraction([flown(r) for r in accepted]),
        "soundness_at_suggested_t_p_within_tilt": fraction([flown(r) for r in suggested]),
    }


def write_results(result: dict[str, Any], out: Path) -> list[Path]:
    """``soundness.json``, ``soundness.csv`` (a row per task and kind) and
    ``soundness.png`` (the tasks in the plane of distance and preset time, by verdict and
    outcome) in ``out``."""
    paths = [write_text(out / "soundness.json", to_json(result) + "\n")]
    rows = result["rows"]  # an empty study still writes its header
    paths.append(write_csv(out / "soundness.csv", rows, None if rows else ["task"]))
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    styles = {
        (True, True): ("C2", "o", "accepted, kept"),
        (True, False): ("C3", "o", "accepted, broke"),
        (False, False): ("C0", "x", "refused, broke"),
        (False, True): ("C1", "x", "refused, kept"),
    }
    asked = [r for r in result["rows"] if r["kind"] == "asked"]
    for (feasible, kept), (color, marker, label) in styles.items():
        sel = [r for r in asked if r["feasible"] == feasible and r["kept"] == kept]
        if sel:
            ax.scatter(
                [r["distance_m"] for r in sel],
                [r["t_p_s"] for r in sel],
                c=color,
                marker=marker,
                label=f"{label} ({len(sel)})",
            )
    ax.set_xlabel("distance to the target [m]")
    ax.set_ylabel("preset time t_p [s]")
    ax.set_title(f"designer's verdict and closed-loop outcome ({result['plant']} plant)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(save_figure(fig, out / "soundness.png"))
    plt.close(fig)
    return paths


__all__ = ["draw_tasks", "soundness", "summarise", "write_results"]
