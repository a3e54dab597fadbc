"""The code generator's targets, one table (:data:`TARGETS`): each names its symbolic step
(:mod:`casadi_am.native.steps`), the rules its options must meet, and what the folder's
example and benchmark use. ``casadi-am codegen --target`` offers the table's names; a new
target is a :class:`CodegenTarget` and one :func:`register_target` line (its closed-loop
check, optional, is a line of :data:`casadi_am.codegen.check.CLOSED_LOOP`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from ..allocation.limits import Limits
from ..allocation.update import EffectorCentric
from ..allocation.weights import AllocationWeights
from ..exceptions import ConfigurationError
from ..model.chain import AerialManipulator
from ..tracking.gains import TrackingGains
from .steps import (
    StepFunctions,
    allocator_step_function,
    controller_step_function,
    mpc_step_function,
)


class StepOptions(Protocol):
    """What a target reads of :class:`~casadi_am.native.options.CodegenOptions`."""

    @property
    def name(self) -> str: ...
    @property
    def solver(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def rotation_compensation(self) -> bool: ...
    @property
    def centric(self) -> EffectorCentric: ...
    @property
    def horizon(self) -> int: ...
    @property
    def tracking_weight(self) -> float: ...


StepBuilder = Callable[
    [StepOptions, AerialManipulator, Limits, AllocationWeights, TrackingGains], StepFunctions
]
"""``(options, robot, limits, weights, gains) -> StepFunctions``; the step is named
``options.name``."""


@dataclass(frozen=True)
class CodegenTarget:
    """One target of the code generator.

    Attributes:
        name: the ``--target`` name (the C function is ``<prefix>_<name>``).
        help: one line for ``codegen --help``.
        build: the symbolic step (:data:`StepBuilder`).
        perturbed_input: the input the folder's example changes between its two calls.
        validate: the target's own rules on the options (raise ``ConfigurationError``).
        bench_iterations: steps per run of the C benchmark in ``codegen --check``.
    """

    name: str
    help: str
    build: StepBuilder
    perturbed_input: str = "p_E"
    validate: Callable[[StepOptions], None] | None = None
    bench_iterations: int = 20000

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ConfigurationError(
                f"codegen target {self.name!r}: a target names C functions, so it must be a "
                "C identifier (letters, digits, underscores)"
            )


TARGETS: dict[str, CodegenTarget] = {}
"""The targets by name, in the order ``--help`` lists them."""


def register_target(target: CodegenTarget) -> CodegenTarget:
    """Add ``target`` to :data:`TARGETS` (replacing one of the same name)."""
    TARGETS[target.name] = target
    return target


MPC_SOLVERS = ("daqp", "osqp")
"""The solvers of the generated MPC step (qrqp is refused: see :func:`_mpc_rules`)."""


def _mpc_rules(o: StepOptions) -> None:
    # Every known solver but qrqp is in MPC_SOLVERS: the reason given is qrqp's.
    if o.solver not in MPC_SOLVERS:
        raise ConfigurationError(
            f"--target mpc --solver {o.solver}: CasADi 3.8's qrqp fails on the MPC's "
            "QPs (N = 10, cold as generated: 14 % of the constrained closed-loop periods of "
            "static-point and 70 % of random saturating steps end without a solution, "
            "'Failed to calculate search direction' or the iteration cap; warm started, "
            "82 % of the closed-loop periods; the same with CasADi 3.6.7 and 3.7.2), and "
            "needs 37 ms median where it solves, more than the 10 ms control period; the "
            f"MPC step is generated with --solver {' or '.join(MPC_SOLVERS)}, and with "
            "--solver daqp --solver-source pypi it is as self-contained as qrqp would be "
            "(DAQP compiled from its C sources: nothing to link, builds for --target-cpu)"
        )
    if o.rotation_compensation:
        raise ConfigurationError(
            "the MPC has no rotation-compensation term (its model holds the attitude)"
        )


register_target(
    CodegenTarget(
        "allocator",
        "one allocation period: desired effector velocity in, base and arm references out",
        lambda o, robot, limits, weights, _: allocator_step_function(
            robot, limits, weights, o.dt, o.solver, o.name, o.rotation_compensation, o.centric
        ),
        perturbed_input="pdot_Ed",
    )
)
register_target(
    CodegenTarget(
        "controller",
        "the whole control period: the preset-performance law and the allocation",
        lambda o, robot, limits, weights, gains: controller_step_function(
            robot,
            limits,
            weights,
            gains,
            o.dt,
            o.solver,
            o.name,
            o.rotation_compensation,
            o.centric,
        ),
    )
)
register_target(
    CodegenTarget(
        "mpc",
        "one period of the error-based MPC baseline (its condensed QP and the update)",
        lambda o, robot, limits, weights, _: mpc_step_function(
            robot,
            limits,
            weights,
            o.dt,
            o.horizon,
            o.tracking_weight,
            o.solver,
            o.name,
            o.centric,
        ),
        validate=_mpc_rules,
        bench_iterations=2000,  # its OSQP step takes milliseconds
    )
)


__all__ = [
    "MPC_SOLVERS",
    "TARGETS",
    "CodegenTarget",
    "StepBuilder",
    "StepOptions",
    "register_target",
]
