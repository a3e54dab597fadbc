"""The MPC baseline run through its generated C step (``casadi-am codegen --target mpc``).

:class:`GeneratedMpcController` is the MPC with ``backend = "c-daqp"`` (or ``"c-osqp"``):
instead of building its QP in Python and handing it to a backend, each period is one call of
the generated ``cam_mpc_step`` (the QP data from the same symbolic model, the unconstrained
check, the solver adapter hot started from the previous call, the solution check and
fallback, the reference update), loaded through ``ctypes``. The folder is generated from the
allocator's model, limits, weights, period and effector-centric update and the MPC's horizon
and weight, built once and kept in the compile cache (:func:`casadi_am.compiled.cache_dir`,
keyed by the generated sources' model hash).

It gives the Python MPC's commands to the solver's tolerance, tested along a closed loop
against the Python MPC on the same solver: to 1e-8 with DAQP, to 1e-6 with OSQP (the C step
runs ADMM without polishing: OSQP 1.x's polish allocates). What the C step does not output
is not reported on the Python loop: the allocation's plan and its effector-centric correction
(``arm_plan`` and ``arm_unclipped`` are NaN, so the run has no ``Delta`` decomposition: with
the reference in their place its sources would not add up to ``Delta``), the clamp and
box-resolution flags (``False``), and the per-period solve time (NaN). On the compiled loop
(:mod:`casadi_am.sim.mpc_periods`) the reference update after the step is the loop's own,
so those runs have the plan, the clamps and the decomposition.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from ..allocation.allocator import AllocationStep, ReferenceAllocator
from ..allocation.mpc_qp import MpcSettings
from ..backends.base import Solution
from ..compiled import cache_entry
from ..exceptions import ConfigurationError
from ..native.build import CompiledStep, build, load
from ..native.generate import generate, generator_hash, model_hash, step_function
from ..native.options import MPC_SOLVERS, CodegenOptions, GeneratedCode
from ..tracking.gains import TrackingGains
from .allocated import command_from_step
from .base import ControlCommand, Controller, Measurement, Task

GENERATED_PREFIX = "c-"
"""An MPC backend named ``c-<solver>`` runs the generated step with that solver."""


def generated_solver(backend: str) -> str | None:
    """The solver of a ``c-<solver>`` backend name, else ``None``."""
    return backend[len(GENERATED_PREFIX) :] if backend.startswith(GENERATED_PREFIX) else None


def compiled_backend(backend: str) -> str:
    """The MPC backend the compiled path runs for ``backend``: the generated step where its
    answers are the Python MPC's to the solver's tolerance (``daqp`` -> ``c-daqp``, 5 to 6
    times faster in the compiled loop); any other backend as it is (``c-osqp`` runs ADMM
    without polishing, so it is not the same MPC to 1e-8)."""
    return GENERATED_PREFIX + backend if backend == "daqp" else backend


class GeneratedMpcController(Controller):
    """The MPC through its generated C step.

    Args:
        allocator: supplies the model, limits, weights, period, the effector-centric update
            and the reference state (updated every period, as the Python MPC does).
        settings: horizon, tracking weight; ``backend`` is ``c-daqp`` or ``c-osqp``.

    Raises:
        ConfigurationError: another backend, or rotation compensation on (the MPC's model
            holds the attitude).
        CodegenError: no C compiler, or the build failed.
    """

    name = "mpc"
    compiled_form = "mpc-c"

    def __init__(self, allocator: ReferenceAllocator, settings: MpcSettings) -> None:
        solver = generated_solver(settings.backend)
        if solver not in MPC_SOLVERS:
            raise ConfigurationError(
                f"MPC backend {settings.backend!r}: the generated MPC step takes "
                f"{' or '.join(GENERATED_PREFIX + s for s in MPC_SOLVERS)} (qrqp is not generated "
                "for the MPC: see codegen.CodegenOptions)"
            )
        self.allocator = allocator
        self.settings = settings
        self._step = _step_of(allocator, settings, solver)
        self._out = self._step.output_names
        self.task: Task | None = None

    @property
    def compiled_step(self) -> CompiledStep:
        """The loaded step (its own workspace and warm start), for the compiled loop, which
        calls it from C with the allocator's state carried by the loop."""
        return self._step

    def fingerprint(self) -> tuple[object, ...]:
        return (self.name, "c", repr(self.settings), self.allocator.fingerprint())

    def reset(self, task: Task, meas: Measurement) -> None:
        meas = meas.validated(self.allocator.joint_range)
        self.task = task
        self.allocator.reset(meas.p_B, self.allocator.robot.arm.fk(meas.q))
        self._step.reset()  # the solver's warm start too: a run starts as the first did

    def step(self, meas: Measurement) -> ControlCommand:
        meas = meas.validated(self.allocator.joint_range)
        task = self._require_task()
        al = self.allocator
        prev = al.sdot_prev.copy()
        out = dict(
            zip(
                self._out,
                self._step(
                    meas.R_B,
                    meas.omega,
                    meas.p_B,
                    meas.p_E,
                    task.target_at(meas.t),
                    al.s_d,
                    al.sdot_prev,
                ),
                strict=True,
            )
        )
        status = int(out["status"][0])
        if status == 1:  # not expected: the measurement was validated
            raise ConfigurationError("the generated MPC step reported a non-finite input")
        sdot = out["sdot"]
        al.s_d, al.sdot_prev = out["s_next"], sdot
        al.steps += 1
        al.fallbacks += int(status == 2)
        # What the C step does not output: no solve time, no plan, correction or clamp
        # (module docstring): NaN, so that no Delta decomposition is made from guesses.
        sol = Solution(sdot, status != 2, f"generated step, status {status}", solve_time=np.nan)
        unknown = np.full(3, np.nan)
        st = AllocationStep(
            out["p_B_d"],
            out["p_E_D_d"],
            out["q_d"],
            sdot,
            sol,
            status == 2,
            False,
            np.zeros(6),
            unknown,
            unknown,
        )
        J = al.robot.jacobian(meas.R_B)
        return command_from_step(st, prev[:3], al.dt, J @ sdot, {})


def _step_of(allocator: ReferenceAllocator, settings: MpcSettings, solver: str) -> CompiledStep:
    """A fresh instance of the step (its own workspace and warm start) of :func:`_built_step`,
    looked up once per robot and configuration in this process (building the symbolic step
    to find its cache entry is a third of an N = 10 run)."""
    key = ("mpc_step", solver, settings.horizon, settings.tracking_weight)
    gen = allocator.robot.memo(
        (*key, *allocator.fingerprint()[1:]), lambda: _built_step(allocator, settings, solver)
    )
    return load(gen)


def _built_step(allocator: ReferenceAllocator, settings: MpcSettings, solver: str) -> GeneratedCode:
    """The compiled MPC step for this model, from the compile cache, generated and built
    there the first time (:func:`~casadi_am.compiled.cache_entry`: in a private folder
    renamed into place, checked before use)."""
    options = CodegenOptions(
        "mpc",
        solver,
        dt=allocator.dt,
        centric=allocator.centric,
        horizon=settings.horizon,
        tracking_weight=settings.tracking_weight,
    )
    robot, limits, weights, gains = (
        allocator.robot,
        allocator.limits,
        allocator.weights,
        TrackingGains(),
    )
    steps = step_function(options, robot, limits, weights, gains)
    model = model_hash(steps.model, options, robot, limits, weights, gains)
    digest = hashlib.sha256((model + generator_hash()).encode()).hexdigest()
    library = f"lib{options.name}.so"

    def make(tmp: Path) -> None:
        gen = generate(tmp, options, robot=robot, limits=limits, weights=weights, force=True)
        build(gen, (library,))

    folder = cache_entry(f"mpc_{solver}_{digest[:16]}", make, (library, "stamp.json"))
    stamp = json.loads((folder / "stamp.json").read_text(encoding="utf-8"))
    return GeneratedCode(folder, options, steps, stamp)


__all__ = [
    "GENERATED_PREFIX",
    "GeneratedMpcController",
    "compiled_backend",
    "generated_solver",
]
