"""Which recorded figures are timings: wall-clock measurements that depend on the machine and
its load, never on a run's inputs. Every other number a run, a study or a benchmark records
is a function of its inputs and seed (solvers are bounded by iteration caps, not by the
clock: :mod:`casadi_am.backends.settings`), and no timing feeds a decision.

Timings live under these keys (in summaries and study JSON) and in ``timings.csv`` beside a
run's ``timeseries.csv``; :func:`without_timings` leaves them out, for comparing two results.
"""

from __future__ import annotations

from typing import Any

TIMING_SERIES = ("solve_time", "deadline_missed")
"""A run's per-period timings: the QP's wall time [s] and whether it missed its deadline."""

TIMING_KEYS = frozenset(
    {
        "wall_time_s",
        "realtime_factor",
        "realtime_factor_median",
        "runs_per_second",
        "qp_solve_us_median",
        "qp_solve_us_max",
        "deadline_misses",
        "plant_step_us_median",
        "timing",
        # bench-qp (casadi_am.bench.qp)
        "solved_in_period_rate",
        "shifted_geomean_us",
        "qpbenchmark_geomean_s",
        "median_us",
        "p99_us",
        "solver_median_us",
        "warm_start",
    }
)
"""Keys of summaries and study results that hold timings."""


def without_timings(value: Any) -> Any:
    """``value`` (nested dicts and lists, as JSON) without the :data:`TIMING_KEYS`."""
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list | tuple):
        return [without_timings(v) for v in value]
    return value


__all__ = ["TIMING_KEYS", "TIMING_SERIES", "without_timings"]
