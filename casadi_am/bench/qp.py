"""``casadi-am bench-qp``: QP backends compared on this controller's problems, with the
protocol of qpbenchmark so the numbers can be read beside theirs.

Per backend and tolerance preset (low 1e-3, mid 1e-6, high 1e-9, mapped onto each backend's
options in :mod:`casadi_am.backends.settings`):

- success rate, qpbenchmark's sense of success: the backend reports a solution *and* its
  primal residual, dual residual and duality gap (:mod:`casadi_am.backends.kkt`:
  qpbenchmark's residuals, and a gap stricter than its on two-sided rows) are all within the
  preset's tolerance, within a generous time
  limit (:data:`TIME_LIMIT_S`, qpbenchmark's 10 s). A backend that says "found" with a wrong
  answer counts as a failure. Every backend is bounded by its iteration cap
  (:mod:`casadi_am.backends.settings`), so that this rate is a function of the problems and
  the backend, not of the machine's load.
- solved within the control period (``solved_in_period_rate``, a timing): a success whose
  call also took at most the 10 ms control period; speed, measured beside the accuracy;
- the largest distance of a solution to the reference (over the solved problems);
- runtime: two shifted geometric means ``exp(mean(log(t + sh))) - sh``, which differ in
  their shift and in what a failure costs. The project's (``shifted_geomean_us``): runtimes
  in microseconds with ``sh = 10`` us, suited to QPs that solve in microseconds, and every
  failure (not found *or* found with residuals over the tolerance) charged the 10 ms control
  period. qpbenchmark's (``qpbenchmark_geomean_s``, ``--metric qpbenchmark``): runtimes in
  seconds with ``sh = 10`` s, only a problem not found charged qpbenchmark's time limit
  (:data:`TIME_LIMIT_S`), an inaccurate answer keeping its time. With microsecond solves
  qpbenchmark's is close to the arithmetic mean; the project's ranks a backend by its typical
  solve and penalises every wrong answer. Then the median and the p99, each as the wall time
  of the Python call and, where the backend reports it, as the solver's own time;
- warm against cold start on the closed-loop sequences, for backends that warm start
  (median wall time of each, solving the sequence in order from the previous solution; a
  cold solve is given zero as its start, so that a persistent solver such as OSQP does not
  start from its own previous iterate).
- "max error" is the largest ``|x - x_ref|`` against the set's reference solutions
  (:func:`~casadi_am.bench.problems.reference`: quadprog at 1e-12, or DAQP without it).
- an optional time budget per backend and preset (``budget_s``, ``--budget``; off by
  default): a backend whose calls have used up the budget is not run on the rest of the set,
  whose problems count as failures (``completed`` and ``budget_exceeded`` say so). It is a
  wall-clock cut-off, so with it the success rate depends on the machine's load; without it
  every backend runs every problem, bounded by its iteration cap.

Every timing figure is under a key of :data:`~casadi_am.timing.TIMING_KEYS`; the rest of a
result is the same on every run.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..backends.base import Backend
from ..backends.kkt import residuals
from ..backends.registry import available_backends, make_backend
from ..backends.settings import PRESETS, SolverSettings
from ..exceptions import ConfigurationError
from ..io import save_figure
from .problems import ProblemSet

SHIFT = 10.0
"""The project's shift [us]."""
FAILURE_TIME_US = 10_000.0
"""What the project charges a failure [us]: the control period."""
QPBENCHMARK_SHIFT_S = 10.0
"""qpbenchmark's shift [s]."""
TIME_LIMIT_S = 10.0
"""qpbenchmark's time limit of one solve [s]: generous, so that success measures accuracy."""
PERIOD_US = FAILURE_TIME_US
"""The control period [us], for ``solved_in_period_rate``."""


def shifted_geomean(values: np.ndarray, shift: float = SHIFT) -> float:
    """qpbenchmark's shifted geometric mean ``exp(mean(log(v + shift))) - shift``.

    Raises:
        ConfigurationError: a negative value or a shift below 1.
    """
    v = np.asarray(values, dtype=float)
    if np.any(v < 0):
        raise ConfigurationError(f"shifted geometric mean of negative values: {v[v < 0]}")
    if shift < 1.0:
        raise ConfigurationError(f"shift = {shift}: must be at least 1")
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def percent(rate: float | None) -> str:
    """A success rate in [0, 1] as ``"99.6 %"``: to 0.1 %, but never rounded up to 100 %
    (one failure in 10 000 shows as 99.9 %, not as a clean sweep); ``None`` (no case to
    count) as ``"-"``."""
    if rate is None:
        return "-"
    shown = round(100.0 * rate, 1)
    if shown >= 100.0 and rate < 1.0:
        shown = 99.9
    return f"{shown:.1f} %"


def run_backend(
    name: str,
    ps: ProblemSet,
    preset: str,
    tick: Callable[[], None] | None = None,
    make: Callable[[str, SolverSettings], Backend] = make_backend,
    budget_s: float | None = None,
) -> dict[str, Any]:
    """The protocol for one backend (see the module docstring); ``make`` builds it from its
    name and settings (the registry by default); ``budget_s`` [s] bounds the backend's
    total solve time on the set (``None``, the default: no bound)."""
    tol = PRESETS[preset]
    backend = make(name, SolverSettings(tolerance=tol, deadline=TIME_LIMIT_S))
    wall, own, errors = [], [], []
    ok = np.zeros(len(ps.problems), dtype=bool)
    found = np.zeros(len(ps.problems), dtype=bool)
    spent, completed = 0.0, len(ps.problems)
    for i, (qp, ref) in enumerate(zip(ps.problems, ps.x_ref, strict=True)):
        if budget_s is not None and spent > budget_s:
            completed = i
            break
        t0 = time.perf_counter()
        sol = backend.solve(qp)
        spent += time.perf_counter() - t0
        wall.append((time.perf_counter() - t0) * 1e6)
        if sol.solver_time is not None:
            own.append(sol.solver_time * 1e6)
        found[i] = sol.found
        ok[i] = sol.found and residuals(qp, sol).within(tol)
        if ok[i]:
            errors.append(float(np.max(np.abs(sol.x - ref))))
        if tick and i % 200 == 0:
            tick()
    # Problems left out by the budget: not found, charged as failures.
    wall_arr = np.concatenate([wall, np.full(len(ps.problems) - completed, np.nan)])
    charged = np.where(ok, wall_arr, FAILURE_TIME_US)
    charged_s = np.where(found, wall_arr * 1e-6, TIME_LIMIT_S)
    in_period = ok & (np.nan_to_num(wall_arr, nan=np.inf) <= PERIOD_US)
    wall_arr = wall_arr[:completed]
    out: dict[str, Any] = {
        "completed": completed,
        "budget_exceeded": completed < len(ps.problems),
        "success_rate": float(ok.mean()),
        "solved_in_period_rate": float(in_period.mean()),
        "shifted_geomean_us": shifted_geomean(charged),
        "qpbenchmark_geomean_s": shifted_geomean(charged_s, shift=QPBENCHMARK_SHIFT_S),
        "median_us": float(np.median(wall_arr)),
        "p99_us": float(np.percentile(wall_arr, 99)),
        "solver_median_us": float(np.median(own)) if own else None,
        "max_error": max(errors) if errors else None,
        "warm_start": None,
    }
    caps = backend.capabilities
    uses_guess = caps.warm_start and (caps.warm_start_boxes or any(qp.m for qp in ps.problems))
    if uses_guess and not out["budget_exceeded"]:  # a guess it drops would measure nothing
        left = None if budget_s is None else budget_s - spent
        out["warm_start"] = _warm_vs_cold(name, ps, tol, make, left)
    return out


def _warm_vs_cold(
    name: str,
    ps: ProblemSet,
    tol: float,
    make: Callable[[str, SolverSettings], Backend],
    budget_s: float | None = None,
) -> dict[str, float] | None:
    """Median solve time over the set's closed-loop sequences, cold and warm started; within
    what is left of the backend's ``budget_s`` [s] (checked between solves, as the main
    pass), ``None`` where that runs out (half a comparison measures nothing)."""
    times: dict[str, list[float]] = {"warm": [], "cold": []}
    spent = 0.0
    for mode in ("cold", "warm"):
        backend = make(name, SolverSettings(tolerance=tol, deadline=TIME_LIMIT_S))
        prev_x = prev_z = None
        prev_seq = None
        for qp, seq in zip(ps.problems, ps.sequence, strict=True):
            if seq < 0:
                continue
            if seq != prev_seq:
                prev_x = prev_z = None
                prev_seq = seq
            if mode == "warm":
                x0 = prev_x
                y0 = None
                if prev_z is not None:
                    y0 = np.concatenate([prev_z, np.zeros(qp.m)]) if qp.m else prev_z
            else:
                x0, y0 = np.zeros(qp.n), np.zeros(qp.n + qp.m)
            if budget_s is not None and spent > budget_s:
                return None
            t0 = time.perf_counter()
            sol = backend.solve(qp, x0=x0, y0=y0)
            took = time.perf_counter() - t0
            spent += took
            times[mode].append(took * 1e6)
            prev_x, prev_z = (sol.x, sol.z) if sol.found else (None, None)
    return {
        "warm_median_us": float(np.median(times["warm"])),
        "cold_median_us": float(np.median(times["cold"])),
    }


def bench_qp(
    ps: ProblemSet,
    backends: Sequence[str] | None = None,
    preset: str = "mid",
    tick: Callable[[str], None] | None = None,
    budget_s: float | None = None,
) -> dict[str, Any]:
    """Every backend on ``ps`` at ``preset`` (each within ``budget_s``, if given); JSON-ready."""
    names = list(backends) if backends else available_backends()
    result: dict[str, Any] = {
        "problems": ps.name,
        "count": len(ps.problems),
        "preset": preset,
        "tolerance": PRESETS[preset],
        "shift": SHIFT,
        "failure_time_us": FAILURE_TIME_US,
        "time_limit_s": TIME_LIMIT_S,
        "budget_s": budget_s,
        "backends": {},
    }
    for name in names:
        on_tick = None if tick is None else functools.partial(tick, name)
        result["backends"][name] = run_backend(name, ps, preset, on_tick, budget_s=budget_s)
    return result


def backend_table(results: Sequence[dict[str, Any]]) -> str:
    """One Markdown table from several :func:`bench_qp` results (problem sets x presets):
    per backend and problem set, the success rate at each preset, and at the mid preset
    (else the first) the shifted geometric mean, the median wall time and the median solver
    time. A backend stopped by the budget is marked with its completed count."""
    sets = list(dict.fromkeys(r["problems"] for r in results))
    presets = list(dict.fromkeys(r["preset"] for r in results))
    timed = "mid" if "mid" in presets else presets[0]
    by = {(r["problems"], r["preset"]): r for r in results}
    names = list(dict.fromkeys(n for r in results for n in r["backends"]))
    head = ["backend", "problems", *(f"success {p}" for p in presets)]
    head += [f"shgeom {timed} [us]", f"median {timed} [us]", f"solver median {timed} [us]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in names:
        for ps in sets:
            cells = [name, ps]
            for p in presets:
                r = by.get((ps, p), {}).get("backends", {}).get(name)
                if r is None:
                    cells.append("-")
                    continue
                cell = percent(r["success_rate"])
                if r.get("budget_exceeded"):
                    cell += f" (budget: {r['completed']} of {by[(ps, p)]['count']})"
                cells.append(cell)
            r = by.get((ps, timed), {}).get("backends", {}).get(name)
            if r is None:
                cells += ["-", "-", "-"]
            else:
                own = r["solver_median_us"]
                cells += [
                    f"{r['shifted_geomean_us']:.1f}",
                    f"{r['median_us']:.1f}",
                    "-" if own is None else f"{own:.1f}",
                ]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def markdown(result: dict[str, Any]) -> str:
    """The Markdown report."""
    rows = sorted(
        result["backends"].items(),
        key=lambda kv: (-kv[1]["success_rate"], kv[1]["shifted_geomean_us"]),
    )
    lines = [
        f"# QP backends on the {result['problems']} problems",
        "",
        f"{result['count']} problems, preset `{result['preset']}` (tolerance "
        f"{result['tolerance']:g} on primal residual, dual residual and duality gap). Runtime: "
        f"shifted geometric mean (shift {result['shift']:g} us, failures charged "
        f"{result['failure_time_us']:g} us), median and p99 of the wall time of the Python call.",
        "",
        "| backend | success | in 10 ms (timing) | shifted geomean [us] | median [us] | p99 [us] "
        "| solver median [us] | max error | warm / cold median [us] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows:
        ws = r["warm_start"]
        wc = "-" if ws is None else f"{ws['warm_median_us']:.1f} / {ws['cold_median_us']:.1f}"
        err = "-" if r["max_error"] is None else f"{r['max_error']:.1e}"
        own = "-" if r["solver_median_us"] is None else f"{r['solver_median_us']:.1f}"
        lines.append(
            f"| {name} | {percent(r['success_rate'])} | "
            f"{percent(r['solved_in_period_rate'])} | {r['shifted_geomean_us']:.1f} | "
            f"{r['median_us']:.1f} | {r['p99_us']:.1f} | {own} | {err} | {wc} |"
        )
    return "\n".join(lines) + "\n"


def plot(result: dict[str, Any], path: Path) -> Path:
    """Accuracy (largest error) against runtime (shifted geomean) per backend."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, r in result["backends"].items():
        err = r["max_error"] if r["max_error"] is not None else 1.0
        ax.scatter(r["shifted_geomean_us"], max(err, 1e-16), s=20 + 60 * r["success_rate"])
        ax.annotate(name, (r["shifted_geomean_us"], max(err, 1e-16)), fontsize=7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("shifted geometric mean runtime [us]")
    ax.set_ylabel("largest distance to the reference")
    ax.set_title(f"{result['problems']} problems, preset {result['preset']}", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    out = save_figure(fig, path)
    plt.close(fig)
    return out


__all__ = [
    "FAILURE_TIME_US",
    "PERIOD_US",
    "SHIFT",
    "TIME_LIMIT_S",
    "backend_table",
    "bench_qp",
    "markdown",
    "percent",
    "plot",
    "run_backend",
    "shifted_geomean",
]
