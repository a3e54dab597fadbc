"""``casadi-am codegen``: generate C for the allocator, the controller step or the MPC step."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rich.table import Table

from ..codegen import CodegenOptions, build, check, generate
from ..codegen.mcu import CPUS as MCU_CPUS
from ..codegen.mcu import check_mcu, require_mcu_target
from ..io import staged_folder, write_json
from ..native.generate import remove_previous_generation, require_writable
from ..native.options import GeneratedCode
from ..native.steps import SOLVERS
from ..native.targets import TARGETS
from ..sim.scenario import load_scenario
from .common import (
    command,
    console,
    report_console,
)


def run_codegen(args: argparse.Namespace) -> int:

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
        require_mcu_target(args.target_cpu, opts)
    # The vehicle (robot, limits) and the tracking gains of --scenario, or the default robot's.
    sc = load_scenario(args.scenario) if args.scenario else None
    model: dict[str, Any] = {}
    if sc is not None:
        model = {"robot": sc.vehicle.robot, "limits": sc.vehicle.limits, "gains": sc.gains}
    folder = Path(args.out)
    require_writable(folder, args.force)
    # Generated, built and checked in a staging folder, moved into --out when complete: an
    # interrupted or failed run leaves --out as it was (the previous generation, or nothing).
    clear = remove_previous_generation if args.force else None
    with staged_folder(folder, clear=clear) as stage:
        gen = generate(stage, opts, **model)
        result, passed = _codegen_checks(args, gen)
    result["folder"] = str(folder)
    result["scenario"] = args.scenario  # whose vehicle and gains (None: the default robot's)
    console.print(f"wrote {folder} ({opts.name}_casadi.c/.h, step, adapter, build files)")
    if args.json:
        write_json(args.json, result)
    return 0 if passed else 4


def _codegen_checks(args: argparse.Namespace, gen: GeneratedCode) -> tuple[dict[str, Any], bool]:
    """``codegen``'s build, ``--check`` and ``--target-cpu`` on the generated folder: the
    JSON result, and whether every check that ran passed."""

    opts = gen.options
    result: dict[str, Any] = {**gen.stamp}
    if args.compile or args.check:
        build(gen)
        console.print(f"compiled {gen.library.name}, example, cam_bench, cam_check")
    if args.check:  # closed loop: the built-in experiments, or --scenario's on its vehicle
        report = check(gen, scenarios=(args.scenario,) if args.scenario else None)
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
            f"max |C - model| (where both solved) / input scale, {report.flight_inputs} "
            "flight extremes",
            f"{report.max_abs_diff_flight:.2e}",
        )
        table.add_row("max |sdot| - v_max (m/s), any status", f"{report.limit_excess:.1e}")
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
            "C fallbacks: compared / flight / bench closed loop / bench random",
            " / ".join(
                str(report.fallbacks[k])
                for k in ("compared", "flight", "bench_closed_loop", "bench_random")
            ),
        )
        table.add_row(
            "model fallbacks where C solved, flight (not compared)",
            str(report.fallbacks["flight_model"]),
        )
        table.add_row("ASan + UBSan / valgrind", f"{report.sanitizers} / {report.valgrind}")
        table.add_row(
            f"passed (tolerance {report.tolerance:.0e}, no allocation)", str(report.passed)
        )
        report_console(args).print(table)
    if args.target_cpu:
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


@command("codegen", "generate C for a step: the allocator, the controller, the MPC", run_codegen)
def _build_codegen(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="output folder (must be empty unless --force)")
    p.add_argument(
        "--scenario",
        help="built-in name or TOML file: generate for its vehicle ([robot], [limits]) and "
        "tracking gains, and fly it in --check's closed loop (default: the default robot, "
        "the built-in experiments)",
    )
    p.add_argument(
        "--target",
        choices=list(TARGETS),
        default="allocator",
        help="; ".join(f"{t.name}: {t.help}" for t in TARGETS.values())
        + " (the MPC: --horizon, --tracking-weight)",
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
