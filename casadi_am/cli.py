"""The ``casadi-am`` command line: one subcommand per job.

Each subcommand parses its arguments here and calls the library; the work itself lives in
the package so that notebooks and scripts can do the same.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from . import __version__
from .backends.registry import DEFAULT_BACKEND
from .backends.settings import PRESETS
from .codegen.generate import CodegenOptions, GeneratedCode
from .codegen.mcu import CPUS as MCU_CPUS
from .codegen.steps import SOLVERS
from .controllers.mpc_generated import MPC_SOLVERS
from .controllers.registry import available_methods
from .exceptions import CasadiAmError, ConfigurationError, LemmaWarning
from .sim.plants import DEFAULT_PLANT, PLANTS, require_plant
from .studies.parallel import Execution
from .studies.tuning import GRIDS

# Off a terminal Rich would cut tables to 80 columns ("casadi-..."): give them room instead.
_WIDTH = None if sys.stdout.isatty() else 160
console = Console(stderr=True, width=None if sys.stderr.isatty() else 160)
out = Console(width=_WIDTH)

Handler = Callable[[argparse.Namespace], int]
_COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Handler, str]] = {}


def command(
    name: str, help_: str, handler: Handler
) -> Callable[[Callable[[argparse.ArgumentParser], None]], Handler]:
    """Register a subcommand: decorate its argument builder, naming its handler."""

    def deco(build: Callable[[argparse.ArgumentParser], None]) -> Handler:
        _COMMANDS[name] = (build, handler, help_)
        return handler

    return deco


def _whole(minimum: int, what: str) -> Callable[[str], int]:
    """An argparse type: a whole number of at least ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value}: {what} of at least {minimum}")
        return value

    return parse


_count = _whole(1, "expected a whole number")
"""Something counted (runs, cases, processes): at least 1."""
_seed = _whole(0, "a seed is a whole number")
"""A random seed: at least 0 (NumPy refuses negative seeds)."""


def _plant(parser: argparse.ArgumentParser, many: bool = False) -> None:
    """``--plant``: the plant to simulate on (several for the studies that compare them)."""
    parser.add_argument(
        "--plant",
        choices=list(PLANTS),
        nargs="+" if many else None,
        default=[DEFAULT_PLANT] if many else DEFAULT_PLANT,
        help="the plant: casadi (the project's own ODE, the arm's mass lumped at the effector) "
        "or mujoco (MuJoCo, the closed-chain arm, the `mujoco` extra)"
        + (
            "; with several, every section runs on the first and the three experiments on "
            "each, side by side"
            if many
            else ""
        ),
    )


def _execution_options(parser: argparse.ArgumentParser) -> None:
    """``--jobs``, ``--dask`` and ``--compiled`` of the studies (see ``Execution``)."""
    parser.add_argument(
        "--jobs", type=_count, help="processes, or local Dask workers (default: the core count)"
    )
    parser.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on a Dask cluster: its scheduler's address (tcp://host:8786), or 'local' to "
        "start a LocalCluster of --jobs workers here (the cluster extra)",
    )
    _compiled_option(parser)
    _deadline_option(parser)


def _milliseconds(text: str) -> float:
    """An argparse type: a positive time in milliseconds."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of milliseconds") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text}: expected a positive time [ms]")
    return value


def _deadline_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--deadline-ms",
        type=_milliseconds,
        help="emulate a real-time budget: each QP solve may take this long [ms] (the solver's "
        "own time limit where it has one; every miss is counted and reported). Off by "
        "default, so that the numbers do not depend on the machine's load",
    )


def _deadline(args: argparse.Namespace) -> float | None:
    """``--deadline-ms`` in seconds (``None``: no deadline)."""
    ms = getattr(args, "deadline_ms", None)
    return None if ms is None else ms * 1e-3


def _compiled_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--compiled",
        action="store_true",
        help="the generated-C path: the whole control period in C for the preset method and "
        "CLIK, around the QP solve for the MPC (needs gcc; the same numbers to rounding)",
    )


def _execution(args: argparse.Namespace) -> Execution:
    return Execution(
        jobs=args.jobs, dask=args.dask, compiled=args.compiled, deadline=_deadline(args)
    )


def _vec3(parser: argparse.ArgumentParser, flag: str, help_: str, required: bool = False) -> None:
    parser.add_argument(
        flag, nargs=3, type=float, metavar=("X", "Y", "Z"), help=help_, required=required
    )


# ------------------------------------------------------------------------------ envelope
def run_envelope(args: argparse.Namespace) -> int:
    from .io import save_figure, write_json
    from .plots import plot_envelope
    from .tracking import Envelope, PresetTrajectory

    env = Envelope.design(args.rho0, args.rho_inf, args.t_p, args.eps_ratio)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LemmaWarning)
        traj = PresetTrajectory(env, args.e0, args.edot0 or np.zeros(3), c=args.c)
    for w in caught:
        console.print(f"[yellow]warning:[/] {w.message}")
    cert = traj.certify()
    data = {
        "decay": env.decay,
        "eps_p": env.eps_p(args.t_p),
        "t_p": args.t_p,
        "rho0": env.rho0,
        "rho_inf": env.rho_inf,
        "e0": traj.e0,
        "edot0": traj.edot0,
        "b": traj.b,
        "c": np.asarray(traj.c, dtype=float),
        "c_min": traj.c_min,
        "eps": traj.eps,
        "satisfies_lemma": traj.satisfies_lemma,
        "certified": cert.certified,
        "worst_margin": cert.worst_margin,
        "worst_margin_time": cert.worst_margin_time,
        "worst_axis": "xyz"[cert.worst_axis],
    }
    table = Table(title="performance envelope and preset trajectory")
    table.add_column("quantity")
    for ax in "xyz":
        table.add_column(ax, justify="right")
    for key in ("rho0", "rho_inf", "e0", "b", "c", "c_min"):
        table.add_row(key, *(f"{v:.4g}" for v in np.asarray(data[key], dtype=float)))
    shown = report_console(args)  # results on stdout, unless the JSON goes there
    shown.print(table)
    verdict = "[green]certified[/]" if cert.certified else "[red]NOT certified[/]"
    shown.print(
        f"l_E = {env.decay:.4g} 1/s, eps_p = {data['eps_p']:.4g} m; {verdict}: worst margin "
        f"{cert.worst_margin:.4g} m at t = {cert.worst_margin_time:.3g} s on axis "
        f"{data['worst_axis']}"
    )
    if args.json:
        write_json(args.json, data)
    if args.plot:
        save_figure(plot_envelope(traj), args.plot)
    return 0 if cert.certified else 3


@command(
    "envelope",
    "design an envelope and a preset trajectory and certify them (exit code 3 when the "
    "certification fails)",
    run_envelope,
)
def _build_envelope(p: argparse.ArgumentParser) -> None:
    _vec3(p, "--e0", "initial tracking error [m]", required=True)
    _vec3(p, "--edot0", "initial error rate [m/s] (default 0)")
    _vec3(p, "--rho0", "initial envelope half-width [m]", required=True)
    _vec3(p, "--rho-inf", "steady-state envelope half-width [m]", required=True)
    p.add_argument("--t-p", type=float, required=True, help="preset time [s]")
    _vec3(p, "--c", "preset-trajectory parameter c [1/s] (default: from Lemma 1)")
    p.add_argument("--eps-ratio", type=float, default=0.1, help="eps_p / ||rho_inf||")
    p.add_argument("--json", help="write the result as JSON to PATH, or - for stdout")
    p.add_argument("--plot", help="write the figure to PATH (.png, .pdf, .svg)")


# ------------------------------------------------------------------------------ simulate
def run_simulate(args: argparse.Namespace) -> int:
    from rich.progress import Progress

    from .io import write_json
    from .report import metrics_table, write_run
    from .sim.runner import run_scenario
    from .sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    duration = scenario.duration_for(args.t_p)
    with Progress(console=console, transient=True) as bar:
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
            deadline=_deadline(args),
        )
    for w in result.warnings:
        console.print(f"[yellow]warning:[/] {w}")
    summary = {"scenario": scenario.name, **result.summary()}
    report_console(args).print(
        metrics_table(
            [summary],
            title=f"{scenario.name}: {args.method} on {args.plant}",
            deadline=args.deadline_ms is not None,
        )
    )
    if args.out:
        _write_folder(args.out, lambda stage: write_run(result, stage))
    if args.animate:
        from .plots import animate_run

        console.print(f"wrote {animate_run(result, args.animate)}")
    if args.render:
        from .sim.mujoco_render import render_run

        console.print(f"wrote {render_run(result, args.render)}")
    if args.json:
        write_json(args.json, summary)
    return 0


def _write_folder(out_dir: str, write: Callable[[Path], list[Path]]) -> None:
    """``write`` the files of ``--out`` into a staging folder, moved into ``out_dir`` whole
    (:func:`~casadi_am.io.staged_folder`), and name each file written."""
    from .io import staged_folder

    with staged_folder(out_dir) as stage:
        paths = [Path(out_dir) / p.relative_to(stage) for p in write(stage)]
    for path in paths:
        console.print(f"wrote {path}")


def report_console(args: argparse.Namespace) -> Console:
    """Where tables go: stdout, unless the JSON goes there (then stderr)."""
    return console if getattr(args, "json", None) == "-" else out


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
    p.add_argument("--seed", type=_seed, default=0, help="noise seed")
    p.add_argument("--t-p", type=float, help="preset time [s] (default: the scenario's)")
    p.add_argument(
        "--backend",
        default=DEFAULT_BACKEND,
        help="QP backend of the allocator",
    )
    _plant(p)
    _compiled_option(p)
    _deadline_option(p)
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
        "--animate",
        metavar="PATH",
        help="write an animation of the run (base, Delta legs, effector, target, envelope), .gif",
    )
    p.add_argument(
        "--render",
        metavar="PATH",
        help="write the run rendered by MuJoCo offscreen (EGL), .gif (the mujoco extra)",
    )


# ------------------------------------------------------------------------------ studies
PROGRESS_EVERY = 10.0
"""[s] between the progress lines a long job writes to stderr when it is not a terminal."""


def _study_progress(label: str):  # type: ignore[no-untyped-def]
    """A progress bar on a terminal; elsewhere (a log, CI) a plain line on stderr every
    :data:`PROGRESS_EVERY` seconds and at the end, so a long job is never silent."""
    import time

    from rich.progress import Progress

    bar = Progress(console=console, transient=True, disable=not console.is_terminal)
    task = bar.add_task(label, total=None)
    last = [time.monotonic()]

    def update(done: int, total: int, part: str = "") -> None:
        bar.update(task, completed=done, total=total)
        now = time.monotonic()
        if not console.is_terminal and (now - last[0] >= PROGRESS_EVERY or done == total):
            last[0] = now
            where = f"{label}, {part}" if part else label
            print(f"{where}: {done}/{total} runs", file=sys.stderr, flush=True)

    return bar, update


def run_tune(args: argparse.Namespace) -> int:
    from .io import write_json
    from .sim.scenario import BUILT_IN, load_scenario
    from .studies.tuning import toml_tables, tune, tune_allocation

    bar, update = _study_progress("tuning")
    with bar:
        if args.allocation:
            scenarios = [load_scenario(name) for name in BUILT_IN]
            result = tune_allocation(
                scenarios, seeds=args.seeds, jobs=_execution(args), progress=update
            )
        else:
            scenario = load_scenario(args.scenario)
            result = tune(scenario, args.methods, args.seeds, _execution(args), update)
    report_console(args).print(toml_tables(result), markup=False, highlight=False)
    if args.json:
        write_json(args.json, result)
    return 0


@command("tune", "choose the baselines' gains by the tuning protocol (studies/tuning.py)", run_tune)
def _build_tune(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--allocation",
        action="store_true",
        help="tune the allocation's parameters on the three experiments instead of the "
        "baselines' gains (studies/tuning.py)",
    )
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument(
        "--methods",
        nargs="+",
        default=list(GRIDS),
        help="the baselines to tune (those with a tuning grid)",
    )
    p.add_argument(
        "--seeds",
        nargs="+",
        type=_seed,
        default=[1000, 1001, 1002],
        help="tuning seeds",
    )
    _execution_options(p)
    p.add_argument("--json", help="write the grid and the choice as JSON to PATH, or -")


def run_compare(args: argparse.Namespace) -> int:
    from .io import write_json
    from .report import metrics_table
    from .sim.scenario import load_scenario
    from .studies.compare import compare, plot_comparison

    bar, update = _study_progress("compare")
    with bar:
        summary, series = compare(
            load_scenario(args.scenario),
            args.runs,
            args.methods,
            _execution(args),
            update,
            args.plant,
        )
    rows = []
    for m, s in summary["methods"].items():
        rows.append(
            {
                "method": m,
                "mean_error_m": s["mean_error_m"]["median"],
                "convergence_time_s": s["convergence_time_s"]["median"],
                "terminal_error_m": s["terminal_error_m"]["median"],
                "envelope_violation_steps": f"{s['runs_inside_envelope']}/{s['runs']} inside",
                "fallbacks": s["fallbacks"],
                "deadline_misses": s["deadline_misses"],
                "max_delta_norm": s["max_delta_norm"],
                "worst_envelope_ratio": s["worst_envelope_ratio"],
                "delta_sources": s["delta_sources"],
            }
        )
    report_console(args).print(
        metrics_table(
            rows,
            f"{summary['scenario']} on {args.plant}: medians of {args.runs} runs",
            deadline=args.deadline_ms is not None,
        )
    )
    if args.out:
        _write_folder(args.out, lambda stage: plot_comparison(summary, series, stage))
    if args.json:
        write_json(args.json, summary)
    return 0


@command("compare", "the three methods on one scenario, many noisy runs in parallel", run_compare)
def _build_compare(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument("--runs", type=_count, default=21, help="runs (seeds 0..N-1)")
    p.add_argument(
        "--methods",
        nargs="+",
        default=None,
        help="methods to compare (default: every registered one, "
        f"{', '.join(available_methods())})",
    )
    _execution_options(p)
    _plant(p)
    p.add_argument("--json", help="write the statistics as JSON to PATH, or -")
    p.add_argument("--out", help="folder for the figures")


def run_sweep_tp(args: argparse.Namespace) -> int:
    from .io import write_json
    from .sim.scenario import load_scenario
    from .studies import paper
    from .studies.compare import plot_sweep, sweep_tp

    bar, update = _study_progress("t_p sweep")
    with bar:
        result = sweep_tp(
            load_scenario(args.scenario), args.t_p, args.runs, _execution(args), update, args.plant
        )
    table = Table(title=f"terminal error against t_p on {args.plant}, {args.runs} runs each")
    # Metres, as in every other command's tables and JSON.
    for col in ("t_p (s)", "terminal error (m)", "sd (m)", "convergence (s)", "inside envelope"):
        table.add_column(col, justify="right")
    for t, s in result["t_p"].items():
        te = s["terminal_error_m"]
        table.add_row(
            t,
            "-" if te["median"] is None else f"{te['median']:.4g}",
            "-" if te["std"] is None else f"{te['std']:.2g}",
            str(s["convergence_time_s"]["median"]),
            f"{s['runs_inside_envelope']}/{s['runs']}",
        )
    report_console(args).print(table)
    if args.out:
        console.print(f"wrote {plot_sweep(result, Path(args.out), paper.TP_SWEEP)}")
    if args.json:
        write_json(args.json, result)
    return 0


@command("sweep-tp", "terminal error of the preset method against the preset time", run_sweep_tp)
def _build_sweep_tp(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="static-point", help="built-in name or TOML file")
    p.add_argument(
        "--t-p", nargs="+", type=float, default=[5.0, 10.0, 15.0, 20.0], help="preset times [s]"
    )
    p.add_argument("--runs", type=_count, default=21, help="runs (seeds 0..N-1)")
    _execution_options(p)
    _plant(p)
    p.add_argument("--json", help="write the statistics as JSON to PATH, or -")
    p.add_argument("--out", help="folder for the figure")


def run_reproduce(args: argparse.Namespace) -> int:
    from .studies.reproduce import reproduce

    bar, update = _study_progress("reproduce")

    def progress(name: str, done: int, total: int) -> None:
        bar.update(bar.task_ids[0], description=name)
        update(done, total, name)

    with bar:
        result = reproduce(
            Path(args.out), args.runs, args.peg_trials, _execution(args), progress, args.plant
        )
    out.print(f"wrote {Path(args.out) / 'report.md'} in {result['wall_time_s']:.0f} s")
    return 0


@command("reproduce", "the paper's Section V as a Markdown report with figures", run_reproduce)
def _build_reproduce(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="folder for report.md, JSON and figures")
    p.add_argument("--runs", type=_count, default=21, help="runs per method and per t_p")
    p.add_argument("--peg-trials", type=_count, default=16, help="peg-in-hole trials")
    _execution_options(p)
    _plant(p, many=True)


def run_robustness(args: argparse.Namespace) -> int:
    from .io import write_json
    from .sim.scenario import load_scenario
    from .studies.robustness import DISTURBANCES, limits_of_promise, robustness, write_results

    def axis(values: list[str], flag: str) -> tuple[str, list[float]]:
        name, *rest = values
        if name not in DISTURBANCES:
            raise ConfigurationError(
                f"{flag} {name}: unknown disturbance; known: {', '.join(DISTURBANCES)}"
            )
        try:
            nums = [float(v) for v in rest] if rest else list(DISTURBANCES[name][2])
        except ValueError:
            raise ConfigurationError(f"{flag} {' '.join(values)}: values must be numbers") from None
        return name, nums

    x, y = axis(args.x, "--x"), axis(args.y, "--y")
    bar, update = _study_progress("robustness")
    with bar:
        result = robustness(
            load_scenario(args.scenario),
            x,
            y,
            args.methods,
            args.runs,
            _execution(args),
            update,
            args.plant,
        )
    table = Table(title=f"{result['scenario']}: {args.runs} runs per cell")
    columns = ["method", x[0], y[0], "inside", "converged", "terminal median (cm)", "p95 (cm)"]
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
            "-" if tm is None else f"{100 * tm:.2f}",
            "-" if tp is None else f"{100 * tp:.2f}",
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
    if args.out:
        _write_folder(args.out, lambda stage: write_results(result, stage))
    if args.json:
        write_json(args.json, result)
    return 0


@command(
    "robustness",
    "where the envelope promise holds: a grid of two disturbances (wind, gust, payload, "
    "latency, noise), many runs per cell and method",
    run_robustness,
)
def _build_robustness(p: argparse.ArgumentParser) -> None:
    from .studies.robustness import DISTURBANCES

    names = ", ".join(f"{k} [{v[1]}]" for k, v in DISTURBANCES.items())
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
    p.add_argument("--runs", type=_count, default=20, help="runs per cell and method")
    _plant(p)
    _execution_options(p)
    p.add_argument("--json", help="write the grid as JSON to PATH, or -")
    p.add_argument("--out", help="folder for robustness.json, .csv and the heat maps")


# ------------------------------------------------------------------------------ codegen
def run_codegen(args: argparse.Namespace) -> int:
    from .codegen import CodegenOptions, generate
    from .codegen.generate import remove_previous_generation, require_writable
    from .io import staged_folder, write_json

    opts = CodegenOptions(
        target=args.target,
        solver=args.solver,
        prefix=args.prefix,
        use_float=args.float,
        horizon=args.horizon,
        tracking_weight=args.tracking_weight,
        solver_source=args.solver_source,
    )
    if args.target_cpu:  # before anything is written
        from .codegen.mcu import require_mcu_target

        require_mcu_target(args.target_cpu, opts)
    folder = Path(args.out)
    require_writable(folder, args.force)
    # Generated, built and checked in a staging folder, moved into --out when complete: an
    # interrupted or failed run leaves --out as it was (the previous generation, or nothing).
    clear = remove_previous_generation if args.force else None
    with staged_folder(folder, clear=clear) as stage:
        gen = generate(stage, opts)
        result, passed = _codegen_checks(args, gen)
    result["folder"] = str(folder)
    console.print(f"wrote {folder} ({opts.name}_casadi.c/.h, step, adapter, build files)")
    if args.json:
        write_json(args.json, result)
    return 0 if passed else 4


def _codegen_checks(args: argparse.Namespace, gen: GeneratedCode) -> tuple[dict[str, Any], bool]:
    """``codegen``'s build, ``--check`` and ``--target-cpu`` on the generated folder: the
    JSON result, and whether every check that ran passed."""
    from .codegen import build, check

    opts = gen.options
    result: dict[str, Any] = {**gen.stamp}
    if args.compile or args.check:
        build(gen)
        console.print(f"compiled {gen.library.name}, example, cam_bench, cam_check")
    if args.check:
        report = check(gen)
        result.update(report.as_dict())
        table = Table(title=f"{opts.name} ({opts.solver}) against the model")
        table.add_column("check")
        table.add_column("result", justify="right")
        where = " (where C solved)" if opts.use_float else ""
        table.add_row(
            f"max |C - model|{where}, {report.random_inputs} random inputs",
            f"{report.max_abs_diff:.2e}",
        )
        for sc, v in report.max_abs_diff_closed_loop.items():
            table.add_row(f"max |C - model|{where}, closed loop {sc}", f"{v:.2e}")
        table.add_row(
            "C step median / p99 (us), closed loop",
            f"{report.c_step_us_median:.2f} / {report.c_step_us_p99:.2f}",
        )
        table.add_row(
            "C step median / p99 (us), random (stress)",
            f"{report.c_step_us_median_random:.2f} / {report.c_step_us_p99_random:.2f}",
        )
        table.add_row(
            "Python step median (us), closed loop / random",
            f"{report.python_step_us_median:.1f} / {report.python_step_us_median_random:.1f}",
        )
        table.add_row("heap allocations in the loop", str(report.mallocs_in_loop))
        table.add_row(
            "C fallbacks: compared / bench closed loop / bench random",
            " / ".join(str(v) for v in report.fallbacks.values()),
        )
        table.add_row("ASan + UBSan / valgrind", f"{report.sanitizers} / {report.valgrind}")
        table.add_row(
            f"passed (tolerance {report.tolerance:.0e}, no allocation)", str(report.passed)
        )
        report_console(args).print(table)
    if args.target_cpu:
        from .codegen.mcu import check_mcu

        mcu = check_mcu(gen, args.target_cpu)
        result["mcu"] = mcu.as_dict()
        table = Table(title=f"{opts.name} ({opts.solver}) on a {mcu.cpu} (QEMU MPS2-AN500)")
        table.add_column("measure")
        table.add_column("value", justify="right")
        table.add_row("flash: the step's code, solver included (B)", str(mcu.code_bytes))
        table.add_row("static data (B)", str(mcu.static_data_bytes))
        table.add_row("RAM: the workspace struct (B)", str(mcu.workspace_bytes))
        table.add_row("RAM: heap allocated by init (B)", str(mcu.heap_bytes))
        table.add_row("the example image, text (B)", str(mcu.example_text_bytes))
        table.add_row(
            f"max relative difference to the host (bound {mcu.tolerance:.0e})",
            f"{mcu.max_rel_diff:.1e}",
        )
        table.add_row("passed", str(mcu.passed))
        report_console(args).print(table)
    result.update(gen.stamp)  # with the checks' outcomes
    passed = (not args.check or result.get("passed")) and (
        not args.target_cpu or result["mcu"]["passed"]
    )
    return result, bool(passed)


@command("codegen", "generate C for the allocator or the whole controller step", run_codegen)
def _build_codegen(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="output folder (must be empty unless --force)")
    p.add_argument(
        "--target",
        choices=["allocator", "controller", "mpc"],
        default="allocator",
        help="the allocation step alone, the whole control step (tracking law included), or "
        "the MPC baseline's step (--horizon, --tracking-weight)",
    )
    p.add_argument(
        "--solver",
        choices=list(SOLVERS),
        default="daqp",
        help="QP solver in the generated step: daqp (recommended: hot started, the fastest "
        "on random and closed-loop inputs; links the DAQP library of CasADi's wheel, or "
        "compiles DAQP's sources with --solver-source), qrqp "
        "(generated into the source, nothing to link: any C99 target; not for --target mpc), "
        "osqp (links OSQP from CasADi's wheel)",
    )
    p.add_argument(
        "--horizon",
        type=int,
        default=CodegenOptions.horizon,
        help="the MPC's horizon N (target mpc)",
    )
    p.add_argument(
        "--tracking-weight",
        type=float,
        default=CodegenOptions.tracking_weight,
        help="the MPC's tracking weight q [1/s^2] (target mpc)",
    )
    p.add_argument(
        "--target-cpu",
        choices=list(MCU_CPUS),
        help="also build the example for this microcontroller, run it on QEMU, compare with "
        "the host and measure code and workspace size (qrqp, or daqp with --solver-source; "
        "needs arm-none-eabi-gcc, newlib and qemu-system-arm)",
    )
    p.add_argument(
        "--solver-source",
        metavar="PATH|pypi",
        help="compile the solver from its C sources in the folder instead of linking CasADi's "
        "wheel (daqp): DAQP 0.5.1's source distribution (daqp-0.5.1.tar.gz or its unpacked "
        "folder), or 'pypi' to download it with pip; the folder then builds with a C "
        "compiler alone, also for --target-cpu",
    )
    p.add_argument("--prefix", default="cam", help="prefix of the C function names")
    p.add_argument("--float", action="store_true", help="single precision")
    p.add_argument("--compile", action="store_true", help="build with make")
    p.add_argument(
        "--check",
        action="store_true",
        help="build, compare with the model, benchmark, sanitizers, valgrind",
    )
    p.add_argument("--force", action="store_true", help="overwrite the generator's files")
    p.add_argument("--json", help="write the stamp and the check as JSON to PATH, or -")


# ------------------------------------------------------------------------------ demo
def run_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo as demo

    return demo(Path(args.out), console=out, plant=args.plant, compiled=args.compiled)


@command("demo", "the main job: run the paper's static-point experiment and report it", run_demo)
def _build_demo(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="casadi-am-demo", help="folder for figures and summary")
    _plant(p)
    _compiled_option(p)


# ------------------------------------------------------------------------------ bench-step
def run_bench_step(args: argparse.Namespace) -> int:
    from rich.progress import Progress

    from .bench.step import bench_step
    from .io import write_json

    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("allocation steps", total=args.cases)
        result = bench_step(
            args.backends,
            n_cases=args.cases,
            repeats=args.repeats,
            seed=args.seed,
            progress=lambda done, total: bar.update(task, completed=done),
        )
    rows = sorted(result["backends"].items(), key=lambda kv: kv[1]["median_us"])
    table = Table(title=f"allocation step (build + solve + apply), {args.cases} problems")
    for col in ("backend", "median (us)", "p99 (us)", "max |x - ref|", "fallbacks"):
        table.add_column(col, justify="left" if col == "backend" else "right")
    for name, r in rows:
        table.add_row(
            name,
            f"{r['median_us']:.1f}",
            f"{r['p99_us']:.1f}",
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
    p.add_argument("--cases", type=_count, default=400, help="allocation problems")
    p.add_argument(
        "--repeats",
        type=_count,
        default=5,
        help="timings per problem, the minimum kept",
    )
    p.add_argument("--seed", type=_seed, default=0, help="seed of the cases")
    p.add_argument("--json", help="write the result as JSON to PATH, or - for stdout")


# ------------------------------------------------------------------------------ bench-sim
def run_bench_sim(args: argparse.Namespace) -> int:
    from .bench.sim import bench_sim
    from .io import write_json

    bar, update = _study_progress("bench-sim")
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
    p.add_argument("--repeats", type=_count, default=5, help="runs per path")
    p.add_argument(
        "--generated-mpc",
        nargs="?",
        const=MPC_SOLVERS[0],
        choices=list(MPC_SOLVERS),
        metavar="SOLVER",
        help="the MPC's compiled path runs its generated C step with SOLVER (default "
        f"{MPC_SOLVERS[0]}; one of {', '.join(MPC_SOLVERS)}) against the Python MPC (needs gcc)",
    )
    p.add_argument("--json", help="write the rows as JSON to PATH, or -")


# ------------------------------------------------------------------------------ bench-plant
def run_bench_plant(args: argparse.Namespace) -> int:
    from .io import write_json
    from .sim.mujoco_model import MujocoSettings
    from .studies.plants import arm_step, bench_plants

    bar, update = _study_progress("bench-plant")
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
    p.add_argument("--repeats", type=_count, default=3, help="runs per scenario and plant")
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
    from rich.progress import Progress

    from .bench import problems as problem_sets
    from .bench.qp import backend_table, bench_qp, markdown, plot
    from .io import write_json, write_text

    sets, presets = list(dict.fromkeys(args.problems)), list(dict.fromkeys(args.preset))
    if args.sample is not None and args.sample < 1:  # before the sets are built
        raise ConfigurationError(f"--sample {args.sample}: expected at least 1 problem")
    if args.budget is not None and not args.budget > 0:
        raise ConfigurationError(f"--budget {args.budget}: expected a positive time [s]")
    if len(sets) > 1 and (args.export or args.export_qpbenchmark):
        raise ConfigurationError("--export and --export-qpbenchmark take one --problems set")
    results = []
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("problem set", total=None)
        step = lambda msg: bar.update(task, description=msg)  # noqa: E731
        for name in sets:
            if name == "allocation":
                ps = problem_sets.allocation_problems(progress=step)
            else:
                ps = problem_sets.mpc_problems(progress=step)
            if args.sample is not None:
                ps = ps.sample(args.sample)
            if args.export:
                problem_sets.export(ps, args.export)
                console.print(f"exported {len(ps.problems)} problems to {args.export}")
            if args.export_qpbenchmark:
                from .bench.qpbenchmark_set import export_test_set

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
        "max error",
        "warm/cold (us)",
    ):
        table.add_column(col, justify="left" if col == "backend" else "right")
    for name, r in rows:
        ws = r["warm_start"]
        success = f"{100 * r['success_rate']:.1f}%"
        if r["budget_exceeded"]:
            success += f" (budget: {r['completed']} run)"
        table.add_row(
            name,
            success,
            f"{100 * r['solved_in_period_rate']:.1f}%",
            f"{r['shifted_geomean_us']:.1f}"
            if args.metric == "project"
            else f"{1e6 * r['qpbenchmark_geomean_s']:.1f}",
            f"{r['median_us']:.1f}",
            f"{r['p99_us']:.1f}",
            "-" if r["max_error"] is None else f"{r['max_error']:.1e}",
            "-" if ws is None else f"{ws['warm_median_us']:.0f}/{ws['cold_median_us']:.0f}",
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


# ------------------------------------------------------------------------------ main
def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="casadi-am",
        description="Prespecified-performance kinematic tracking for aerial manipulators.",
        epilog="Exit codes: 0 success; 2 bad input or an unusable output path (one line on "
        "stderr, nothing written); 3 envelope: the design is not certified.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (build, handler, help_) in _COMMANDS.items():
        sp = sub.add_parser(
            name,
            help=help_,
            description=help_,
            formatter_class=_DefaultsFormatter,
        )
        build(sp)
        sp.set_defaults(handler=handler)
    return parser


class _DefaultsFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless it has none (``None``, a flag)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "%(default)" not in text:
            text += " (default: %(default)s)"
        return text


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def check_outputs(args: argparse.Namespace) -> None:
    """Check every output a command was asked to write *before* it does any work, so that a
    long job never fails at its end on a path it could not use.

    Raises:
        ConfigurationError: ``--out`` names an existing file; ``--json``, ``--plot`` or
            ``--export`` names a folder; ``--plot`` has a format Matplotlib is not asked
            for here.
    """
    out = getattr(args, "out", None)
    if out and Path(out).exists() and not Path(out).is_dir():
        raise ConfigurationError(f"--out {out}: is a file; expected a folder (new or existing)")
    for flag in ("json", "plot", "export", "animate", "render"):
        target = getattr(args, flag, None)
        if target and target != "-" and Path(target).is_dir():
            raise ConfigurationError(f"--{flag} {target}: is a folder; expected a file path")
    for flag in ("animate", "render"):
        target = getattr(args, flag, None)
        if target and Path(target).suffix.lower() != ".gif":
            raise ConfigurationError(f"--{flag} {target}: the animation is written as .gif")
    if getattr(args, "render", None):
        require_plant("mujoco")  # the renderer is MuJoCo's, whatever the plant
    plot = getattr(args, "plot", None)
    if plot and Path(plot).suffix.lower() not in FIGURE_SUFFIXES:
        raise ConfigurationError(
            f"--plot {plot}: unknown figure format; expected one of {', '.join(FIGURE_SUFFIXES)}"
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``casadi-am`` console script. Returns the exit code."""
    from .interrupts import exit_code, signal_name, sigterm_raises

    args = build_parser().parse_args(argv)
    try:
        with sigterm_raises():
            check_outputs(args)
            return int(args.handler(args))
    except CasadiAmError as err:
        # The message is plain text: Rich would read "[solvers]" or "[envelope]" as markup.
        console.print(f"[red]error:[/] {escape(str(err))}", soft_wrap=True)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (interrupts.Terminated)
        console.print(
            f"[red]stopped[/] by {signal_name(exc)}: queued runs cancelled, workers stopped, "
            "no output folder half-written",
            soft_wrap=True,
        )
        return exit_code(exc)


if __name__ == "__main__":
    sys.exit(main())
