"""``casadi-am pareto``: each method's error against what it costs the vehicle, over its
knobs."""

from __future__ import annotations

import argparse

from ..sim.scenario import load_scenario
from ..studies.pareto import pareto, write_results
from ..studies.tuning import GRIDS
from .common import (
    command,
    execution_of,
    execution_options,
    report_console,
    runs_type,
    study_progress,
    write_outputs,
)


def run_pareto(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    bar, update = study_progress("pareto")
    with bar:
        result = pareto(scenario, args.methods, range(args.seeds), execution_of(args), update)
    kept = sum(p["kept_envelope"] for p in result["points"])
    report_console(args).print(
        f"{len(result['points'])} points of {', '.join(args.methods)} on {scenario.name}, "
        f"{args.seeds} seeds each; {kept} kept the envelope in every seed"
    )
    write_outputs(args, result, lambda stage: write_results(result, stage))
    return 0


@command(
    "pareto",
    "each method over its knobs: error against peak tilt, acceleration and speed, with fronts",
    run_pareto,
)
def _build_pareto(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument(
        "--methods",
        nargs="+",
        default=list(GRIDS),
        choices=list(GRIDS),
        help="the methods to sweep (over the tuning grids, casadi_am/studies/tuning.py)",
    )
    p.add_argument("--seeds", type=runs_type, default=3, help="seeds per point (0..N-1)")
    execution_options(p)
    p.add_argument("--json", help="write every point and the fronts as JSON to PATH, or -")
    p.add_argument("--out", help="folder for pareto.json, .csv and .png")
