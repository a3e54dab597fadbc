"""Compiling a generated folder, loading it back, and verifying it against the model.

:func:`check` compares the compiled step with the symbolic Function on random inputs and on
the allocator inputs recorded from a closed-loop run of each paper experiment, runs the C
benchmark (median and p99 time, heap allocations inside the loop), the sanitizer build
(AddressSanitizer and UndefinedBehaviorSanitizer) and valgrind's memcheck where installed,
and times the Python path of the same work.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from ..fastfn import FastFunction
from .generate import CodegenError, GeneratedCode, nominal_inputs


def _run(
    cmd: list[str], cwd: Any, what: str, timeout: float = 600, ok_codes: tuple[int, ...] = (0,)
) -> str:
    try:
        proc = subprocess.run(
            cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False
        )
    except (OSError, subprocess.TimeoutExpired) as err:
        raise CodegenError(f"{what}: could not run {' '.join(cmd)}: {err}") from err
    if proc.returncode not in ok_codes:
        raise CodegenError(
            f"{what} failed (exit {proc.returncode}): {' '.join(cmd)}\n{proc.stdout[-2000:]}"
            f"\n{proc.stderr[-2000:]}"
        )
    return proc.stdout


def build(gen: GeneratedCode, targets: tuple[str, ...] = ("all",)) -> None:
    """Run ``make`` in the folder (strict flags: ``-std=c99 -Wall -Wextra -Werror -pedantic``).

    Raises:
        CodegenError: no C compiler or ``make``, or the build failed (with its output).
    """
    if shutil.which("make") is None or shutil.which("gcc") is None:
        raise CodegenError("building generated code needs gcc and make on the PATH")
    _run(["make", "-s", *targets], gen.folder, "make")


def load(gen: GeneratedCode) -> ca.Function:
    """The compiled step loaded back as a CasADi Function (``casadi.external``); double
    precision only (CasADi's external calls assume ``casadi_real`` is double)."""
    if gen.options.use_float:
        raise CodegenError("a float build cannot be loaded into CasADi; use run_compiled()")
    if not gen.library.exists():
        build(gen)
    return ca.external(gen.options.name, str(gen.library))


def run_compiled(gen: GeneratedCode, inputs: list[list[np.ndarray]]) -> list[list[np.ndarray]]:
    """Outputs of the compiled step (through ``cam_check``, any precision) for ``inputs``."""
    fn = gen.function
    flat = np.concatenate(
        [
            np.concatenate([np.asarray(a, dtype=float).ravel(order="F") for a in args])
            for args in inputs
        ]
    )
    try:
        proc = subprocess.run(
            ["./cam_check"],
            cwd=gen.folder,
            input=flat.tobytes(),
            capture_output=True,
            timeout=600,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as err:
        raise CodegenError(f"could not run cam_check: {err}") from err
    if proc.returncode != 0:
        raise CodegenError(f"cam_check failed (exit {proc.returncode}): {proc.stderr[-500:]!r}")
    sizes = [fn.nnz_out(i) for i in range(fn.n_out())]
    data = np.frombuffer(proc.stdout, dtype=float).reshape(len(inputs), sum(sizes))
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    return [[row[bounds[i] : bounds[i + 1]] for i in range(len(sizes))] for row in data]


def random_inputs(gen: GeneratedCode, n: int, seed: int = 0) -> list[list[np.ndarray]]:
    """``n`` random input sets: attitudes within 0.4 rad of level, joints anywhere in the arm
    box, commands up to 3 m/s (saturating), states inside and just outside the limits."""
    from ..allocation.limits import Limits
    from ..sim.runner import default_robot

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


def max_difference(gen: GeneratedCode, inputs: list[list[np.ndarray]]) -> float:
    """Largest absolute difference over ``inputs`` of all outputs of the compiled step
    (run by ``cam_check``) and the symbolic Function evaluated by CasADi in Python."""
    model = FastFunction(gen.function)
    worst = 0.0
    for args, compiled in zip(inputs, run_compiled(gen, inputs), strict=True):
        for x, y in zip(model(*args), compiled, strict=True):
            worst = max(worst, float(np.max(np.abs(np.ravel(x, order="F") - y))))
    return worst


def recorded_inputs(gen: GeneratedCode, scenario: str, seed: int = 0) -> list[list[np.ndarray]]:
    """The step's inputs at every period of a closed-loop run of ``scenario`` (preset method,
    allocator on the same QP solver through CasADi's plugin)."""
    from ..allocation.allocator import ReferenceAllocator
    from ..controllers.preset import PresetController
    from ..sim.runner import default_robot
    from ..sim.scenario import load_scenario
    from ..sim.simulator import Simulator

    sc = load_scenario(scenario)
    robot = default_robot()
    records: list[list[np.ndarray]] = []
    target = gen.options.target

    class Recorder(ReferenceAllocator):
        def step(self, R_B, omega, q, pdot_Ed):  # type: ignore[no-untyped-def]
            if target == "allocator":
                records.append(
                    [
                        np.asarray(R_B),
                        np.asarray(omega),
                        np.asarray(q),
                        np.asarray(pdot_Ed),
                        self.s_d.copy(),
                        self.sdot_prev.copy(),
                    ]
                )
            return super().step(R_B, omega, q, pdot_Ed)

    al = Recorder(
        robot,
        dt=gen.options.dt,
        backend=f"casadi-{gen.options.solver}",
        rotation_compensation=gen.options.rotation_compensation,
    )
    ctrl = PresetController(al, sc.gains)
    if target == "controller":
        orig = ctrl.step

        def step(meas):  # type: ignore[no-untyped-def]
            tr = ctrl.law.trajectory
            assert tr is not None and ctrl.task is not None
            records.append(
                [
                    np.array([meas.t]),
                    meas.p_E,
                    ctrl.task.target,
                    ctrl.task.target_velocity,
                    meas.R_B,
                    meas.omega,
                    meas.q,
                    ctrl.law.z_int.copy(),
                    al.s_d.copy(),
                    al.sdot_prev.copy(),
                    tr.e0,
                    tr.b,
                    np.asarray(tr.c, dtype=float),
                    np.array([tr.envelope.decay]),
                ]
            )
            return orig(meas)

        ctrl.step = step  # type: ignore[method-assign]
    Simulator(robot).run(ctrl, sc.task(), sc.start, sc.duration, seed=seed)
    return records


@dataclass
class CheckReport:
    """What :func:`check` measured (JSON-ready)."""

    max_abs_diff: float
    random_inputs: int
    max_abs_diff_closed_loop: dict[str, float]
    c_step_us_median: float
    c_step_us_p99: float
    mallocs_in_loop: int
    python_step_us_median: float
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
    from ..allocation.allocator import ReferenceAllocator
    from ..sim.runner import default_robot
    from ..tracking.law import preset_law_function

    al = ReferenceAllocator(
        default_robot(),
        dt=gen.options.dt,
        backend=f"casadi-{gen.options.solver}",
        rotation_compensation=gen.options.rotation_compensation,
    )
    law = FastFunction(preset_law_function())
    names = gen.function.name_in()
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
                np.full(3, 0.2),
                np.full(3, 1.2),
                gen.options.dt,
            )[0]
        else:
            pdot = v["pdot_Ed"]
        al.s_d, al.sdot_prev = v["s"], v["sdot_prev"]
        qp = al.build_qp(v["R_B"], v["omega"], v["q"], pdot)
        sdot, sol, fb = al.solve(qp)
        al.apply(sdot, sol, fb, qp.resolved if qp.resolved is not None else np.zeros(6))
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def check(
    gen: GeneratedCode,
    n_random: int = 1000,
    scenarios: tuple[str, ...] = ("static-point", "aerial-grasping", "peg-in-hole"),
    bench_iterations: int = 20000,
    sanitizers: bool = True,
    valgrind: bool = True,
) -> CheckReport:
    """Build, load and verify ``gen`` (see the module docstring).

    The tolerance on the largest difference is 1e-9 in double precision and 1e-3 in
    float (single precision carries about 7 digits; the references are O(1) m).
    """
    build(gen)
    inputs = random_inputs(gen, n_random)
    diff = max_difference(gen, inputs)
    closed = {sc: max_difference(gen, recorded_inputs(gen, sc)) for sc in scenarios}
    # Exit code 3: the harness saw heap allocations in the loop; that is a finding to report.
    bench = json.loads(
        _run(["./cam_bench", str(bench_iterations)], gen.folder, "benchmark", ok_codes=(0, 3))
    )
    san = "skipped"
    if sanitizers:
        build(gen, ("sanitize",))
        _run(["./cam_bench_asan", "2000"], gen.folder, "sanitizer run", ok_codes=(0, 3))
        san = "clean"
    vg = "not installed"
    if valgrind and shutil.which("valgrind"):
        _run(
            ["valgrind", "--error-exitcode=9", "--leak-check=full", "-q", "./cam_example"],
            gen.folder,
            "valgrind memcheck",
        )
        vg = "clean"
    tol = 1e-3 if gen.options.use_float else 1e-9
    worst = max([diff, *closed.values()])
    return CheckReport(
        max_abs_diff=diff,
        random_inputs=n_random,
        max_abs_diff_closed_loop=closed,
        c_step_us_median=float(bench["median_us"]),
        c_step_us_p99=float(bench["p99_us"]),
        mallocs_in_loop=int(bench["mallocs_in_loop"]),
        python_step_us_median=python_step_time(gen, inputs[:300]),
        sanitizers=san,
        valgrind=vg,
        tolerance=tol,
        passed=worst <= tol and int(bench["mallocs_in_loop"]) == 0,
    )


__all__ = [
    "CheckReport",
    "build",
    "check",
    "load",
    "max_difference",
    "python_step_time",
    "random_inputs",
    "recorded_inputs",
    "run_compiled",
]
