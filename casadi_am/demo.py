"""``casadi-am demo``: the main job, as a library function.

Runs the paper's static-point experiment (Example 1) with every registered method (the
preset method and the two baselines) in the closed-loop simulator, prints the metrics side by side,
and writes each method's figures and time series and one ``summary.json`` to ``out`` (staged:
:func:`~casadi_am.io.staged_folder`).
"""

from __future__ import annotations

import time
from pathlib import Path

from rich.console import Console
from rich.markup import escape

from .controllers.registry import available_methods
from .io import staged_folder, to_json, write_text
from .model.chain import default_robot
from .report import metrics_table, write_run
from .sim.plants import DEFAULT_PLANT
from .sim.runner import run_scenario
from .sim.scenario import load_scenario
from .sim.simulator import Simulator


def run_demo(
    out: Path,
    console: Console | None = None,
    seed: int = 0,
    plant: str = DEFAULT_PLANT,
    compiled: bool = False,
) -> int:
    """Run the demo on ``plant`` (``compiled``: the generated-C path); returns the exit code
    (0)."""
    console = console or Console()
    t0 = time.perf_counter()
    scenario = load_scenario("static-point")
    sim = Simulator(default_robot(), plant=plant, compiled=compiled)
    console.print(f"[bold]{escape(scenario.name)}[/]: {escape(scenario.description)}")
    rows, written = [], []
    with staged_folder(out) as stage:  # out is complete or as it was, never half-written
        for method in available_methods():
            result = run_scenario(scenario, method, seed, simulator=sim, compiled=compiled)
            written += write_run(result, stage, prefix=f"{method}_")
            rows.append({"scenario": scenario.name, **result.summary()})
        console.print(metrics_table(rows, title=f"{scenario.name} on {plant}, seed {seed}"))
        summary = {
            "scenario": scenario.name,
            "plant": plant,
            "seed": seed,
            "runs": rows,
            "wall_time_s": time.perf_counter() - t0,
        }
        written.append(write_text(stage / "summary.json", to_json(summary) + "\n"))
    for path in written[:-1]:
        console.print(f"  wrote {Path(out) / path.relative_to(stage)}")
    console.print(f"wrote {Path(out) / 'summary.json'} in {summary['wall_time_s']:.1f} s")
    return 0
