"""``casadi-am calibrate``: the designer's two closed-loop numbers, measured for a scenario's
vehicle (:mod:`casadi_am.studies.calibration`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.table import Table

from ..io import to_json, write_text
from ..sim.scenario import load_scenario
from ..studies.calibration import (
    DISTANCES,
    FIRST_SEED,
    HOLD_SEEDS,
    OUTCOMES,
    calibrate,
    calibration_table,
)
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


def _mm(values: list[float]) -> str:
    return ", ".join(f"{1000 * v:.2f}" for v in values)


def run_calibrate(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    bar, update = study_progress("calibrate")
    with bar:
        result = calibrate(
            scenario,
            args.seeds,
            args.first_seed,
            args.plant,
            execution_of(args),
            update,
            args.hold_seeds,
        )
    flights = "drawn flights" if args.dispersion else "the nominal vehicle"
    table = Table(
        title=f"{result['scenario']} on {args.plant}, {flights}: the hold over seeds "
        f"{result['hold_seeds'][0]}-{result['hold_seeds'][-1]}, the family over "
        f"{result['seeds'][0]}-{result['seeds'][-1]}"
    )
    table.add_column("measure")
    table.add_column("measured", justify="right")
    table.add_column("in use", justify="right")
    table.add_row(
        "steady error holding a point, x, y, z (mm)",
        _mm(result["steady_error_m"]),
        _mm(result["in_use"]["steady_error_m"]),
    )
    for label, key in (
        ("  of which the loop's residual, worst |e + b|", "residual_m"),
        ("  and the largest position bias drawn", "bias_bound_m"),
        ("  (the worst true |e| flown)", "observed_m"),
    ):
        table.add_row(label, _mm(result[key]), "")
    coupling = result["tilt_coupling_s2"]
    table.add_row(
        "tilt coupling (s^2)",
        "above the grid" if coupling is None else f"{coupling:g}",
        f"{result['in_use']['tilt_coupling_s2']:g}",
    )
    console = report_console(args)
    console.print(table)
    lo, hi = (result["family_scale"] * d for d in DISTANCES)
    grid = Table(
        title=f"the diagonal family ({result['family_tasks']} tasks, {lo:.2f}-{hi:.2f} m: "
        f"scale {result['family_scale']:g}), by tilt coupling"
    )
    grid.add_column("tilt coupling (s^2)", justify="right")
    for name in OUTCOMES:
        grid.add_column(name.replace("_", ", "), justify="right")
    for g in result["grid"]:
        grid.add_row(f"{g['tilt_coupling_s2']:g}", *(str(g[name]) for name in OUTCOMES))
    console.print(grid)
    text = calibration_table(result)
    console.print("for the scenario file (the designer then judges this vehicle with it):")
    console.print(text, markup=False, highlight=False)

    def write(stage: Path) -> list[Path]:
        paths = [stage / "calibration.json", stage / "calibration.toml"]
        write_text(paths[0], to_json(result))
        write_text(paths[1], text)
        return paths

    write_outputs(args, result, write)
    return 0


@command(
    "calibrate",
    "measure the designer's closed-loop numbers (steady error, tilt coupling) for a scenario's "
    "vehicle, as a [calibration.<plant>] table",
    run_calibrate,
)
def _build_calibrate(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument(
        "--seeds", type=runs_type, default=5, help="flights per task of the diagonal family"
    )
    p.add_argument("--hold-seeds", type=runs_type, default=HOLD_SEEDS, help="flights of the hold")
    p.add_argument(
        "--first-seed",
        type=seed_type,
        default=FIRST_SEED,
        help="the first seed (the tuning protocols' 1000, never the evaluation's)",
    )
    plant_option(p)
    execution_options(p)
    p.add_argument("--json", help="write the result as JSON to PATH, or -")
    p.add_argument("--out", help="folder for calibration.json and calibration.toml")
