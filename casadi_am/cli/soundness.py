"""``casadi-am soundness``: how often the designer's verdict holds in closed loop."""

from __future__ import annotations

import argparse

from rich.table import Table

from ..bench.qp import percent
from ..studies.soundness import soundness, write_results
from .common import (
    command,
    execution_of,
    execution_options,
    plant_option,
    report_console,
    runs_type,
    seed_type,
    study_progress,
    write_outputs,
)


def run_soundness(args: argparse.Namespace) -> int:
    bar, update = study_progress("soundness")
    with bar:
        result = soundness(
            args.tasks, args.seeds, args.seed, execution_of(args), update, args.plant
        )
    table = Table(title=f"{args.tasks} drawn tasks x {args.seeds} seeds on {args.plant}")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_row("accepted by the designer", f"{result['accepted']} of {args.tasks}")
    table.add_row("soundness (accepted that kept the envelope)", percent(result["soundness"]))
    table.add_row(
        "precision of refusal (refused that broke it)", percent(result["precision_of_refusal"])
    )
    table.add_row("soundness at the suggested t_p", percent(result["soundness_at_suggested_t_p"]))
    table.add_row(
        "soundness within the tilt limit (kept it, peak tilt within it)",
        percent(result["soundness_within_tilt"]),
    )
    table.add_row(
        "soundness at the suggested t_p within the tilt limit",
        percent(result["soundness_at_suggested_t_p_within_tilt"]),
    )
    table.add_row("tasks without a design", str(result["no_design"]))
    report_console(args).print(table)
    write_outputs(args, result, lambda stage: write_results(result, stage))
    return 0


@command(
    "soundness",
    "how often the designer's verdict holds: drawn tasks judged, then run in closed loop",
    run_soundness,
)
def _build_soundness(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tasks", type=runs_type, default=200, help="tasks drawn")
    p.add_argument("--seeds", type=runs_type, default=5, help="noise seeds per task")
    p.add_argument("--seed", type=seed_type, default=0, help="seed of the task generator")
    plant_option(p)
    execution_options(p)
    p.add_argument("--json", help="write the result as JSON to PATH, or -")
    p.add_argument("--out", help="folder for soundness.json, .csv and .png")
