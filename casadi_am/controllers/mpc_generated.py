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
is not reported: the allocation's plan and its effector-centric correction (``arm_plan`` and
``arm_unclipped`` are the reference sent, so the ``Delta`` decomposition has no correction
or clamp share), the clamp and box-resolution flags (``False``), and the per-period solve
time (NaN).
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
from ..native.build import build, load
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
        self._step = _load_step(allocator, settings, solver)
        self._out = self._step.output_names
        self._i_sdot, self._i_status = self._out.index("sdot"), self._out.index("status")
        self.task: Task | None = None

    def c_step(
        self,
        R_B: np.ndarray,
        omega: np.ndarray,
        p_B: np.ndarray,
        p_E: np.ndarray,
        p_O: np.ndarray,
        s: np.ndarray,
        sdot_prev: np.ndarray,
    ) -> tuple[np.ndarray, int]:
        """The generated step on raw inputs (the compiled loop's call): ``(sdot, status)``.
        The allocator's state is not touched (the caller carries ``s`` and ``sdot_prev``)."""
        out = self._step(R_B, omega, p_B, p_E, p_O, s, sdot_prev)
        return out[self._i_sdot], int(out[self._i_status][0])

    def fingerprint(self) -> tuple[object, ...]:
        return (self.name, "c", repr(self.settings), self.allocator.fingerprint())

    def reset(self, task: Task, meas: Measurement) -> None:
        meas = meas.validated(self.allocator.joint_range)
        self.task = task
        self.allocator.reset(meas.p_B, self.allocator.robot.arm.fk(meas.q))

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
        arm = out["p_E_D_d"]
        # What the C step does not output: no solve time, no plan or clamp (module docstring).
        sol = Solution(sdot, status != 2, f"generated step, status {status}", solve_time=np.nan)
        st = AllocationStep(
            out["p_B_d"], arm, out["q_d"], sdot, sol, status == 2, False, np.zeros(6), arm, arm
        )
        J = al.robot.jacobian(meas.R_B)
        return command_from_step(st, prev[:3], al.dt, J @ sdot, {})


def _load_step(allocator: ReferenceAllocator, settings: MpcSettings, solver: str):  # type: ignore[no-untyped-def]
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
    return load(GeneratedCode(folder, options, steps, stamp))


__all__ = ["GENERATED_PREFIX", "GeneratedMpcController", "generated_solver"]
