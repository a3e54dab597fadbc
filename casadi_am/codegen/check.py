"""Verifying a generated folder against its model (``casadi-am codegen --check``).

:func:`check` compares the compiled step with the symbolic Function on random inputs and on
the allocator inputs recorded from a closed-loop run of each paper experiment, runs the C
benchmark (median and p99 time, heap allocations inside the loop), the sanitizer build
(AddressSanitizer and UndefinedBehaviorSanitizer) and valgrind's memcheck where installed,
and times the Python path of the same work.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..allocation.allocator import ReferenceAllocator
from ..allocation.limits import Limits
from ..allocation.mpc_qp import MpcSettings
from ..controllers.base import Measurement, Task
from ..controllers.mpc import MpcController
from ..controllers.preset import PresetController
from ..exceptions import CodegenError
from ..fastfn import FastFunction
from ..io import atomic_write
from ..model.chain import default_robot
from ..native.build import build, run_tool
from ..native.generate import CLOSED_LOOP_INPUTS, nominal_inputs, record_check
from ..native.options import GeneratedCode
from ..native.steps import QP_TOLERANCE, STATUS_FALLBACK
from ..sim.scenario import BUILT_IN, load_scenario
from ..sim.simulator import Simulator
from ..tracking.gains import TrackingGains
from ..tracking.law import preset_law_function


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


def random_inputs(gen: GeneratedCode, n: int, seed: int = 0) -> list[list[np.ndarray]]:
    """``n`` random input sets: attitudes within 0.4 rad of level, joints anywhere in the arm
    box, commands up to 3 m/s (saturating), states inside and just outside the limits."""

    rng = np.random.default_rng(seed)
    robot, limits = default_robot(), Limits()
    names = gen.function.name_in()
    base = nominal_inputs(gen.function, robot, limits)
    sets = []
    for _ in range(n):
        vals = {nm: v.copy() for nm, v in zip(names, base, strict=True)}
        vals["R_B"] = Rotation.from_rotvec(rng.uniform(-0.23, 0.23, 3)).as_matrix()
        vals["omega"] = rng.normal(scale=0.3, size=3)
        arm = rng.uniform(limits.arm_lower, limits.arm_upper)
        vals["q"] = robot.arm.ik(arm)
        s = np.concatenate([rng.uniform(-3, 3, 3) * [1, 1, 0] + [0, 0, -2.4], arm])
        # The measured base near its reference, sometimes outside the anchoring band.
        vals["p_B"] = s[:3] + rng.normal(scale=0.05, size=3)
        if rng.uniform() < 0.2:
            s[3 + int(rng.integers(3))] += 0.01  # outside the arm box: conflict resolution
        vals["s"] = s
        vals["sdot_prev"] = rng.uniform(-1, 1, 6) * 0.4
        if "pdot_Ed" in vals:
            vals["pdot_Ed"] = rng.normal(scale=1.0, size=3)
        if "p_E" in vals:
            vals["t"] = np.array([rng.uniform(0, 8)])
            vals["p_E"] = rng.normal(scale=0.5, size=3) + np.array([0.0, 0.0, -2.0])
            vals["p_O"] = rng.normal(scale=0.5, size=3) + np.array([0.0, 0.0, -2.0])
            vals["z_int"] = rng.normal(scale=0.01, size=3)
            vals["e0"] = rng.normal(scale=0.5, size=3)
            vals["decay"] = np.array([rng.uniform(0.5, 2.0)])
            vals["b"] = vals["decay"][0] * vals["e0"]
            vals["c"] = rng.uniform(0.5, 3.0, 3)
        sets.append([vals[nm] for nm in names])
    return sets


def compare(
    gen: GeneratedCode, inputs: list[list[np.ndarray]], runner: Runner = _host_check
) -> tuple[float, float, int]:
    """The compiled step (run by ``cam_check``, through ``runner``) against the symbolic
    Function evaluated by CasADi in Python, over ``inputs``: ``(worst, worst_where_solved,
    c_fallbacks)``, the largest absolute difference of all outputs over all inputs and over
    the inputs where the C step reported success, and the number where it used the
    fallback."""
    model = FastFunction(gen.function)
    status = gen.function.name_out().index("status")
    worst = worst_solved = 0.0
    fallbacks = 0
    for args, compiled in zip(inputs, run_compiled(gen, inputs, runner), strict=True):
        diff = max(
            float(np.max(np.abs(np.ravel(x, order="F") - y)))
            for x, y in zip(model(*args), compiled, strict=True)
        )
        worst = max(worst, diff)
        if compiled[status][0] == STATUS_FALLBACK:
            fallbacks += 1
        else:
            worst_solved = max(worst_solved, diff)
    return worst, worst_solved, fallbacks


def max_difference(gen: GeneratedCode, inputs: list[list[np.ndarray]]) -> float:
    """Largest absolute difference over ``inputs`` of all outputs (see :func:`compare`)."""
    return compare(gen, inputs)[0]


def recorded_inputs(gen: GeneratedCode, scenario: str, seed: int = 0) -> list[list[np.ndarray]]:
    """The step's inputs at every period of a closed-loop run of ``scenario`` (preset method,
    allocator on the same QP solver through CasADi's plugin)."""

    sc = load_scenario(scenario)
    robot = default_robot()
    records: list[list[np.ndarray]] = []
    target = gen.options.target

    class Recorder(ReferenceAllocator):
        def step(self, R_B, omega, q, pdot_Ed, p_B=None):  # type: ignore[no-untyped-def]
            if target == "allocator":
                records.append(
                    [
                        np.asarray(R_B),
                        np.asarray(omega),
                        np.asarray(q),
                        np.asarray(p_B),
                        np.asarray(pdot_Ed),
                        self.s_d.copy(),
                        self.sdot_prev.copy(),
                    ]
                )
            return super().step(R_B, omega, q, pdot_Ed, p_B)

    al = Recorder(
        robot,
        dt=gen.options.dt,
        backend=f"casadi-{gen.options.solver}",
        rotation_compensation=gen.options.rotation_compensation,
        centric=gen.options.centric,
    )

    class RecordingController(PresetController):
        """Records the controller step's inputs, the states before the step included."""

        def step(self, meas):  # type: ignore[no-untyped-def]
            tr, task = self.law.trajectory, self.task
            if target == "controller" and tr is not None and task is not None:
                records.append(
                    [
                        np.array([meas.t]),
                        meas.p_E,
                        task.target,
                        task.target_velocity,
                        meas.R_B,
                        meas.omega,
                        meas.q,
                        meas.p_B,
                        self.law.z_int.copy(),
                        al.s_d.copy(),
                        al.sdot_prev.copy(),
                        tr.e0,
                        tr.b,
                        np.asarray(tr.c, dtype=float),
                        np.array([tr.envelope.decay]),
                    ]
                )
            return super().step(meas)

    if target == "mpc":

        class RecordingMpc(MpcController):
            """Records the MPC step's inputs, the states before the step included."""

            def step(self, meas):  # type: ignore[no-untyped-def]
                task = self._require_task()
                records.append(
                    [
                        meas.R_B,
                        meas.omega,
                        meas.p_B,
                        meas.p_E,
                        task.target,
                        self.allocator.s_d.copy(),
                        self.allocator.sdot_prev.copy(),
                    ]
                )
                return super().step(meas)

        mpc_al = ReferenceAllocator(robot, dt=gen.options.dt, centric=gen.options.centric)
        ctrl: PresetController | MpcController = RecordingMpc(mpc_al, _mpc_settings(gen))
    else:
        ctrl = RecordingController(al, sc.gains)
    Simulator(robot).run(ctrl, sc.task(), sc.start, sc.duration, seed=seed)
    return records


def _mpc_settings(gen: GeneratedCode) -> Any:
    """The Python MPC's settings for a generated MPC step (its horizon and weight; the
    solver and tolerance of the C step)."""

    return MpcSettings(
        horizon=gen.options.horizon,
        tracking_weight=gen.options.tracking_weight,
        backend=f"casadi-{gen.options.solver}",
        tolerance=QP_TOLERANCE,
    )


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
    c_step_us_median: float
    c_step_us_p99: float
    c_step_us_median_random: float
    c_step_us_p99_random: float
    mallocs_in_loop: int
    python_step_us_median: float
    python_step_us_median_random: float
    fallbacks: dict[str, int]
    """C steps that used the fallback (status 2): ``compared``, among the compared inputs (in
    double the model takes the same branch there, which the difference checks); ``bench_*``,
    in the two benchmark workloads."""
    sanitizers: str
    valgrind: str
    tolerance: float
    passed: bool
    extras: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def python_step_time(gen: GeneratedCode, inputs: list[list[np.ndarray]]) -> float:
    """Median time [us] of the same work through the Python library (allocator step with
    CasADi's plugin for the same solver; for the controller, the tracking law as well)."""

    al = ReferenceAllocator(
        default_robot(),
        dt=gen.options.dt,
        backend=f"casadi-{gen.options.solver}",
        rotation_compensation=gen.options.rotation_compensation,
        centric=gen.options.centric,
    )
    law = FastFunction(preset_law_function())
    gains = TrackingGains()  # the gains the generated controller is built with by default
    names = gen.function.name_in()
    if gen.options.target == "mpc":
        return _python_mpc_step_time(gen, inputs)
    times = []
    for args in inputs:
        v = dict(zip(names, args, strict=True))
        t0 = time.perf_counter()
        if gen.options.target == "controller":
            pdot = law(
                v["t"],
                v["p_E"],
                v["p_O"],
                v["pdot_O"],
                v["z_int"],
                v["e0"],
                v["b"],
                v["c"],
                v["decay"],
                gains.Lambda,
                gains.K,
                gen.options.dt,
            )[0]
        else:
            pdot = v["pdot_Ed"]
        al.s_d, al.sdot_prev = v["s"], v["sdot_prev"]
        qp = al.build_qp(v["R_B"], v["omega"], v["q"], pdot)
        sdot, sol, fb = al.solve(qp)
        resolved = qp.resolved if qp.resolved is not None else np.zeros(6)
        al.apply(sdot, sol, fb, resolved, v["R_B"], v["omega"], v["p_B"])
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def _python_mpc_step_time(gen: GeneratedCode, inputs: list[list[np.ndarray]]) -> float:
    """The MPC's step through the Python library (:meth:`MpcController.step`: its QP data, the
    unconstrained check, the solve with CasADi's plugin for the same solver, the reference
    update), median [us]."""

    robot = default_robot()
    mpc = MpcController(
        ReferenceAllocator(robot, dt=gen.options.dt, centric=gen.options.centric),
        _mpc_settings(gen),
    )
    al = mpc.allocator
    q = robot.arm.ik(0.5 * (al.limits.arm_lower + al.limits.arm_upper))
    times = []
    for args in inputs:
        v = dict(zip(gen.function.name_in(), args, strict=True))
        mpc.task = Task(v["p_O"], 5.0, np.full(3, 1.0), np.full(3, 0.02))
        t0 = time.perf_counter()
        al.s_d, al.sdot_prev = v["s"], v["sdot_prev"]
        mpc.step(Measurement(0.0, v["p_E"], v["p_B"], v["R_B"], v["omega"], q))
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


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
    by default 20 000 (2 000 for the MPC, whose OSQP step takes milliseconds).
    """

    if bench_iterations is None:
        bench_iterations = 2000 if gen.options.target == "mpc" else 20000

    build(gen)
    inputs = random_inputs(gen, n_random)
    recorded = {sc: recorded_inputs(gen, sc) for sc in (scenarios or BUILT_IN)}
    results = {"random": compare(gen, inputs)} | {
        sc: compare(gen, rec) for sc, rec in recorded.items()
    }
    # In float, qrqp can fail on the rounded data where the double model does not; the step
    # then reports it (status 2) and the bound applies where it reports success.
    pick = 1 if gen.options.use_float else 0
    diff = results["random"][pick]
    closed = {sc: results[sc][pick] for sc in recorded}
    every = [args for rec in recorded.values() for args in rec]
    _write_inputs(gen.folder / CLOSED_LOOP_INPUTS, every)
    loop = _bench(gen, "cam_bench", bench_iterations, recorded=True, repeats=BENCH_REPEATS)
    stress = _bench(gen, "cam_bench", bench_iterations, recorded=False, repeats=BENCH_REPEATS)
    san = "skipped"
    if sanitizers:
        build(gen, ("sanitize",))
        _bench(gen, "cam_bench_asan", 2000, recorded=True)
        _bench(gen, "cam_bench_asan", 2000, recorded=False)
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
    tol = check_tolerance(gen)
    worst = max([diff, *closed.values()])
    mallocs = max(int(loop["mallocs_in_loop"]), int(stress["mallocs_in_loop"]))
    report = CheckReport(
        max_abs_diff=diff,
        random_inputs=n_random,
        max_abs_diff_closed_loop=closed,
        c_step_us_median=float(loop["median_us"]),
        c_step_us_p99=float(loop["p99_us"]),
        c_step_us_median_random=float(stress["median_us"]),
        c_step_us_p99_random=float(stress["p99_us"]),
        mallocs_in_loop=mallocs,
        python_step_us_median=python_step_time(gen, every[:: max(1, len(every) // 600)]),
        python_step_us_median_random=python_step_time(gen, inputs[:300]),
        fallbacks={
            "compared": sum(r[2] for r in results.values()),
            "bench_closed_loop": int(loop["status_counts"][2]),
            "bench_random": int(stress["status_counts"][2]),
        },
        sanitizers=san,
        valgrind=vg,
        tolerance=tol,
        passed=worst <= tol and mallocs == 0,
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
    "check",
    "check_tolerance",
    "compare",
    "max_difference",
    "python_step_time",
    "random_inputs",
    "recorded_inputs",
    "run_compiled",
]
