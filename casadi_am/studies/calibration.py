"""``casadi-am calibrate``: the two closed-loop numbers the designer keeps room for, measured
for a scenario's own vehicle.

The designer's verdict (:mod:`casadi_am.tracking.feasibility`) models what base and arm can
deliver from the vehicle's limits, and adds two errors the per-axis model does not produce,
measured in closed loop on the plant flown (``docs/feasibility.md``):

- ``steady_error`` (3,) [m]: the loop's error holding a point. Measured here by flying the
  scenario's task with its start at its target, the preset method, :data:`HOLD_SEEDS`
  flights, from ``t_p`` to the end. Drawn flights (the studies' default,
  :mod:`casadi_am.sim.dispersion`) include the position sensor's bias ``b``, which the loop
  cannot see and so cannot remove: the true effector holds about ``-b`` off (2-6 mm on the
  default vehicle, against 0.2-0.7 mm of sensor noise alone on the nominal one). So the
  number is a bound, per axis: the worst ``|e + b|`` of the flights (what the loop leaves of
  the error it measures) plus the largest bias the dispersion can draw
  (:func:`bias_bound`, three standard deviations). The worst true ``|e|`` of 20 draws was
  not one: the evaluation seeds' hold went 1.1 mm past it.
- ``tilt_coupling`` [s^2]: the base's altitude error after a hard diagonal start, per m/s^2 of
  trajectory acceleration beyond the base's per-axis capacity
  (:func:`~casadi_am.tracking.feasibility.tilt_coupling`). Calibrated on a family of diagonal
  moves from the scenario's start (:func:`diagonal_family`: 4 horizontal distances of
  :data:`DISTANCES` along both diagonals, the scenario's own vertical offset, ``t_p`` of
  :data:`T_PS`, ``rho_inf`` of :data:`RHO_INFS`: 72 tasks; the distances scaled to the vehicle
  by :func:`family_scale`, 1 for the default one), every task flown for every seed:
  the smallest value on :data:`COUPLING_GRID` with which no task the designer accepts leaves
  its envelope in any flight (the rule that set the shipped values).

Both numbers come out as a scenario file's ``[calibration.<plant>]`` table
(:func:`calibration_table`), which the designer then uses for that vehicle on that plant
(:meth:`~casadi_am.sim.vehicle.Vehicle.capacity`).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError
from ..sim.dispersion import TRUNCATION, Dispersion
from ..sim.plants import DEFAULT_PLANT, require_plant
from ..sim.scenario import Scenario
from ..tracking.feasibility import Capacity, check_feasibility
from ..tracking.preset import PresetTrajectory
from .parallel import Execution, RunSpec, execution, run_many

DISTANCES = (0.85, 1.7)
"""[m] the family's shortest and longest horizontal move (4 evenly spaced)."""
T_PS = (4.0, 5.0, 6.0)
"""[s] the family's preset times."""
RHO_INFS = (0.01, 0.0125, 0.015)
"""[m] the family's steady-state half-widths (the same on every axis)."""
COUPLING_GRID = tuple(round(0.001 * i, 3) for i in range(11))
"""[s^2] the values of ``tilt_coupling`` tried, 0 to 0.01 by 0.001."""
SETTLE = 7.0
"""[s] flown after ``t_p``: the terminal window (5 s) and a margin."""
SCALE_STEP = 0.1
"""The step of the diagonal family's scale (:func:`family_scale`)."""
SCALE_RANGE = (0.2, 3.0)
"""The smallest and largest scale of the diagonal family."""
ACCEPTED_SHARE = 0.5
"""The share of the diagonal family the designer must accept at its scale (:func:`family_scale`)."""
HOLD_SEEDS = 20
"""Flights of the hold that measures the steady error (each 15 s or so: cheap beside the
family's 72 tasks per seed)."""
FIRST_SEED = 1000
"""The first seed: the tuning protocols' seeds, never the evaluation's (0 on)."""
OUTCOMES = {
    "accepted_kept": (True, True),
    "accepted_broke": (True, False),
    "refused_broke": (False, False),
    "refused_kept": (False, True),
}
"""The family's four outcomes: (the designer accepted the task, every flight kept it)."""


def hold_task(scenario: Scenario) -> Scenario:
    """``scenario`` with its start at its target: the effector holds a point."""
    target = np.asarray(scenario.target, dtype=float)
    return replace(scenario, name=f"{scenario.name}-hold", start=target.copy())


def diagonal_family(scenario: Scenario, scale: float = 1.0) -> list[Scenario]:
    """The tilt coupling's family of tasks (module docstring), each a copy of ``scenario``
    named ``diagonal-<i>``, its flight ``t_p`` + :data:`SETTLE` long, its horizontal moves
    :data:`DISTANCES` times ``scale`` (:func:`family_scale`: 1 for the default vehicle)."""
    lo, hi = (scale * d for d in DISTANCES)
    tasks: list[Scenario] = []
    for d in np.linspace(lo, hi, 4):
        for sign in (1.0, -1.0):
            for t_p in T_PS:
                for r in RHO_INFS:
                    tasks.append(_diagonal(scenario, d, sign, t_p, r, f"diagonal-{len(tasks)}"))
    return tasks


def _diagonal(
    scenario: Scenario, distance: float, sign: float, t_p: float, rho_inf: float, name: str
) -> Scenario:
    """``scenario`` moved ``distance`` [m] along a horizontal diagonal (``sign``: which one)
    with its own climb, at ``t_p`` [s] and ``rho_inf`` [m] on every axis. It keeps the
    scenario's ``rho0`` where that contains the move, and is widened to ``1.05 |e0| + 2
    rho_inf`` per axis where it does not (the tight end of the soundness study's tasks)."""
    start = np.asarray(scenario.start, dtype=float)
    climb = float(np.asarray(scenario.target, dtype=float)[2] - start[2])
    offset = np.array([distance / np.sqrt(2), sign * distance / np.sqrt(2), climb])
    return replace(
        scenario,
        name=name,
        target=start + offset,
        t_p=t_p,
        rho0=np.maximum(scenario.rho0, 1.05 * np.abs(offset) + 2 * rho_inf),
        rho_inf=np.full(3, rho_inf),
        duration=t_p + SETTLE,
    )


def family_scale(scenario: Scenario, capacity: Capacity) -> float:
    """The diagonal family's scale for ``scenario``'s vehicle: the largest multiple of
    :data:`SCALE_STEP` (from 1 up or down, within :data:`SCALE_RANGE`) at which the designer,
    with ``capacity`` and no tilt coupling, accepts at least :data:`ACCEPTED_SHARE` of the
    family. The family then asks each vehicle for moves about half of which lie beyond what
    the designer accepts, whatever its limits (1 for the default vehicle on both plants). A
    vehicle for which no scale of the range is enough gets the smallest."""
    return _scaled_family(scenario, capacity)[0]


def _scaled_family(
    scenario: Scenario, capacity: Capacity
) -> tuple[float, list[Scenario], list[PresetTrajectory]]:
    """:func:`family_scale`, with the family at that scale and its tasks' trajectories (built
    once: the coupling's grid judges the same trajectories)."""
    cap = replace(capacity, tilt_coupling=0.0)
    families: dict[float, tuple[list[Scenario], list[PresetTrajectory]]] = {}

    def family(scale: float) -> tuple[list[Scenario], list[PresetTrajectory]]:
        if scale not in families:
            tasks = diagonal_family(scenario, scale)
            families[scale] = (tasks, [t.trajectory()[0] for t in tasks])
        return families[scale]

    def enough(scale: float) -> bool:
        trajectories = family(scale)[1]
        accepted = sum(
            check_feasibility(tr, cap, gains=scenario.gains).feasible for tr in trajectories
        )
        return accepted >= ACCEPTED_SHARE * len(trajectories)

    lo, hi = SCALE_RANGE
    up = [round(1.0 + k * SCALE_STEP, 6) for k in range(1, round((hi - 1.0) / SCALE_STEP) + 1)]
    down = [round(1.0 - k * SCALE_STEP, 6) for k in range(1, round((1.0 - lo) / SCALE_STEP) + 1)]
    if enough(1.0):
        scale = 1.0
        for candidate in up:
            if not enough(candidate):
                break
            scale = candidate
    else:
        scale = next((candidate for candidate in down if enough(candidate)), lo)
    return (scale, *family(scale))


def bias_bound(jobs: Execution | int | None) -> np.ndarray:
    """(3,) [m] the largest position-sensor bias the flights of ``jobs`` can draw, per axis:
    :data:`~casadi_am.sim.dispersion.TRUNCATION` times its spread in ``jobs``' dispersion
    (zeros for nominal flights)."""
    drawn = Dispersion().scaled(execution(jobs).dispersion)
    return np.full(3, 0.0 if drawn is None else TRUNCATION * drawn.position_bias)


def measure_steady_error(
    scenario: Scenario,
    seeds: Sequence[int],
    plant: str = DEFAULT_PLANT,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """The loop's error holding a point (module docstring), over ``seeds``, per axis [m]:

    - ``residual_m`` (3,): the worst ``|e + b|`` from ``t_p`` on, ``b`` the flight's
      position-sensor bias: what the loop leaves of the error it measures (noise, the drawn
      vehicle's parameters);
    - ``bias_bound_m`` (3,): :func:`bias_bound`, the largest bias a flight can draw;
    - ``steady_error_m`` (3,): their sum, the designer's number. ``|e| <= |e + b| + |b|``, so
      it bounds the hold's error of every flight the dispersion can draw, not only of these
      (the worst ``|e|`` of 20 draws fell 1.1 mm short of the evaluation seeds');
    - ``observed_m`` (3,): the worst true ``|e|`` itself, and each seed's (``per_seed_m``)."""
    hold = hold_task(scenario)
    specs = [RunSpec(hold, "preset", s, plant=plant, keep_result=True) for s in seeds]
    per_seed, residual = [], []
    for out in run_many(specs, jobs, progress):
        res = out["result"]
        after = res.series["t"] >= hold.t_p
        e = res.series["e"][after]
        b = np.zeros(3) if res.flight is None else res.flight.bias[0]
        per_seed.append(np.abs(e).max(axis=0))
        residual.append(np.abs(e + b).max(axis=0))
    worst, bound = np.max(residual, axis=0), bias_bound(jobs)
    return {
        "steady_error_m": (worst + bound).tolist(),
        "residual_m": worst.tolist(),
        "bias_bound_m": bound.tolist(),
        "observed_m": np.max(per_seed, axis=0).tolist(),
        "per_seed_m": [p.tolist() for p in per_seed],
    }


def calibrate_tilt_coupling(
    scenario: Scenario,
    seeds: Sequence[int],
    steady_error: Sequence[float],
    plant: str = DEFAULT_PLANT,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """The rule of the module docstring on :func:`diagonal_family`, the designer judging with
    ``steady_error`` [m]: ``tilt_coupling_s2`` (``None`` if no value of the grid keeps every
    accepted task), and per grid value the family's counts (``grid``: ``accepted_kept``,
    ``accepted_broke``, ``refused_broke``, ``refused_kept``)."""
    base = replace(scenario.vehicle.capacity(plant), steady_error=np.asarray(steady_error))
    scale, tasks, trajectories = _scaled_family(scenario, base)
    specs = [RunSpec(sc, "preset", s, plant=plant) for sc in tasks for s in seeds]
    results = run_many(specs, jobs, progress)
    n = len(seeds)
    kept = [
        all(r["envelope_violation_steps"] == 0 for r in results[i * n : (i + 1) * n])
        for i in range(len(tasks))
    ]
    grid = []
    for value in COUPLING_GRID:
        cap = replace(base, tilt_coupling=value)
        accepted = [
            check_feasibility(tr, cap, gains=scenario.gains).feasible for tr in trajectories
        ]
        counts = Counter(zip(accepted, kept, strict=True))  # (accepted, kept) -> tasks
        grid.append(
            {
                "tilt_coupling_s2": value,
                **{name: counts[cell] for name, cell in OUTCOMES.items()},
            }
        )
    chosen = next((g["tilt_coupling_s2"] for g in grid if g["accepted_broke"] == 0), None)
    return {"tasks": len(tasks), "scale": scale, "tilt_coupling_s2": chosen, "grid": grid}


def calibrate(
    scenario: Scenario,
    seeds: int = 5,
    first_seed: int = FIRST_SEED,
    plant: str = DEFAULT_PLANT,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    hold_seeds: int = HOLD_SEEDS,
) -> dict[str, Any]:
    """Both numbers for ``scenario``'s vehicle on ``plant`` (module docstring): the hold over
    the seeds ``first_seed .. first_seed + hold_seeds - 1``, the family over ``first_seed ..
    first_seed + seeds - 1``; beside the values the designer uses now.

    Raises:
        ConfigurationError: fewer than one seed.
        UnknownPlantError, PlantUnavailableError: ``plant`` is not registered or installed.
    """
    require_plant(plant)
    for name, n in (("--seeds", seeds), ("--hold-seeds", hold_seeds)):
        if n < 1:
            raise ConfigurationError(f"{name} {n}: expected at least 1 seed")
    chosen = range(first_seed, first_seed + seeds)
    held = range(first_seed, first_seed + hold_seeds)
    steady = measure_steady_error(scenario, held, plant, jobs, progress)
    coupling = calibrate_tilt_coupling(
        scenario, chosen, steady["steady_error_m"], plant, jobs, progress
    )
    now = scenario.vehicle.capacity(plant)
    return {
        "scenario": scenario.name,
        "plant": plant,
        "seeds": list(chosen),
        "hold_seeds": list(held),
        "dispersion": execution(jobs).dispersion,
        **steady,
        **{k: v for k, v in coupling.items() if k not in ("tasks", "scale")},
        "family_tasks": coupling["tasks"],
        "family_scale": coupling["scale"],
        "in_use": {
            "steady_error_m": now.steady_error.tolist(),
            "tilt_coupling_s2": float(now.tilt_coupling),
        },
    }


def calibration_table(result: dict[str, Any]) -> str:
    """The scenario file's ``[calibration.<plant>]`` table for ``result`` (:func:`calibrate`);
    a coupling above the grid is left out, with a comment saying so."""
    steady = ", ".join(f"{v:.3g}" for v in result["steady_error_m"])
    lines = [f"[calibration.{result['plant']}]", f"steady_error = [{steady}]"]
    if result["tilt_coupling_s2"] is None:
        lines.append(f"# tilt_coupling: above {COUPLING_GRID[-1]} s^2, the grid's last value")
    else:
        lines.append(f"tilt_coupling = {result['tilt_coupling_s2']}")
    return "\n".join(lines) + "\n"


__all__ = [
    "ACCEPTED_SHARE",
    "COUPLING_GRID",
    "DISTANCES",
    "FIRST_SEED",
    "HOLD_SEEDS",
    "OUTCOMES",
    "RHO_INFS",
    "SCALE_RANGE",
    "SCALE_STEP",
    "SETTLE",
    "T_PS",
    "bias_bound",
    "calibrate",
    "calibrate_tilt_coupling",
    "calibration_table",
    "diagonal_family",
    "family_scale",
    "hold_task",
    "measure_steady_error",
]
