"""Verifying a generated folder against its model (``casadi-am codegen --check``).

:func:`check` compares the compiled step with the symbolic Function on random inputs, on
the inputs of a flight's extremes (:mod:`casadi_am.codegen.inputs`: there every command
must also be within its velocity limit, whatever the status) and on
the allocator inputs recorded from a closed-loop run of each paper experiment, runs the C
benchmark (median and p99 time, heap allocations inside the loop), the sanitizer build
(AddressSanitizer and UndefinedBehaviorSanitizer) and valgrind's memcheck where installed,
and times the Python path of the same work.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..exceptions import CodegenError
from ..fastfn import FastFunction
from ..io import atomic_write
from ..native.build import build, run_tool
from ..native.generate import CLOSED_LOOP_INPUTS, record_check
from ..native.options import GeneratedCode
from ..native.steps import STATUS_FALLBACK
from ..native.targets import TARGETS
from ..sim.scenario import BUILT_IN
from .closed_loop import python_step_time, recorded_inputs
from .inputs import LIMIT_TOLERANCE, flight_inputs, limit_violation, random_inputs


def _write_inputs(path: Path, inputs: list[list[np.ndarray]]) -> None:
    flat = np.concatenate(
        [
            np.concatenate([np.asarray(a, dtype=float).ravel(order="F") for a in args])
            for args in inputs
        ]
    )

    def write(tmp: Path) -> None:
        flat.tofile(tmp)

    atomic_write(path, write)


Runner = Callable[[GeneratedCode, Path, Path], None]
"""Runs a build of ``cam_check`` from an input file to an output file."""


def _host_check(gen: GeneratedCode, src: Path, dst: Path) -> None:
    run_tool(["./cam_check", str(src), str(dst)], gen.folder, "cam_check")


def run_compiled(
    gen: GeneratedCode, inputs: list[list[np.ndarray]], runner: Runner = _host_check
) -> list[list[np.ndarray]]:
    """Outputs of the compiled step (through ``cam_check``, any precision; the host build
    unless ``runner`` runs another) for ``inputs``, called in order with one workspace (the
    solver's warm start carries over)."""
    fn = gen.function
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.bin", Path(tmp) / "out.bin"
        _write_inputs(src, inputs)
        runner(gen, src, dst)
        data = np.fromfile(dst, dtype=float)
    sizes = [fn.nnz_out(i) for i in range(fn.n_out())]
    data = data.reshape(len(inputs), sum(sizes))
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    return [[row[bounds[i] : bounds[i + 1]] for i in range(len(sizes))] for row in data]


class Comparison(NamedTuple):
    """The C step against its model over a set of inputs.

    Attributes:
        worst: the largest absolute difference of all outputs over every input.
        worst_solved: the same over the inputs where both solved (neither reported the
            fallback): a fallback is the documented ``clip(-H^-1 g, lb, ub)``, not the QP's
            answer, and two correct solves of extreme data fall back on different inputs
            near their acceptance limit, so where one fell back there is no answer to
            compare; each side's fallbacks are counted instead.
        c_fallbacks: inputs where the C step used the fallback.
        model_fallbacks: inputs where the model used it and the C step solved.
    """

    worst: float
    worst_solved: float
    c_fallbacks: int
    model_fallbacks: int


def compare(
    gen: GeneratedCode, inputs: list[list[np.ndarray]], runner: Runner = _host_check
) -> Comparison:
    """The compiled step (run by ``cam_check``, through ``runner``) against the symbolic
    Function evaluated by CasADi in Python, over ``inputs`` (:class:`Comparison`)."""
    return compare_outputs(gen, inputs, run_compiled(gen, inputs, runner))


def compare_outputs(
    gen: GeneratedCode,
    inputs: list[list[np.ndarray]],
    compiled: list[list[np.ndarray]],
    scaled: bool = False,
) -> Comparison:
    """:func:`compare` on the outputs ``compiled`` the C step gave for ``inputs``.

    With ``scaled``, each set's difference is divided by ``max(1, max |input|)``: the
    rounding of a backward-stable solve grows with its data (a command of 1e6 m/s puts 1e6
    into the QP's gradient, and two correct double solves then differ by about 1e-8 m/s),
    so on huge inputs the difference is judged relative to their size."""
    model = FastFunction(gen.function)
    status = gen.function.name_out().index("status")
    worst = worst_solved = 0.0
    fallbacks = model_fallbacks = 0
    for args, out in zip(inputs, compiled, strict=True):
        expected = model(*args)
        diff = max(
            float(np.max(np.abs(np.ravel(x, order="F") - y)))
            for x, y in zip(expected, out, strict=True)
        )
        if scaled:
            diff /= max(1.0, max(float(np.max(np.abs(a))) for a in args if np.size(a)))
        worst = max(worst, diff)
        if out[status][0] == STATUS_FALLBACK:
            fallbacks += 1
        elif float(np.ravel(expected[status])[0]) == STATUS_FALLBACK:
            model_fallbacks += 1
        else:
            worst_solved = max(worst_solved, diff)
    return Comparison(worst, worst_solved, fallbacks, model_fallbacks)


def max_difference(gen: GeneratedCode, inputs: list[list[np.ndarray]]) -> float:
    """Largest absolute difference over ``inputs`` of all outputs (see :func:`compare`)."""
    return compare(gen, inputs)[0]


@dataclass
class CheckReport:
    """What :func:`check` measured (JSON-ready).

    The C step times are those of the closed-loop workload (the recorded inputs of the
    experiments replayed in order, as the controller meets them); ``*_random`` those of the
    random stress workload (independent saturating commands). The Python times are the same
    work through the library, on the same inputs.
    """

    max_abs_diff: float
    random_inputs: int
    max_abs_diff_closed_loop: dict[str, float]
    flight_inputs: int
    """Input sets of :func:`~casadi_am.codegen.inputs.flight_inputs` compared."""
    max_abs_diff_flight: float
    """Largest difference to the model on them where both solved, relative to each set's
    largest input where that exceeds 1 (:func:`compare_outputs` with ``scaled``)."""
    limit_excess: float
    """The largest ``|sdot| - v_max`` over every random and flight input [m/s], whatever
    the status (:func:`~casadi_am.codegen.inputs.limit_violation`): at most
    :data:`~casadi_am.codegen.inputs.LIMIT_TOLERANCE` to pass."""
    c_step_us_median: float
    c_step_us_p99: float
    c_step_us_median_random: float
    c_step_us_p99_random: float
    mallocs_in_loop: int
    python_step_us_median: float
    python_step_us_median_random: float
    fallbacks: dict[str, int]
    """C steps that used the fallback (status 2): ``compared``, among the random and recorded
    inputs (in double the model takes the same branch there, which the difference checks);
    ``flight``, among the flight inputs; ``flight_model``, the flight inputs where the model
    used it and the C step solved (not compared: :class:`Comparison`); ``bench_*``, in the
    two benchmark workloads."""
    sanitizers: str
    valgrind: str
    tolerance: float
    passed: bool
    extras: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def check_tolerance(gen: GeneratedCode) -> float:
    """The bound on ``max |C - model|``: 1e-9 in double precision; 1e-3 in float (about 7
    digits on O(1) m references); 1e-6 for OSQP, whose C step runs ADMM without polishing
    (OSQP's polish allocates on every call) and so agrees with the polished model only to
    its convergence tolerance."""
    if gen.options.use_float:
        return 1e-3
    return 1e-6 if gen.options.solver == "osqp" else 1e-9


BENCH_REPEATS = 5
"""Harness runs per workload in :func:`check`; the run with the lowest median is reported
(with every run's median), as ``bench-step`` keeps the minimum: this machine is shared and
noisy, and the fastest run is the one least disturbed."""


def _bench(
    gen: GeneratedCode, program: str, iterations: int, recorded: bool, repeats: int = 1
) -> dict[str, Any]:
    cmd = [f"./{program}", str(iterations)] + ([CLOSED_LOOP_INPUTS] if recorded else [])
    runs = []
    for _ in range(repeats):
        # Exit code 3: the harness saw heap allocations in the loop: a finding to report.
        text = run_tool(cmd, gen.folder, f"benchmark {program}", ok_codes=(0, 3))
        lines = [ln for ln in text.splitlines() if ln.startswith("{")]
        if not lines:
            raise CodegenError(f"{program} printed no result: {text[-500:]!r}")
        runs.append(dict(json.loads(lines[-1])))
    best = min(runs, key=lambda r: float(r["median_us"]))
    best["mallocs_in_loop"] = max(int(r["mallocs_in_loop"]) for r in runs)
    best["medians_us"] = [float(r["median_us"]) for r in runs]
    return best


def _memory_checks(gen: GeneratedCode, sanitizers: bool, valgrind: bool) -> tuple[str, str]:
    """The sanitizer build (AddressSanitizer and UBSan) on both benchmark workloads and on
    the calling contract (``cam_contract.c``: NULL pointers, init twice, free twice), and
    valgrind's memcheck on the example and the recorded workload: ``(sanitizers, valgrind)``,
    each ``"clean"``, ``"skipped"`` or ``"not installed"`` (a finding raises
    :class:`~casadi_am.exceptions.CodegenError` from the run)."""
    san = "skipped"
    if sanitizers:
        build(gen, ("sanitize",))
        _bench(gen, "cam_bench_asan", 2000, recorded=True)
        _bench(gen, "cam_bench_asan", 2000, recorded=False)
        run_tool(["./cam_contract_asan"], gen.folder, "the calling contract (cam_contract.c)")
        san = "clean"
    vg = "not installed"
    if valgrind and shutil.which("valgrind"):
        for cmd in (["./example"], ["./cam_bench", "300", CLOSED_LOOP_INPUTS]):
            run_tool(
                ["valgrind", "--error-exitcode=9", "--leak-check=full", "-q", *cmd],
                gen.folder,
                "valgrind memcheck",
                ok_codes=(0, 3),
            )
        vg = "clean"
    return san, vg


def check(
    gen: GeneratedCode,
    n_random: int = 1000,
    scenarios: tuple[str, ...] | None = None,
    bench_iterations: int | None = None,
    sanitizers: bool = True,
    valgrind: bool = True,
) -> CheckReport:
    """Build and verify ``gen`` (see the module docstring).

    The tolerance on the largest difference is :func:`check_tolerance`. The recorded
    inputs (of every built-in experiment unless ``scenarios`` names some) are written to
    ``closed_loop_inputs.bin`` in the folder. ``bench_iterations``: steps per harness run,
    by default the target's (:data:`~casadi_am.native.targets.TARGETS`).
    """

    if bench_iterations is None:
        bench_iterations = TARGETS[gen.options.target].bench_iterations

    build(gen)
    inputs = random_inputs(gen, n_random)
    flight = flight_inputs(gen, max(1, n_random // 2))
    outs = {"random": run_compiled(gen, inputs), "flight": run_compiled(gen, flight)}
    recorded = {sc: recorded_inputs(gen, sc) for sc in (scenarios or BUILT_IN)}
    results = {
        "random": compare_outputs(gen, inputs, outs["random"]),
        "flight": compare_outputs(gen, flight, outs["flight"], scaled=True),
    } | {sc: compare(gen, rec) for sc, rec in recorded.items()}
    # In float, qrqp can fail on the rounded data where the double model does not; the step
    # then reports it (status 2) and the bound applies where it reports success.
    pick = 1 if gen.options.use_float else 0
    diff = results["random"][pick]
    closed = {sc: results[sc][pick] for sc in recorded}
    excess = limit_violation(gen, outs["random"] + outs["flight"])
    every = [args for rec in recorded.values() for args in rec]
    _write_inputs(gen.folder / CLOSED_LOOP_INPUTS, every)
    loop = _bench(gen, "cam_bench", bench_iterations, recorded=True, repeats=BENCH_REPEATS)
    stress = _bench(gen, "cam_bench", bench_iterations, recorded=False, repeats=BENCH_REPEATS)
    san, vg = _memory_checks(gen, sanitizers, valgrind)
    tol = check_tolerance(gen)
    # On the flight extremes the C step may fall back where the double model solves (OSQP
    # at 1e-10 absolute on 1e6-sized data): compared where it solved, its fallbacks counted
    # and every command, whatever the status, held to the limits.
    flight_diff = results["flight"].worst_solved
    worst = max([diff, flight_diff, *closed.values()])
    mallocs = max(int(loop["mallocs_in_loop"]), int(stress["mallocs_in_loop"]))
    report = CheckReport(
        max_abs_diff=diff,
        random_inputs=n_random,
        max_abs_diff_closed_loop=closed,
        flight_inputs=len(flight),
        max_abs_diff_flight=flight_diff,
        limit_excess=excess,
        c_step_us_median=float(loop["median_us"]),
        c_step_us_p99=float(loop["p99_us"]),
        c_step_us_median_random=float(stress["median_us"]),
        c_step_us_p99_random=float(stress["p99_us"]),
        mallocs_in_loop=mallocs,
        python_step_us_median=python_step_time(gen, every[:: max(1, len(every) // 600)]),
        python_step_us_median_random=python_step_time(gen, inputs[:300]),
        fallbacks={
            "compared": sum(r.c_fallbacks for k, r in results.items() if k != "flight"),
            "flight": results["flight"].c_fallbacks,
            "flight_model": results["flight"].model_fallbacks,
            "bench_closed_loop": int(loop["status_counts"][2]),
            "bench_random": int(stress["status_counts"][2]),
        },
        sanitizers=san,
        valgrind=vg,
        tolerance=tol,
        passed=worst <= tol and mallocs == 0 and excess <= LIMIT_TOLERANCE,
        extras={
            "c_step_us_medians_closed_loop": loop["medians_us"],
            "c_step_us_medians_random": stress["medians_us"],
            "bench_iterations": bench_iterations,
        },
    )
    record_check(gen, "check", report.passed)
    return report


__all__ = [
    "CLOSED_LOOP_INPUTS",
    "CheckReport",
    "Comparison",
    "check",
    "check_tolerance",
    "compare",
    "compare_outputs",
    "max_difference",
    "python_step_time",
    "random_inputs",
    "recorded_inputs",
    "run_compiled",
]
