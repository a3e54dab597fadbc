"""``casadi-am simulate``: one closed-loop run."""

from __future__ import annotations

import argparse

from rich.markup import escape

from ..backends.registry import DEFAULT_BACKEND
from ..controllers.registry import available_methods
from ..io import write_json
from ..plots import animate_run
from ..report import metrics_table, write_run
from ..sim.dispersion import Dispersion
from ..sim.mujoco_render import render_run
from ..sim.runner import run_scenario
from ..sim.scenario import load_scenario
from ..sim.settings import SimulationSettings
from .common import (
    allow_infeasible_option,
    command,
    compiled_option,
    console,
    deadline_of,
    deadline_option,
    dispersion_option,
    estimated,
    estimation_options,
    plant_option,
    progress_bar,
    report_console,
    seed_type,
    study_progress,
    vehicle_verdict_of,
    write_folder,
)


def run_simulate(args: argparse.Namespace) -> int:
    scenario = estimated(args, load_scenario(args.scenario))
    verdict = vehicle_verdict_of(
        scenario, args.t_p, [args.method], args.allow_infeasible, args.plant
    )
    duration = scenario.duration_for(args.t_p)
    with progress_bar() as bar:
        task = bar.add_task(escape(f"{scenario.name} / {args.method}"), total=duration)
        result = run_scenario(
            scenario,
            args.method,
            args.seed,
            t_p=args.t_p,
            backend=args.backend,
            use_paper_c=args.paper_c,
            rotation_compensation=True if args.rotation_compensation else None,
            progress=lambda t: bar.update(task, completed=t),
            plant=args.plant,
            compiled=args.compiled,
            deadline=deadline_of(args),
            settings=SimulationSettings(dispersion=Dispersion().scaled(args.dispersion)),
        )
    for w in result.warnings:
        console.print(f"[yellow]warning:[/] {w}")
    summary = {"scenario": scenario.name, **result.summary(), "vehicle_verdict": verdict}
    report_console(args).print(
        metrics_table(
            [summary],
            title=f"{scenario.name}: {args.method} on {args.plant}",
            deadline=args.deadline_ms is not None,
        )
    )
    if args.out:
        write_folder(args.out, lambda stage: write_run(result, stage, figures=args.figures))
    vehicle = scenario.vehicle
    if args.animate:
        bar, update = study_progress(f"animation {args.animate}", "frames")
        with bar:
            gif = animate_run(
                result,
                args.animate,
                vehicle.robot,
                platform=vehicle.platform,
                progress=lambda i, n: update(i + 1, n),
            )
        console.print(f"wrote {gif}")
    if args.render:
        bar, update = study_progress(f"render {args.render}", "frames")
        with bar:
            gif = render_run(
                result,
                args.render,
                robot=vehicle.robot,
                platform=vehicle.platform,
                progress=update,
            )
        console.print(f"wrote {gif}")
    if args.json:
        write_json(args.json, summary)
    return 0


@command(
    "simulate", "simulate one scenario with one method in the closed-loop simulator", run_simulate
)
def _build_simulate(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument(
        "--method",
        default="preset",
        help=f"controller: {', '.join(available_methods())}",
    )
    p.add_argument("--seed", type=seed_type, default=0, help="noise seed")
    p.add_argument("--t-p", type=float, help="preset time [s] (default: the scenario's)")
    p.add_argument(
        "--backend",
        default=DEFAULT_BACKEND,
        help="QP backend of the allocator",
    )
    plant_option(p)
    compiled_option(p)
    deadline_option(p)
    dispersion_option(p, study=False)
    estimation_options(p)
    allow_infeasible_option(p)
    p.add_argument("--paper-c", action="store_true", help="use the paper's c (breaks Lemma 1)")
    p.add_argument(
        "--rotation-compensation",
        action="store_true",
        help="add the paper's rotation term [R_B p_E^B]_x omega to the allocation, given to "
        "the arm alone; off in the scenarios: through the base's acceleration feed-forward it "
        "makes the loop oscillate in this plant (docs/paper.md)",
    )
    p.add_argument("--json", help="write the summary as JSON to PATH, or - for stdout")
    p.add_argument("--out", help="folder for the time series (CSV) and figures")
    p.add_argument(
        "--figures",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="with --out, also draw the run's figures (--no-figures: the CSV files and "
        "summary.json only; a figure takes about a second to draw)",
    )
    p.add_argument(
        "--animate",
        metavar="PATH",
        help="write an animation of the run (base, Delta legs, effector, target, envelope), .gif",
    )
    p.add_argument(
        "--render",
        metavar="PATH",
        help="write the run rendered by MuJoCo offscreen (EGL), .gif (the mujoco extra)",
    )
