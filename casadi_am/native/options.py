"""What a generated folder is asked for (:class:`CodegenOptions`) and what it is
(:class:`GeneratedCode`): targets, solvers, names, units."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca

from ..allocation.limits import Limits
from ..allocation.mpc_qp import MpcSettings
from ..allocation.update import EffectorCentric
from ..exceptions import ConfigurationError
from ..model.chain import AerialManipulator, default_robot
from ..model.platform import CONTROL_PERIOD
from .solver_source import (
    DAQP_VERSION,
    SOURCE_SOLVERS,
)
from .steps import (
    SOLVERS,
    StepFunctions,
)
from .targets import MPC_SOLVERS, TARGETS

HAND_WRITTEN = (
    "cam_qp.h",
    "cam_step.h",
    "cam_step_common.h",
    "cam_step.c",
    "cam_mpc.c",
    "main.c",
    "cam_bench.c",
    "cam_check.c",
    "cam_contract.c",
    "cam_image.c",
    "FindCasadiQP.cmake",
    "cam_mcu_startup.c",
    "cam_mcu.ld",
)
"""Copied into every folder; ``cam_qp_<solver>.h/.c`` (the solver's adapter) as well."""

UNITS = {
    "t": ("s", "time since the task started"),
    "p_E": ("m", "measured end-effector position, inertial frame (z down)"),
    "p_O": ("m", "target position"),
    "pdot_O": ("m/s", "target velocity"),
    "R_B": ("-", "attitude, body to inertial, column-major"),
    "omega": ("rad/s", "base angular velocity, inertial frame"),
    "q": ("rad", "measured Delta joint angles"),
    "p_B": ("m", "measured base position, inertial frame"),
    "pdot_Ed": ("m/s", "desired end-effector velocity"),
    "z_int": ("m s", "integral of z (state of the tracking law)"),
    "eso": ("m, m/s", "observer of Delta [e_hat; Delta_hat] (state; start at [e0; 0])"),
    "s": ("m", "reference state [p_B,d; p_E,d^D] (state of the allocator)"),
    "sdot_prev": ("m/s", "previous command (state of the allocator)"),
    "e0": ("m", "initial error of the task (parameter)"),
    "b": ("m/s", "b = l_E e0 + edot0 (parameter)"),
    "c": ("1/s", "preset-trajectory parameter (parameter)"),
    "decay": ("1/s", "envelope decay l_E (parameter)"),
    "p_B_d": ("m", "base position reference for the flight controller"),
    "p_E_D_d": ("m", "arm effector reference, Delta frame"),
    "q_d": ("rad", "Delta joint reference"),
    "sdot": ("m/s", "applied command [pdot_B; pdot_E^D]"),
    "s_next": ("m", "next reference state (feed back as s)"),
    "z_int_next": ("m s", "next integral state (feed back as z_int)"),
    "eso_next": ("m, m/s", "next observer state (feed back as eso)"),
    "v_B_ff": ("m/s", "base velocity feed-forward"),
    "status": ("-", "0 ok, 1 non-finite input (references held), 2 QP fallback used"),
}


@dataclass(frozen=True)
class CodegenOptions:
    """What to generate.

    Attributes:
        target: ``allocator``, ``controller`` or ``mpc``.
        solver: ``daqp`` (the recommended default: hot started from the previous working
            set, 1.5 us median per allocator step on independent random saturating inputs
            against 7.1 for qrqp, which starts cold; linked from CasADi's wheel, so for the
            machines that wheel is built for, or compiled from its C sources in the folder
            with ``solver_source``, for any C99 target), ``qrqp`` (generated into the
            source: nothing to link, any C99 target) or ``osqp`` (linked from CasADi's
            wheel). The ``mpc`` target takes ``daqp`` or ``osqp`` (:data:`MPC_SOLVERS`; qrqp
            fails on its QPs, measured in the error it raises).
        prefix: prefix of the C function names.
        use_float: generate with ``float`` instead of ``double``.
        dt: control period [s].
        rotation_compensation: the allocation's rotation term (see the allocator).
        centric: the end-effector-centric reference update (see
            :mod:`casadi_am.allocation.update`).
        horizon: the MPC's ``N`` (target ``mpc``; ``MpcSettings``' default).
        tracking_weight: the MPC's ``q`` [1/s^2] (target ``mpc``).
        solver_source: compile the solver from its C sources in the folder instead of linking
            CasADi's wheel (``daqp`` only): DAQP 0.5.1's source distribution (its ``.tar.gz``
            or unpacked folder) or ``"pypi"`` to download it (see
            :mod:`casadi_am.native.solver_source`). The folder then needs only a C compiler,
            and builds for a microcontroller.
    """

    target: str = "allocator"
    solver: str = "daqp"
    prefix: str = "cam"
    use_float: bool = False
    dt: float = CONTROL_PERIOD
    rotation_compensation: bool = False
    centric: EffectorCentric = field(default_factory=EffectorCentric)
    horizon: int = MpcSettings.horizon
    tracking_weight: float = MpcSettings.tracking_weight
    solver_source: str | None = None

    def __post_init__(self) -> None:
        if self.target not in TARGETS:
            raise ConfigurationError(f"target {self.target!r}: expected one of {list(TARGETS)}")
        if self.solver not in SOLVERS:
            raise ConfigurationError(f"solver {self.solver!r}: expected one of {SOLVERS}")
        rules = TARGETS[self.target].validate
        if rules is not None:
            rules(self)
        if not (1 <= self.horizon <= 40) or not self.tracking_weight > 0:
            raise ConfigurationError(
                f"MPC horizon {self.horizon}, tracking weight {self.tracking_weight}: expected "
                "a horizon of 1 to 40 stages (the generated QP is dense, 6N variables) and a "
                "positive weight"
            )
        if self.solver_source is not None and self.solver not in SOURCE_SOLVERS:
            raise ConfigurationError(
                f"--solver-source with --solver {self.solver}: only "
                f"{', '.join(SOURCE_SOLVERS)} is compiled from its sources (qrqp is generated "
                "into the source anyway; OSQP is not offered from its sources)"
            )
        if not self.prefix.isidentifier():
            raise ConfigurationError(f"prefix {self.prefix!r} is not a valid C identifier")

    @property
    def name(self) -> str:
        """The generated C function's name."""
        return f"{self.prefix}_{self.target}"

    @property
    def source_label(self) -> str | None:
        """What ``solver_source`` compiles (``"daqp 0.5.1"``), not where it came from: what
        the stamp records and the model hash covers (the version is checked)."""
        return None if self.solver_source is None else f"daqp {DAQP_VERSION}"


@dataclass
class GeneratedCode:
    """A generated folder and what it was made from."""

    folder: Path
    options: CodegenOptions
    steps: StepFunctions
    stamp: dict[str, Any] = field(default_factory=dict)
    robot: AerialManipulator = field(default_factory=default_robot)
    """The robot the step was generated for (its checks draw inputs and fly it)."""
    limits: Limits = field(default_factory=Limits)
    """The limits it was generated with (its commands are held to them)."""

    @property
    def function(self) -> ca.Function:
        """The model: the whole step as one CasADi Function (CasADi's plugin for the QP)."""
        return self.steps.model

    @property
    def library(self) -> Path:
        """The shared library that ``make`` builds."""
        return self.folder / f"lib{self.options.name}.so"


def casadi_root() -> Path:
    """The folder of the installed casadi package (headers and QP libraries)."""
    return Path(ca.__file__).resolve().parent


__all__ = [
    "HAND_WRITTEN",
    "MPC_SOLVERS",
    "TARGETS",
    "UNITS",
    "CodegenOptions",
    "GeneratedCode",
    "casadi_root",
]
