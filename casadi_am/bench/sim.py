"""``casadi-am bench-sim``: the speed of closed-loop runs, Python path against the compiled
path, measured side by side.

For each scenario and method, ``repeats`` runs on each path, interleaved run by run (seed =
repeat) so that machine noise falls on both alike; reported per path: the median real-time
factor and wall time, and their ratio; and the largest difference between the two paths'
error series (the compiled path must give the same numbers).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..model.chain import default_robot
from ..sim.runner import run_scenario
from ..sim.scenario import load_scenario
from ..sim.simulator import Simulator


def bench_sim(
    scenarios: Sequence[str] = ("static-point",),
    methods: Sequence[str] = ("preset", "clik", "mpc"),
    repeats: int = 5,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Rows per scenario and method: ``python_rtf``, ``compiled_rtf`` (medians), their
    ``speedup``, the median wall times [s], and ``max_error_difference_m``."""
    sims = {False: Simulator(default_robot()), True: Simulator(default_robot(), compiled=True)}
    total, done = len(scenarios) * len(methods) * (repeats + 1), 0
    rows = []
    for name in scenarios:
        sc = load_scenario(name)
        for method in methods:
            run_scenario(sc, method, 0, simulator=sims[True], compiled=True)  # build once
            rtf: dict[bool, list[float]] = {False: [], True: []}
            wall: dict[bool, list[float]] = {False: [], True: []}
            diff = 0.0
            done += 1
            for rep in range(repeats):
                res = {}
                for compiled in (False, True):
                    r = run_scenario(sc, method, rep, simulator=sims[compiled], compiled=compiled)
                    res[compiled] = r
                    rtf[compiled].append(r.realtime_factor)
                    wall[compiled].append(r.wall_time_s)
                diff = max(
                    diff, float(np.max(np.abs(res[True].series["e"] - res[False].series["e"])))
                )
                done += 1
                if progress:
                    progress(done, total)
            py, cc = float(np.median(rtf[False])), float(np.median(rtf[True]))
            rows.append(
                {
                    "scenario": name,
                    "method": method,
                    "repeats": repeats,
                    "python_rtf": py,
                    "compiled_rtf": cc,
                    "speedup": cc / py,
                    "python_wall_s": float(np.median(wall[False])),
                    "compiled_wall_s": float(np.median(wall[True])),
                    "max_error_difference_m": diff,
                }
            )
    return rows


__all__ = ["bench_sim"]
