"""The studies over many runs: ``tune``, ``compare``, ``sweep-tp``, ``reproduce``,
``robustness``."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

from rich.table import Table

from ..controllers.registry import available_methods
from ..exceptions import ConfigurationError
from ..io import write_csv, write_json
from ..report import EFFORT_ROWS, fmt, metrics_table, write_run
from ..sim.carry import Carry
from ..sim.disturbances import DISTURBANCES, disturbance
from ..sim.scenario import BUILT_IN, load_scenario
from ..studies import paper
from ..studies.carry import LEGS, grasp_and_carry, plot_carry
from ..studies.compare import compare, plot_comparison, plot_sweep, sweep_tp
from ..studies.reproduce import reproduce
from ..studies.robustness import limits_of_promise, robustness, write_results
from ..studies.tuning import (
    ALLOCATION_SEEDS,
    GRIDS,
    RULES,
    TILT_LIMIT_DEG,
    TUNING_SEEDS,
    toml_tables,
    tune,
    tune_allocation,
)
from .common import (
    allow_infeasible_option,
    command,
    estimated,
    estimation_options,
    execution_of,
    execution_options,
    out,
    plant_option,
    report_console,
    runs_type,
    seed_type,
    study_progress,
    switch,
    vehicle_verdict_of,
    whole_number,
    write_folder,
    write_outputs,
)


def run_tune(args: argparse.Namespace) -> int:

    bar, update = study_progress("tuning")
    with bar:
        if args.allocation:
            scenarios = [load_scenario(name) for name in BUILT_IN]
            result = tune_allocation(
                scenarios,
                seeds=args.seeds or ALLOCATION_SEEDS,
                jobs=execution_of(args),
                progress=update,
            )
        else:
            scenario = load_scenario(args.scenario)
            seeds = args.seeds or TUNING_SEEDS
            result = tune(scenario, args.methods, seeds, execution_of(args), update, rule=args.rule)
    report_console(args).print(toml_tables(result), markup=False, highlight=False)
    if args.json:
        write_json(args.json, result)
    return 0


@command("tune", "choose each method's knobs by the tuning protocol (studies/tuning.py)", run_tune)
def _build_tune(p: argparse.ArgumentParser) -> None:
    switch(
        p,
        "--allocation",
        "tune the allocation's parameters on the three experiments (the band per axis also "
        "under wind and payload on static point; a tie decided on the promise's edge, 0.4 and "
        "0.5 kg on the ten tuning seeds) instead of the baselines' gains (studies/tuning.py)",
    )
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument(
        "--methods",
        nargs="+",
        default=list(GRIDS),
        choices=list(GRIDS),
        help="the methods to tune (those with a tuning grid; the preset method's knob is t_p)",
    )
    p.add_argument(
        "--rule",
        choices=RULES,
        default=RULES[0],
        help=f"constrained: the lowest mean error with the peak tilt within "
        f"{TILT_LIMIT_DEG:.0f} deg, the envelope kept and no re-exit from ||rho_inf||, in "
        "every tuning seed; unconstrained: the lowest mean error (the old rule)",
    )
    p.add_argument(
        "--seeds",
        nargs="+",
        type=seed_type,
        default=None,
        help="tuning seeds (default: 1000-1009 for the baselines, 1000-1002 for --allocation, "
        "whose ties are flown on 1000-1009)",
    )
    execution_options(p)
    p.add_argument("--json", help="write the grid and the choice as JSON to PATH, or -")


def run_compare(args: argparse.Namespace) -> int:

    scenario = estimated(args, load_scenario(args.scenario))
    methods = args.methods or available_methods()
    verdict = vehicle_verdict_of(scenario, None, methods, args.allow_infeasible, args.plant)
    bar, update = study_progress("compare")
    with bar:
        summary, first = compare(
            scenario,
            args.runs,
            args.methods,
            execution_of(args),
            update,
            args.plant,
        )
    rows = [_median_row(m, s) for m, s in summary["methods"].items()]
    report_console(args).print(
        metrics_table(
            rows,
            f"{summary['scenario']} on {args.plant}: medians of {args.runs} runs",
            deadline=args.deadline_ms is not None,
        )
    )
    summary["vehicle_verdict"] = verdict
    if args.out:
        write_folder(
            args.out,
            lambda stage: [
                *plot_comparison(summary, first, stage),
                write_csv(stage / "runs.csv", summary["per_run"]),
            ],
        )
    if args.json:
        write_json(args.json, summary)
    return 0


def _median_row(method: str, s: dict[str, Any]) -> dict[str, Any]:
    """One column of :func:`~casadi_am.report.metrics_table`: a group's medians
    (:func:`~casadi_am.studies.compare.summarise`) and its envelope and QP counts."""
    return {
        "method": method,
        "mean_error_m": s["mean_error_m"]["median"],
        "convergence_time_s": s["convergence_time_s"]["median"],
        "terminal_error_m": s["terminal_error_m"]["median"],
        "envelope_violation_steps": f"{s['runs_inside_envelope']}/{s['runs']} inside",
        "fallbacks": s["fallbacks"],
        "deadline_misses": s["deadline_misses"],
        "max_delta_norm": s["max_delta_norm"],
        "max_delta_error_norm": s["max_delta_error_norm"],
        "z_envelope_share": s["z_envelope_share"],
        "worst_envelope_ratio": s["worst_envelope_ratio"],
        "delta_sources": s["delta_sources"],
        **{k: s[k]["median"] for k in EFFORT_ROWS},
    }


@command("compare", "the three methods on one scenario, many noisy runs in parallel", run_compare)
def _build_compare(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument("--runs", type=runs_type, default=21, help="runs (seeds 0..N-1)")
    p.add_argument(
        "--methods",
        nargs="+",
        default=None,
        help="methods to compare (default: every registered one, "
        f"{', '.join(available_methods())})",
    )
    execution_options(p)
    plant_option(p)
    estimation_options(p)
    allow_infeasible_option(p)
    p.add_argument("--json", help="write the statistics as JSON to PATH, or -")
    p.add_argument("--out", help="folder for the figures and runs.csv (a row per run)")


def run_carry(args: argparse.Namespace) -> int:

    scenario = estimated(args, load_scenario(args.scenario))
    leg = scenario.carry_leg()  # a scenario without [carry] fails here, naming its file
    if args.payload is not None:
        try:
            carry = replace(cast(Carry, scenario.carry), payload=args.payload)
        except ConfigurationError as exc:
            raise ConfigurationError(f"--payload {args.payload:g}: {exc}") from None
        scenario = replace(scenario, carry=carry)
    methods = args.methods or available_methods()
    verdicts = {
        name: vehicle_verdict_of(sc, None, methods, args.allow_infeasible, args.plant)
        for name, sc in (("grasp", scenario), ("carry", leg))
    }
    bar, update = study_progress("grasp and carry")
    with bar:
        summary, first = grasp_and_carry(
            scenario, args.runs, args.methods, execution_of(args), update, args.plant
        )
    shown = report_console(args)
    rows = [
        _median_row(f"{m} ({leg_name})", s[leg_name])
        for m, s in summary["methods"].items()
        for leg_name in LEGS
    ]
    shown.print(
        metrics_table(
            rows,
            f"{summary['scenario']}, grasp then carry {summary['payload_kg']:g} kg on "
            f"{args.plant}: medians of {args.runs} runs",
        )
    )
    for m, s in summary["methods"].items():
        shown.print(f"{m}: both legs inside their envelopes in {s['runs_inside_both']}/{args.runs}")
    summary["vehicle_verdict"] = verdicts
    write_outputs(
        args,
        summary,
        lambda stage: [
            plot_carry(summary, first, stage),
            write_csv(stage / "runs.csv", summary["per_run"]),
            *(
                path
                for m, mission in first.items()
                for leg_name in LEGS
                for path in write_run(
                    getattr(mission, leg_name), stage, f"{m}_{leg_name}_", figures=False
                )
            ),
        ],
    )
    return 0


@command(
    "carry",
    "grasp, then carry the object (its mass unknown to the controllers) to a second target: "
    "every method, many runs, each leg's envelope",
    run_carry,
)
def _build_carry(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenario",
        default="aerial-grasping",
        help="built-in name or TOML file with a [carry] table",
    )
    p.add_argument("--runs", type=runs_type, default=21, help="runs (seeds 0..N-1)")
    p.add_argument(
        "--payload",
        type=float,
        default=None,
        help="the carried mass [kg] (default: the scenario's [carry] payload, 0.3 kg shipped)",
    )
    p.add_argument(
        "--methods",
        nargs="+",
        default=None,
        help=f"methods (default: every registered one, {', '.join(available_methods())})",
    )
    execution_options(p)
    plant_option(p)
    estimation_options(p)
    allow_infeasible_option(p)
    p.add_argument("--json", help="write the statistics as JSON to PATH, or -")
    p.add_argument(
        "--out",
        help="folder for the figure, runs.csv (a row per leg of each run) and each method's "
        "mission of seed 0 leg by leg (<method>_<leg>_timeseries.csv, _timings.csv, "
        "_summary.json)",
    )


def run_sweep_tp(args: argparse.Namespace) -> int:

    bar, update = study_progress("t_p sweep")
    with bar:
        result = sweep_tp(
            load_scenario(args.scenario),
            args.t_p,
            args.runs,
            execution_of(args),
            update,
            args.plant,
        )
    table = Table(title=f"terminal error against t_p on {args.plant}, {args.runs} runs each")
    # Metres, as in every other command's tables and JSON.
    for col in ("t_p (s)", "terminal error (m)", "sd (m)", "convergence (s)", "inside envelope"):
        table.add_column(col, justify="right")
    for t, s in result["t_p"].items():
        te, conv = s["terminal_error_m"], s["convergence_time_s"]["median"]
        table.add_row(
            t,
            "-" if te["median"] is None else f"{te['median']:.4g}",
            "-" if te["std"] is None else f"{te['std']:.2g}",
            "-" if conv is None else f"{conv:.3g}",
            f"{s['runs_inside_envelope']}/{s['runs']}",
        )
    report_console(args).print(table)
    if args.out:
        write_folder(
            args.out,
            lambda stage: [
                plot_sweep(result, stage, paper.TP_SWEEP),
                write_csv(stage / "runs.csv", result["per_run"]),
            ],
        )
    if args.json:
        write_json(args.json, result)
    return 0


@command("sweep-tp", "terminal error of the preset method against the preset time", run_sweep_tp)
def _build_sweep_tp(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument(
        "--t-p", nargs="+", type=float, default=[5.0, 10.0, 15.0, 20.0], help="preset times [s]"
    )
    p.add_argument("--runs", type=runs_type, default=21, help="runs (seeds 0..N-1)")
    execution_options(p)
    plant_option(p)
    p.add_argument("--json", help="write the statistics as JSON to PATH, or -")
    p.add_argument("--out", help="folder for the figure and runs.csv (a row per run)")


def run_reproduce(args: argparse.Namespace) -> int:

    bar, update = study_progress("reproduce")

    def progress(name: str, done: int, total: int) -> None:
        bar.update(bar.task_ids[0], description=name)
        update(done, total, name)

    with bar:
        result = reproduce(
            Path(args.out),
            args.runs,
            args.peg_trials,
            execution_of(args),
            progress,
            args.plant,
            pareto_seeds=args.pareto_seeds,
        )
    out.print(f"wrote {Path(args.out) / 'report.md'} in {result['wall_time_s']:.0f} s")
    return 0


@command("reproduce", "the paper's Section V as a Markdown report with figures", run_reproduce)
def _build_reproduce(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="folder for report.md, JSON and figures")
    p.add_argument("--runs", type=runs_type, default=21, help="runs per method and per t_p")
    p.add_argument("--peg-trials", type=runs_type, default=16, help="peg-in-hole trials")
    p.add_argument(
        "--pareto-seeds",
        type=whole_number(0, "expected a count"),
        default=3,
        help="seeds per point of Example 1's Pareto study (casadi-am pareto); 0 leaves it out",
    )
    execution_options(p)
    plant_option(p, many=True)


def run_robustness(args: argparse.Namespace) -> int:

    def axis(values: list[str], flag: str) -> tuple[str, list[float]]:
        name, *rest = values
        try:
            entry = disturbance(name)
        except ConfigurationError as exc:
            raise ConfigurationError(f"{flag}: {exc}") from None
        try:
            nums = [float(v) for v in rest] if rest else list(entry.grid)
        except ValueError:
            raise ConfigurationError(f"{flag} {' '.join(values)}: values must be numbers") from None
        return name, nums

    x, y = axis(args.x, "--x"), axis(args.y, "--y")
    bar, update = study_progress("robustness")
    with bar:
        result = robustness(
            estimated(args, load_scenario(args.scenario)),
            x,
            y,
            args.methods,
            args.runs,
            execution_of(args),
            update,
            args.plant,
            args.first_seed,
        )
    table = Table(title=f"{result['scenario']}: {args.runs} runs per cell")
    columns = ["method", x[0], y[0], "inside", "converged", "terminal median (cm)", "p95 (cm)"]
    columns += ["within tilt", "inside, within tilt", "peak tilt (deg)"]
    timed = args.deadline_ms is not None
    for col in columns + (["deadline misses"] if timed else []):
        table.add_column(col, justify="left" if col == "method" else "right")
    for c in result["cells"]:
        tm, tp = c["terminal_median_m"], c["terminal_p95_m"]
        table.add_row(
            c["method"],
            f"{c[x[0]]:g}",
            f"{c[y[0]]:g}",
            f"{c['inside_fraction']:.2f}",
            f"{c['converged_fraction']:.2f}",
            fmt(tm, 100),
            fmt(tp, 100),
            f"{c['within_tilt_fraction']:.2f}",
            f"{c['inside_within_tilt_fraction']:.2f}",
            fmt(c["peak_tilt_max_deg"], 1, 1),
            *([str(c["deadline_misses"])] if timed else []),
        )
    shown = report_console(args)
    shown.print(table)
    if "preset" in result["methods"]:
        for row in limits_of_promise(result):
            first = row[f"first_{x[0]}_outside"]
            shown.print(
                f"preset, {y[0]} = {row[y[0]]:g}: "
                + (
                    "inside in every run over the whole range"
                    if first is None
                    else f"leaves its envelope from {x[0]} = {first:g}"
                )
            )
    shown.print(
        f"{len(result['cells']) * args.runs} runs in {result['wall_time_s']:.1f} s "
        f"({result['runs_per_second']:.1f} runs/s)"
    )
    write_outputs(args, result, lambda stage: write_results(result, stage))
    return 0


@command(
    "robustness",
    f"where the envelope promise holds: a grid of two disturbances ({', '.join(DISTURBANCES)}), "
    "many runs per cell and method",
    run_robustness,
)
def _build_robustness(p: argparse.ArgumentParser) -> None:

    names = ", ".join(f"{k} [{v.unit}]" for k, v in DISTURBANCES.items())
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument(
        "--x",
        nargs="+",
        default=["wind"],
        metavar="NAME [V ...]",
        help=f"first axis: a disturbance ({names}) and its values (default: its grid)",
    )
    p.add_argument(
        "--y",
        nargs="+",
        default=["payload"],
        metavar="NAME [V ...]",
        help="second axis, as --x",
    )
    p.add_argument(
        "--methods",
        nargs="+",
        default=None,
        help=f"methods (default: every registered one, {', '.join(available_methods())})",
    )
    p.add_argument("--runs", type=runs_type, default=20, help="runs per cell and method")
    p.add_argument(
        "--first-seed",
        type=seed_type,
        default=0,
        help="the cells' seeds are FIRST .. FIRST + runs - 1 (a tuning protocol's: 1000)",
    )
    plant_option(p)
    execution_options(p)
    estimation_options(p)
    p.add_argument("--json", help="write the grid as JSON to PATH, or -")
    p.add_argument(
        "--out", help="folder for robustness.json, .csv, runs.csv (a row per run), the heat maps"
    )
