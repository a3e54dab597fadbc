"""The benchmarks: ``bench-step``, ``bench-sim``, ``bench-plant``, ``bench-qp``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rich.markup import escape
from rich.table import Table

from ..backends.registry import DEFAULT_BACKEND
from ..backends.settings import PRESETS
from ..bench import problems as problem_sets
from ..bench.qp import backend_table, bench_qp, markdown, percent, plot
from ..bench.qpbenchmark_set import export_test_set
from ..bench.sim import bench_sim
from ..bench.step import bench_step
from ..controllers.registry import available_methods
from ..exceptions import ConfigurationError
from ..io import write_json, write_text
from ..native.options import MPC_SOLVERS
from ..sim.mujoco_model import MujocoSettings
from ..sim.plants import PLANTS
from ..studies.plants import arm_step, bench_plants
from .common import (
    command,
    console,
    count_type,
    progress_bar,
    report_console,
    seed_type,
    study_progress,
)


# ------------------------------------------------------------------------------ bench-step
def run_bench_step(args: argparse.Namespace) -> int:
    with progress_bar() as bar:
        task = bar.add_task("allocation steps", total=args.cases)
        result = bench_step(
            args.backends,
            n_cases=args.cases,
            repeats=args.repeats,
            seed=args.seed,
            progress=lambda done, total: bar.update(task, completed=done),
        )
    rows = sorted(result["backends"].items(), key=lambda kv: kv[1]["median_us"])
    table = Table(
        title=f"allocation step (build + solve + apply), {args.cases} problems: minimum of "
        f"{args.repeats} calls (median, p99) and the first call (median)"
    )
    cols = ("backend", "median (us)", "p99 (us)", "first call (us)", "max |x - ref|", "fallbacks")
    for col in cols:
        table.add_column(col, justify="left" if col == "backend" else "right")
    for name, r in rows:
        table.add_row(
            name,
            f"{r['median_us']:.1f}",
            f"{r['p99_us']:.1f}",
            f"{r['first_call_median_us']:.1f}",
            f"{r['max_error']:.1e}",
            str(r["fallbacks"]),
        )
    report_console(args).print(table)
    if result["daqp_call"]:
        calls = Table(title="the DAQP call on the same QPs (minimum of the repeats, median)")
        for col in ("call", "median (us)", "over daqp.solve (us)"):
            calls.add_column(col, justify="left" if col == "call" else "right")
        for name, r in result["daqp_call"].items():
            calls.add_row(name, f"{r['median_us']:.2f}", f"{r['over_bare_us']:.2f}")
        report_console(args).print(calls)
    if args.json:
        write_json(args.json, result)
    return 0


@command(
    "bench-step",
    "time one allocation step (build, solve, apply) per QP backend, beside qpsolvers' solve_qp",
    run_bench_step,
)
def _build_bench_step(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backends", nargs="+", help="backend names (default: all available)")
    p.add_argument("--cases", type=count_type, default=400, help="allocation problems")
    p.add_argument(
        "--repeats",
        type=count_type,
        default=5,
        help="timings per problem, the minimum kept",
    )
    p.add_argument("--seed", type=seed_type, default=0, help="seed of the cases")
    p.add_argument("--json", help="write the result as JSON to PATH, or - for stdout")


# ------------------------------------------------------------------------------ bench-sim
def run_bench_sim(args: argparse.Namespace) -> int:

    bar, update = study_progress("bench-sim")
    with bar:
        rows = bench_sim(args.scenarios, args.methods, args.repeats, update, args.generated_mpc)
    table = Table(title=f"closed-loop runs, median of {args.repeats} per path, interleaved")
    for col in (
        "scenario",
        "method",
        "Python RTF",
        "compiled RTF",
        "speed-up",
        "Python wall (s)",
        "compiled wall (s)",
        "max |e_C - e_Py| (m)",
    ):
        table.add_column(col, justify="left" if col in ("scenario", "method") else "right")
    for r in rows:
        table.add_row(
            escape(r["scenario"]),
            r["method"]
            + (f" ({r['compiled_backend']})" if r["compiled_backend"] != DEFAULT_BACKEND else ""),
            f"{r['python_rtf']:.1f}",
            f"{r['compiled_rtf']:.1f}",
            f"{r['speedup']:.1f}x",
            f"{r['python_wall_s']:.3f}",
            f"{r['compiled_wall_s']:.3f}",
            f"{r['max_error_difference_m']:.1e}",
        )
    report_console(args).print(table)
    if args.json:
        write_json(args.json, rows)
    return 0


@command(
    "bench-sim",
    "real-time factor of closed-loop runs, Python path against --compiled, side by side",
    run_bench_sim,
)
def _build_bench_sim(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenarios", nargs="+", default=["static-point"], help="built-in names or TOML files"
    )
    p.add_argument(
        "--methods", nargs="+", default=list(available_methods()), help="methods to time"
    )
    p.add_argument("--repeats", type=count_type, default=5, help="runs per path")
    p.add_argument(
        "--generated-mpc",
        nargs="?",
        const=MPC_SOLVERS[0],
        choices=list(MPC_SOLVERS),
        metavar="SOLVER",
        help="the solver of the MPC's generated C step on the compiled path (it runs the "
        f"generated step in any case, with {MPC_SOLVERS[0]} by default; one of "
        f"{', '.join(MPC_SOLVERS)}), against the Python MPC",
    )
    p.add_argument("--json", help="write the rows as JSON to PATH, or -")


# ------------------------------------------------------------------------------ bench-plant
def run_bench_plant(args: argparse.Namespace) -> int:

    bar, update = study_progress("bench-plant")
    with bar:
        rows = bench_plants(args.plant, args.scenarios, args.method, args.repeats, update)
    steps = [arm_step(p) for p in args.plant]
    if "mujoco" in args.plant:
        steps += [
            arm_step("mujoco", mujoco=MujocoSettings(timestep=h))
            for h in args.mujoco_timesteps
            if h != MujocoSettings().timestep
        ]
    table = Table(title=f"{args.method} runs, median of {args.repeats} per plant, side by side")
    for col in (
        "scenario",
        "plant",
        "real-time factor",
        "plant step (us / period)",
        "mean error (m)",
        "terminal error (m)",
        "envelope violations",
    ):
        table.add_column(col, justify="left" if col in ("scenario", "plant") else "right")
    for r in rows:
        table.add_row(
            escape(r["scenario"]),
            r["plant"],
            f"{r['realtime_factor_median']:.1f}",
            f"{r['plant_step_us_median']:.0f}",
            f"{r['mean_error_m']:.4f}",
            "-" if r["terminal_error_m"] is None else f"{r['terminal_error_m']:.4f}",
            str(r["envelope_violation_steps"]),
        )
    shown = report_console(args)
    shown.print(table)
    steps_table = Table(title="open-loop step of one servo (0.75 rad), base set-point held")
    for col in (
        "plant",
        "MuJoCo step (ms)",
        "plant step (us / period)",
        "peak base deviation (mm)",
        "largest loop gap (mm)",
        "joint error (mrad)",
    ):
        steps_table.add_column(col, justify="left" if col == "plant" else "right")
    for a in steps:
        gap, h = a["max_closure_error_m"], a["timestep_s"]
        steps_table.add_row(
            a["plant"],
            "-" if h is None else f"{1e3 * h:g}",
            f"{a['step_us']:.0f}",
            f"{1e3 * a['peak_base_deviation_m']:.1f}",
            "-" if gap is None else f"{1e3 * gap:.3f}",
            f"{1e3 * a['joint_error_rad']:.2f}",
        )
    shown.print(steps_table)
    if args.json:
        write_json(args.json, {"runs": rows, "arm_step": steps})
    return 0


@command(
    "bench-plant",
    "real-time factor of closed-loop runs on each plant, side by side, and an arm step",
    run_bench_plant,
)
def _build_bench_plant(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--plant",
        nargs="+",
        choices=list(PLANTS),
        default=list(PLANTS),
        help="the plants to measure",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=["static-point", "aerial-grasping", "peg-in-hole"],
        help="built-in names or TOML files",
    )
    p.add_argument("--method", default="preset", help=f"one of {', '.join(available_methods())}")
    p.add_argument("--repeats", type=count_type, default=3, help="runs per scenario and plant")
    p.add_argument(
        "--mujoco-timesteps",
        nargs="+",
        type=float,
        default=[0.001, 0.002],
        metavar="S",
        help="MuJoCo steps [s] to measure the arm step's loop gap and cost at (the runs use "
        "the default, 0.001)",
    )
    p.add_argument("--json", help="write the rows as JSON to PATH, or -")


# ------------------------------------------------------------------------------ bench-qp
def run_bench_qp(args: argparse.Namespace) -> int:
    sets, presets = list(dict.fromkeys(args.problems)), list(dict.fromkeys(args.preset))
    if args.sample is not None and args.sample < 1:  # before the sets are built
        raise ConfigurationError(f"--sample {args.sample}: expected at least 1 problem")
    if args.budget is not None and not args.budget > 0:
        raise ConfigurationError(f"--budget {args.budget}: expected a positive time [s]")
    if len(sets) > 1 and (args.export or args.export_qpbenchmark):
        raise ConfigurationError("--export and --export-qpbenchmark take one --problems set")
    results = []
    with progress_bar() as bar:
        task = bar.add_task("problem set", total=None)
        step = lambda msg: bar.update(task, description=msg)  # noqa: E731
        for name in sets:
            if name == "allocation":
                ps = problem_sets.allocation_problems(progress=step, sample=args.sample)
            else:
                ps = problem_sets.mpc_problems(progress=step, sample=args.sample)
            if args.export:
                problem_sets.export(ps, args.export)
                console.print(f"exported {len(ps.problems)} problems to {args.export}")
            if args.export_qpbenchmark:
                module = export_test_set(ps, args.export_qpbenchmark)
                console.print(
                    f"exported {len(ps.problems)} problems as a qpbenchmark test set: run "
                    f"`qpbenchmark {module} run --solver daqp`"
                )
            names = args.backends or None
            for preset in presets:

                def tick(backend: str, preset: str = preset) -> None:
                    bar.update(task, description=f"{backend} ({preset})")

                results.append(bench_qp(ps, names, preset, tick=tick, budget_s=args.budget))
    for result in results:
        _print_bench_qp(args, result)
    if len(results) > 1:
        console.print(backend_table(results))
    if args.out:
        out_dir = Path(args.out)
        for result in results:
            stem = f"bench_qp_{result['problems']}_{result['preset']}"
            write_text(out_dir / f"{stem}.md", markdown(result))
            console.print(f"wrote {plot(result, out_dir / f'{stem}.png')}")
        if len(results) > 1:
            console.print(f"wrote {write_text(out_dir / 'backends.md', backend_table(results))}")
    if args.json:
        write_json(args.json, results[0] if len(results) == 1 else results)
    return 0


def _print_bench_qp(args: argparse.Namespace, result: dict[str, Any]) -> None:
    key = "shifted_geomean_us" if args.metric == "project" else "qpbenchmark_geomean_s"
    rows = sorted(result["backends"].items(), key=lambda kv: (-kv[1]["success_rate"], kv[1][key]))
    table = Table(title=f"{result['count']} {result['problems']} QPs, preset {result['preset']}")
    for col in (
        "backend",
        "success",
        "in 10 ms",
        "shgeom (us)" if args.metric == "project" else "qpbenchmark shgeom (us)",
        "median (us)",
        "p99 (us)",
        "max |x - x_ref|",
        "warm/cold (us)",
    ):
        table.add_column(col, justify="left" if col == "backend" else "right")
    for name, r in rows:
        ws = r["warm_start"]
        success = percent(r["success_rate"])
        if r["budget_exceeded"]:
            success += f" (budget: {r['completed']} run)"
        table.add_row(
            name,
            success,
            percent(r["solved_in_period_rate"]),
            f"{r['shifted_geomean_us']:.1f}"
            if args.metric == "project"
            else f"{1e6 * r['qpbenchmark_geomean_s']:.1f}",
            f"{r['median_us']:.1f}",
            f"{r['p99_us']:.1f}",
            "-" if r["max_error"] is None else f"{r['max_error']:.1e}",
            "-" if ws is None else f"{ws['warm_median_us']:.0f}/{ws['cold_median_us']:.0f}",
        )
    table.caption = (
        "success: found and within the preset's tolerance by qpbenchmark's residuals; max "
        "|x - x_ref|: over the solved problems, against the set's reference solutions "
        "(quadprog at 1e-12, or DAQP)"
    )
    report_console(args).print(table)


@command(
    "bench-qp",
    "compare QP backends on this controller's problems (qpbenchmark protocol)",
    run_bench_qp,
)
def _build_bench_qp(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backends", nargs="+", help="backend names (default: all available)")
    p.add_argument(
        "--preset",
        nargs="+",
        choices=list(PRESETS),
        default=["mid"],
        help="tolerance presets (qpbenchmark's: low 1e-3, mid 1e-6, high 1e-9); with several "
        "presets or problem sets a combined backend table follows",
    )
    p.add_argument(
        "--problems",
        nargs="+",
        choices=["allocation", "mpc"],
        default=["allocation"],
        help="the allocator's QPs, the MPC baseline's, or both",
    )
    p.add_argument(
        "--budget",
        type=float,
        default=None,
        metavar="SECONDS",
        help="wall-time budget of one backend on one set at one preset; a backend over it "
        "is not run on the rest, which count as failures. Off by default: a wall-clock "
        "cut-off makes the success rate depend on the machine's load",
    )
    p.add_argument(
        "--sample",
        type=int,
        metavar="N",
        help="benchmark N evenly spaced problems of the set instead of all of them",
    )
    p.add_argument("--json", help="write the results as JSON to PATH, or -")
    p.add_argument("--out", help="folder for the Markdown report and the figure")
    p.add_argument("--export", help="write the problem set with references to PATH (.npz)")
    p.add_argument(
        "--export-qpbenchmark",
        metavar="DIR",
        help="write the problem set into DIR as a qpbenchmark test set (a module and its "
        "data) for qpbenchmark's own harness (the bench extra installs qpbenchmark)",
    )
    p.add_argument(
        "--metric",
        choices=["project", "qpbenchmark"],
        default="project",
        help="the shifted geometric mean shown and ranked by: the project's (shift 10 us, "
        "every failure charged 10 ms) or qpbenchmark's (shift 10 s, only an unsolved "
        "problem charged the time limit); the JSON has both",
    )
