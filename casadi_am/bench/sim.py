"""``casadi-am bench-sim``: the speed of closed-loop runs, Python path against the compiled
path, measured side by side.

For each scenario and method, ``repeats`` runs on each path, interleaved run by run (seed =
repeat) so that machine noise falls on both alike; reported per path: the median real-time
factor and wall time, and their ratio; and the largest difference between the two paths'
error series (the compiled path must give the same numbers).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..backends.registry import DEFAULT_BACKEND
from ..controllers.mpc_generated import GENERATED_PREFIX, compiled_backend
from ..model.chain import default_robot
from ..sim.runner import run_scenario
from ..sim.scenario import load_scenario
from ..sim.simulator import Simulator


def bench_sim(
    scenarios: Sequence[str] = ("static-point",),
    methods: Sequence[str] = ("preset", "clik", "mpc"),
    repeats: int = 5,
    progress: Callable[[int, int], None] | None = None,
    generated_mpc: str | None = None,
) -> list[dict[str, Any]]:
    """Rows per scenario and method: ``python_rtf``, ``compiled_rtf`` (medians), their
    ``speedup``, the median wall times [s], and ``max_error_difference_m``.

    The MPC's compiled path runs its generated C step (as every study's does:
    :func:`~casadi_am.controllers.mpc_generated.compiled_backend`, ``c-daqp``), with the
    solver ``generated_mpc`` where given (a solver of
    :data:`~casadi_am.controllers.mpc_generated.MPC_SOLVERS`: backend ``c-<solver>``) in
    the compiled loop; its Python path stays the Python MPC (``daqp``), so the row's
    speed-up is the generated MPC's against the Python MPC's. The two solve the same QPs
    to their tolerances (the C step at 1e-10, the Python MPC at ``MpcSettings.tolerance``),
    so their error series differ by about that much."""
    sims = {False: Simulator(default_robot()), True: Simulator(default_robot(), compiled=True)}
    total, done = len(scenarios) * len(methods) * (repeats + 1), 0
    rows = []
    for name in scenarios:
        sc = load_scenario(name)
        for method in methods:
            backend = {True: DEFAULT_BACKEND, False: DEFAULT_BACKEND}
            if method == "mpc":  # what the compiled path runs: the generated step
                backend[True] = (
                    compiled_backend(DEFAULT_BACKEND)
                    if generated_mpc is None
                    else GENERATED_PREFIX + generated_mpc
                )
            run = {
                c: functools.partial(
                    run_scenario, sc, method, simulator=sims[c], compiled=c, backend=backend[c]
                )
                for c in (False, True)
            }
            run[True](0)  # build once
            rtf: dict[bool, list[float]] = {False: [], True: []}
            wall: dict[bool, list[float]] = {False: [], True: []}
            diff = 0.0
            done += 1
            for rep in range(repeats):
                res = {}
                for compiled in (False, True):
                    r = run[compiled](rep)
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
                    "compiled_backend": backend[True],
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
