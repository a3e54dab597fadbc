"""Generating a self-contained C folder for the allocator or the whole controller step.

The folder holds the CasADi-generated ``<prefix>_<target>_casadi.c/.h`` (the pieces of
:mod:`casadi_am.codegen.steps`) and, for qrqp, ``<prefix>_<target>_qrqp.c/.h`` (the solver,
in double), ``cam_config.h`` and ``cam_io.h`` (names, sizes and layout for the hand-written
side), the hand-written step, solver adapter, example, harness and check driver from the
project's top-level ``codegen/`` folder, a ``Makefile`` and a ``CMakeLists.txt``, a
``README.md`` describing every input and output, and ``stamp.json`` (CasADi version, solver,
options, and a hash of the model and options). It refuses to write into a non-empty folder
unless ``force``; it never deletes anything, and with ``force`` it only overwrites the files
it writes.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import string
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..allocation.limits import Limits
from ..allocation.update import EffectorCentric
from ..allocation.weights import AllocationWeights
from ..backends.casadi_conic import conic_solver
from ..backends.generated import QP_LIBRARIES, STRICT_FLAGS, mark_unused_parameters
from ..backends.settings import SolverSettings
from ..controllers.mpc import MpcSettings
from ..controllers.mpc_generated import MPC_SOLVERS
from ..exceptions import CodegenError, ConfigurationError, OutputNotEmptyError
from ..io import write_text
from ..model.chain import AerialManipulator
from ..tracking.gains import TrackingGains
from .solver_source import (
    DAQP_VERSION,
    FOLDER,
    SOURCE_SOLVERS,
    copy_daqp_source,
    daqp_files,
    daqp_source_tree,
    daqp_sources,
)
from .steps import (
    QP_TOLERANCE,
    SOLUTION_TOLERANCE,
    SOLVERS,
    StepFunctions,
    allocator_step_function,
    controller_step_function,
    mpc_step_function,
)

TARGETS = ("allocator", "controller", "mpc")
HAND_WRITTEN = (
    "cam_qp.h",
    "cam_step.h",
    "cam_step.c",
    "main.c",
    "cam_bench.c",
    "cam_check.c",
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
            :mod:`casadi_am.codegen.solver_source`). The folder then needs only a C compiler,
            and builds for a microcontroller.
    """

    target: str = "allocator"
    solver: str = "daqp"
    prefix: str = "cam"
    use_float: bool = False
    dt: float = 0.01
    rotation_compensation: bool = False
    centric: EffectorCentric = field(default_factory=EffectorCentric)
    horizon: int = MpcSettings.horizon
    tracking_weight: float = MpcSettings.tracking_weight
    solver_source: str | None = None

    def __post_init__(self) -> None:
        if self.target not in TARGETS:
            raise ConfigurationError(f"target {self.target!r}: expected one of {TARGETS}")
        if self.solver not in SOLVERS:
            raise ConfigurationError(f"solver {self.solver!r}: expected one of {SOLVERS}")
        # Every known solver but qrqp is in MPC_SOLVERS: the reason given is qrqp's.
        if self.target == "mpc" and self.solver not in MPC_SOLVERS:
            raise ConfigurationError(
                f"--target mpc --solver {self.solver}: CasADi 3.8's qrqp fails on the MPC's "
                "QPs (N = 10, cold as generated: 14 % of the constrained closed-loop periods of "
                "static-point and 70 % of random saturating steps end without a solution, "
                "'Failed to calculate search direction' or the iteration cap; warm started, "
                "82 % of the closed-loop periods; the same with CasADi 3.6.7 and 3.7.2), and "
                "needs 37 ms median where it solves, more than the 10 ms control period; the "
                f"MPC step is generated with --solver {' or '.join(MPC_SOLVERS)}, and with "
                "--solver daqp --solver-source pypi it is as self-contained as qrqp would be "
                "(DAQP compiled from its C sources: nothing to link, builds for --target-cpu)"
            )
        if self.target == "mpc" and self.rotation_compensation:
            raise ConfigurationError(
                "the MPC has no rotation-compensation term (its model holds the attitude)"
            )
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


def step_function(
    options: CodegenOptions,
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    gains: TrackingGains,
) -> StepFunctions:
    """The symbolic step the options describe (its generated pieces and its model)."""
    if options.target == "mpc":
        return mpc_step_function(
            robot,
            limits,
            weights,
            options.dt,
            options.horizon,
            options.tracking_weight,
            options.solver,
            options.prefix,
            options.centric,
        )
    if options.target == "allocator":
        return allocator_step_function(
            robot,
            limits,
            weights,
            options.dt,
            options.solver,
            options.prefix,
            options.rotation_compensation,
            options.centric,
        )
    return controller_step_function(
        robot,
        limits,
        weights,
        gains,
        options.dt,
        options.solver,
        options.prefix,
        options.rotation_compensation,
        options.centric,
    )


def nominal_inputs(fn: ca.Function, robot: AerialManipulator, limits: Limits) -> list[np.ndarray]:
    """A representative input for each of ``fn``'s inputs (hover, arm at the box centre)."""
    centre = 0.5 * (limits.arm_lower + limits.arm_upper)
    values = {
        "t": np.array([0.5]),
        "p_E": np.array([0.0, 0.0, -2.1]),
        "p_O": np.array([0.3, -0.2, -2.0]),
        "pdot_O": np.zeros(3),
        "R_B": np.eye(3),
        "omega": np.zeros(3),
        "q": robot.arm.ik(centre),
        "p_B": np.array([0.0, 0.0, -2.4]),
        "pdot_Ed": np.array([0.2, -0.1, 0.05]),
        "z_int": np.zeros(3),
        "s": np.concatenate([[0.0, 0.0, -2.4], centre]),
        "sdot_prev": np.zeros(6),
        "e0": np.array([-0.3, 0.2, -0.1]),
        "b": np.array([-0.3, 0.2, -0.1]) * 1.2,
        "c": np.full(3, 1.5),
        "decay": np.array([1.2]),
    }
    return [
        values[n].reshape(fn.sparsity_in(i).shape, order="F") for i, n in enumerate(fn.name_in())
    ]


def _c_array(values: list[float] | np.ndarray, ctype: str = "casadi_real") -> str:
    return (
        "{" + ", ".join(f"{float(v):.17g}" if ctype != "int" else str(int(v)) for v in values) + "}"
    )


def _offsets(sizes: list[int]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(sizes)]).astype(int)


def _config_header(
    steps: StepFunctions, opts: CodegenOptions, qrqp_solver: ca.Function | None
) -> str:
    """``cam_config.h``: names, sizes and the solver, for the hand-written C files
    (``qrqp_solver``: the generated qrqp, for the qrqp adapter's work sizes)."""
    model, pieces = steps.model, steps.pieces
    name = opts.name
    sz = {k: max(getattr(f, f"sz_{k}")() for f in pieces) for k in ("arg", "res", "iw", "w")}
    qrqp = ""
    if qrqp_solver is not None:
        conic = qrqp_solver
        qrqp = f"""
/* The qrqp solver CasADi generated (in double) into {name}_qrqp.c, for cam_qp_qrqp.c. */
#define CAM_QRQP_HEADER "{name}_qrqp.h"
#define CAM_QRQP_FN {name}_qrqp
#define CAM_QRQP_N {steps.n}
#define CAM_QRQP_M {steps.m}
#define CAM_QRQP_SZ_ARG {conic.sz_arg()}
#define CAM_QRQP_SZ_RES {conic.sz_res()}
#define CAM_QRQP_SZ_IW {conic.sz_iw()}
#define CAM_QRQP_SZ_W {conic.sz_w()}
"""
    ldp = ""
    if steps.ldp is not None:
        ldp = f"""
/* The MPC's QP as a least-distance problem for DAQP (see {name}_casadi.h): its Hessian the
   identity, its {steps.n_ldp} rows the QP's rows and bounds in the new variables. */
#define CAM_FN_LDP {name}_ldp
#define CAM_FN_LDP_SPARSITY_OUT {name}_ldp_sparsity_out
#define CAM_FN_LDP_X {name}_ldp_x
#define CAM_NL {steps.n_ldp}
#define CAM_NNZ_LDP {steps.ldp.nnz_out(0)} /* the nonzeros of the rows */
#define CAM_FN_HESSIAN {name}_hessian /* H on demand: {name}_data leaves it out */
#define CAM_IN_R_B {model.name_in().index("R_B")}
"""
    return f"""/* Configuration of the generated {name} step (generated by casadi-am). */
#ifndef CAM_CONFIG_H
#define CAM_CONFIG_H

#define CAM_CASADI_HEADER "{name}_casadi.h" /* the generated pieces */
#define CAM_PREFIX {name} /* every external name is {name}_<name> */
#define CAM_SOLVER "{opts.solver}"
#define CAM_QP_HEADER "cam_qp_{opts.solver}.h"
#define CAM_QP_TOLERANCE {QP_TOLERANCE!r}
#define CAM_SOLUTION_TOLERANCE {SOLUTION_TOLERANCE!r}
#define CAM_QP_MAX_ITER {SolverSettings().max_iter} /* the library's SolverSettings.max_iter */

#define CAM_NX {steps.n} /* variables of the QP */
#define CAM_NA {steps.m} /* rows of its A (0: a box QP) */
#define CAM_N_IN {model.n_in()}
#define CAM_N_OUT {model.n_out()}
#define CAM_N_AUX {steps.qp.nnz_out("aux")}
#define CAM_STATUS_INDEX {model.name_out().index("status")}

/* The generated pieces (see {name}_casadi.h) and their work-array sizes. */
#define CAM_FN_QP {name}_data
#define CAM_FN_FALLBACK {name}_fallback
#define CAM_FN_OUT {name}_output
{f"#define CAM_FN_ROWS {name}_rows" if steps.m else ""}
#define CAM_SZ_ARG {sz["arg"]}
#define CAM_SZ_RES {sz["res"]}
#define CAM_SZ_IW {sz["iw"]}
#define CAM_SZ_W {sz["w"]}
{"#define CAM_DOUBLE 1 /* casadi_real is double */" if not opts.use_float else ""}
{qrqp}{ldp}
#endif
"""


def _io_header(fn: ca.Function, opts: CodegenOptions, nominal: list[np.ndarray]) -> str:
    """``cam_io.h``: input and output layout and nominal inputs, for the example, the
    benchmark harness and the check driver."""
    in_off = _offsets([fn.nnz_in(i) for i in range(fn.n_in())])
    out_off = _offsets([fn.nnz_out(i) for i in range(fn.n_out())])
    flat = np.concatenate([v.ravel(order="F") for v in nominal])
    perturbed = "pdot_Ed" if opts.target == "allocator" else "p_E"
    k = fn.name_in().index(perturbed)
    names_in = ", ".join(f'"{n}"' for n in fn.name_in())
    names_out = ", ".join(f'"{n}"' for n in fn.name_out())
    return f"""/* Input and output layout of {opts.name} (generated by casadi-am; for main.c and the
   harness). Input i is in[cam_in_offset[i] .. cam_in_offset[i + 1]), likewise the outputs. */
#ifndef CAM_IO_H
#define CAM_IO_H

#include "cam_config.h"
#include CAM_CASADI_HEADER

#define CAM_N_IN_TOTAL {in_off[-1]}
#define CAM_N_OUT_TOTAL {out_off[-1]}

static const int cam_in_offset[CAM_N_IN + 1] = {_c_array(in_off, "int")};
static const int cam_out_offset[CAM_N_OUT + 1] = {_c_array(out_off, "int")};
static const char *const cam_in_name[CAM_N_IN] = {{{names_in}}};
static const char *const cam_out_name[CAM_N_OUT] = {{{names_out}}};
static const casadi_real cam_nominal[CAM_N_IN_TOTAL] = {_c_array(flat)};

/* The nominal inputs: hover, arm at the centre of its box. */
static void cam_nominal_inputs(casadi_real *in) {{
  int i;
  (void)cam_in_name;
  for (i = 0; i < CAM_N_IN_TOTAL; ++i) in[i] = cam_nominal[i];
}}

#ifdef CAM_BENCH
/* Random inputs for the benchmark: the command input "{perturbed}" varies by up to +-1.5
   (active velocity and acceleration limits on many calls). */
static void cam_perturb_inputs(casadi_real *in, unsigned seed) {{
  int i;
  for (i = cam_in_offset[{k}]; i < cam_in_offset[{k + 1}]; ++i) {{
    seed = seed * 1664525u + 1013904223u;
    in[i] = cam_nominal[i] + (casadi_real)(3.0 * ((double)(seed >> 8) / 16777216.0 - 0.5));
  }}
}}
#endif
#endif
"""


def _sources(opts: CodegenOptions) -> str:
    """The folder's own C sources, compiled with the strict flags (not the solver's: see
    :func:`_solver_sources`)."""
    qrqp = f" {opts.name}_qrqp.c" if opts.solver == "qrqp" else ""
    return f"{opts.name}_casadi.c{qrqp} cam_step.c cam_qp_{opts.solver}.c"


def _solver_sources(opts: CodegenOptions) -> list[str]:
    """The solver's C sources copied into the folder (``solver_source``), or none."""
    return daqp_sources() if opts.solver_source is not None else []


def _solver_products(opts: CodegenOptions) -> list[str]:
    """What the ``Makefile`` builds from :func:`_solver_sources`: host and MCU objects and
    their archives."""
    if opts.solver_source is None:
        return []
    objects = [
        f"{c.removesuffix('.c')}.{t}.o" for c in _solver_sources(opts) for t in ("host", "cm7")
    ]
    return [*objects, "libcam_qp.a", "libcam_qp_cm7.a"]


def _headers(opts: CodegenOptions) -> str:
    qrqp = f" {opts.name}_qrqp.h" if opts.solver == "qrqp" else ""
    return f"{opts.name}_casadi.h{qrqp} cam_config.h cam_io.h cam_step.h cam_qp.h " + (
        f"cam_qp_{opts.solver}.h"
    )


class _Template(string.Template):
    """The build-file templates beside the C sources (``codegen/*.in``): placeholders are
    ``@{name}``, since Make and CMake use ``$`` themselves."""

    delimiter = "@"


def _render(template: str, **values: str) -> str:
    text = resources.files("casadi_am.codegen_c").joinpath(template).read_text(encoding="utf-8")
    return _Template(text).safe_substitute(values)


def _makefile(opts: CodegenOptions) -> str:
    qp_inc, qp_lib = "", ""
    if opts.solver_source is not None:
        qp_inc = "-I."  # <daqp/daqp.h> in the folder
    elif opts.solver != "qrqp":
        qp_inc, qp_lib = "-I$(CASADI_ROOT)/include", f"$(CASADI_ROOT)/{QP_LIBRARIES[opts.solver]}"
    return _render(
        "Makefile.in",
        name=opts.name,
        strict=" ".join(STRICT_FLAGS),
        qp_inc=qp_inc,
        qp_lib=qp_lib,
        qp_sources=" ".join(_solver_sources(opts)),
        sources=_sources(opts),
        headers=_headers(opts),
    )


def _cmake(opts: CodegenOptions) -> str:
    if opts.solver_source is not None:  # the solver's sources, without the strict warnings
        link = (
            f"add_library(cam_qp STATIC {' '.join(_solver_sources(opts))})\n"
            "set_target_properties(cam_qp PROPERTIES POSITION_INDEPENDENT_CODE ON)\n"
            "set(CAM_QP_INC ${CMAKE_CURRENT_SOURCE_DIR})\nset(CAM_QP_LIB cam_qp)\n"
        )
    elif opts.solver == "qrqp":
        link = ""
    else:
        link = (
            "include(${CMAKE_CURRENT_SOURCE_DIR}/FindCasadiQP.cmake)\n"
            "set(CAM_QP_INC ${CASADI_QP_INCLUDE_DIR})\nset(CAM_QP_LIB ${CASADI_QP_LIBRARY})\n"
        )
    targets = []
    programs = (("example", "main.c"), ("cam_check", "cam_check.c"), ("cam_bench", "cam_bench.c"))
    for target, main in programs:
        wrap = ""
        if target == "cam_bench":
            wrap = "\n  -Wl,--wrap=malloc -Wl,--wrap=calloc -Wl,--wrap=realloc"
        targets.append(
            f"add_executable({target} {main} ${{CAM_SRC}})\n"
            f"target_include_directories({target} PRIVATE ${{CAM_QP_INC}})\n"
            f"target_link_libraries({target} ${{CAM_QP_LIB}} m{wrap})"
        )
    return _render(
        "CMakeLists.txt.in",
        name=opts.name,
        target=opts.target,
        solver=opts.solver,
        link=link,
        warnings=" ".join(f for f in STRICT_FLAGS if f.startswith("-W") or f == "-pedantic"),
        sources=_sources(opts),
        programs="\n".join(targets),
    )


def _readme(
    fn: ca.Function, opts: CodegenOptions, stamp: dict[str, Any], least_distance: bool = False
) -> str:
    rows_in = []
    for i, n in enumerate(fn.name_in()):
        unit, what = UNITS[n]
        size = f"{fn.sparsity_in(i).size1()}x{fn.sparsity_in(i).size2()}"
        rows_in.append(f"| {i} | `{n}` | {size} | {unit} | {what} |")
    rows_out = []
    for i, n in enumerate(fn.name_out()):
        unit, what = UNITS[n]
        size = f"{fn.sparsity_out(i).size1()}x{fn.sparsity_out(i).size2()}"
        rows_out.append(f"| {i} | `{n}` | {size} | {unit} | {what} |")
    link = {
        "qrqp": "Nothing else: qrqp is generated into the source.",
        "osqp": "Links OSQP's static library shipped in CasADi's Python wheel "
        "(`$CASADI_ROOT/libosqpstatic.a`, headers in `$CASADI_ROOT/include`); `make` takes "
        "`CASADI_ROOT` from the casadi package of `$PYTHON` (default `python3`) unless it "
        "is given, and `FindCasadiQP.cmake` finds it for CMake.",
        "daqp": "Links DAQP's static library shipped in CasADi's Python wheel "
        "(`$CASADI_ROOT/libdaqpstat.a`, headers in `$CASADI_ROOT/include`); `make` takes "
        "`CASADI_ROOT` from the casadi package of `$PYTHON` (default `python3`) unless it "
        "is given, and `FindCasadiQP.cmake` finds it for CMake.",
    }[opts.solver]
    if opts.solver_source is not None:
        link = (
            f"Compiles DAQP {DAQP_VERSION} from its C sources in `daqp/` (copied from DAQP's "
            "source distribution on PyPI, with its MIT licence, `daqp/LICENSE`) into "
            "`libcam_qp.a`, and `libcam_qp_cm7.a` for `make mcu`: nothing else to link, and "
            "no Python needed to build. DAQP's files are compiled with `QP_CFLAGS` "
            "(`-std=c99` and `CFLAGS`), not the strict flags, which are for this folder's own "
            "code."
        )
    alloc = {
        "qrqp": "Nothing is allocated, not even by `init`.",
        "osqp": "`init` allocates OSQP's workspace once (`osqp_setup`); `step` does not "
        "allocate: it runs ADMM without polishing (OSQP 1.x's polish allocates), so its answer "
        "agrees with the polished model to `--check`'s bound for OSQP, 1e-6, not to rounding.",
        "daqp": "`init` allocates DAQP's workspace once (`setup_daqp`); `step` does not allocate.",
    }[opts.solver]
    n = opts.name
    qrqp_file = f"; `{n}_qrqp.c/.h`: the qrqp solver, in double" if opts.solver == "qrqp" else ""
    if least_distance:  # the MPC's pieces for DAQP (see cam_config.h)
        qrqp_file += (
            f"; `{n}_ldp`, `{n}_ldp_x`: the QP as a least-distance problem (Hessian the "
            f"identity, the rows written at their nonzeros), `{n}_hessian`: `H` on demand"
        )
    return _render(
        "README.md.in",
        n=n,
        target=opts.target,
        solver=opts.solver,
        precision="float" if opts.use_float else "double",
        dt=str(opts.dt),
        casadi_version=str(stamp["casadi_version"]),
        model_hash=str(stamp["model_hash"])[:16],
        alloc=alloc,
        qrqp_file=qrqp_file,  # the solver's and the MPC's extra pieces
        rows_in="\n".join(rows_in),
        rows_out="\n".join(rows_out),
        link=link,
        stamp=json.dumps(stamp, indent=2),
    )


def model_hash(
    fn: ca.Function,
    opts: CodegenOptions,
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    gains: TrackingGains,
) -> str:
    """SHA-256 over the model's parameters, the options and the Function's expression."""
    desc = {
        "options": {**asdict(opts), "solver_source": opts.source_label},
        "geometry": asdict(robot.arm.geometry),
        "linkage": None if robot.arm.linkage is None else asdict(robot.arm.linkage),
        "p_C_B": robot.p_C_B.tolist(),
        "R_D_B": robot.R_D_B.tolist(),
        "limits": {k: np.asarray(v).tolist() for k, v in asdict(limits).items()},
        "weights": {k: np.asarray(v).tolist() for k, v in asdict(weights).items()},
        "gains": {k: np.asarray(v).tolist() for k, v in asdict(gains).items()},
        "function": str(fn),
    }
    text = json.dumps(desc, sort_keys=True, default=lambda o: np.asarray(o).tolist())
    return hashlib.sha256(text.encode()).hexdigest()


def generator_hash() -> str:
    """SHA-256 over what turns a model into a folder besides the model: the hand-written C
    files and the generator's own modules. With :func:`model_hash` it keys a cached build,
    so that a changed adapter or generator is rebuilt, never loaded stale."""
    src = resources.files("casadi_am.codegen_c")
    texts = sorted(
        (f.name, f.read_text(encoding="utf-8"))
        for f in src.iterdir()
        if f.is_file() and not f.name.endswith((".pyc", "__init__.py"))
    )
    here = Path(__file__).parent
    texts += [
        (n, (here / n).read_text(encoding="utf-8"))
        for n in ("generate.py", "steps.py", "solver_source.py")
    ]
    return hashlib.sha256(repr((ca.CasadiMeta.version(), texts)).encode()).hexdigest()


def generate(
    out: str | os.PathLike[str],
    options: CodegenOptions | None = None,
    *,
    robot: AerialManipulator | None = None,
    limits: Limits | None = None,
    weights: AllocationWeights | None = None,
    gains: TrackingGains | None = None,
    force: bool = False,
) -> GeneratedCode:
    """Write the C folder for ``options`` into ``out``.

    Raises:
        OutputNotEmptyError: ``out`` has files and ``force`` is false.
        ConfigurationError: ``options.solver_source`` is not DAQP 0.5.1's sources (checked
            before anything is written).
    """
    from ..model.chain import default_robot

    opts = options or CodegenOptions()
    robot = robot or default_robot()
    limits = limits or Limits()
    weights = weights or AllocationWeights()
    gains = gains or TrackingGains()
    folder = Path(out)
    # The solver's sources are checked before anything is written, and copied from there.
    sources = nullcontext() if opts.solver_source is None else daqp_source_tree(opts.solver_source)
    with sources as tree:
        require_writable(folder, force)
        return _write(folder, opts, robot, limits, weights, gains, tree)


def require_writable(folder: Path, force: bool) -> None:
    """Refuse to generate into a non-empty ``folder`` unless ``force``.

    Raises:
        OutputNotEmptyError: ``folder`` has files and ``force`` is false.
    """
    if folder.is_dir() and any(folder.iterdir()) and not force:
        present = sorted(p.name for p in folder.iterdir())[:5]
        raise OutputNotEmptyError(
            f"output folder {folder} is not empty ({', '.join(present)}, ...); pass force "
            "(--force) to overwrite the files the generator writes"
        )


CHECKS = ("check", "mcu")
"""The checks a folder's ``stamp.json`` records (``checks``): ``check`` (host, against the
model), ``mcu`` (the microcontroller build on QEMU); each ``not run`` until it finishes."""


def record_check(gen: GeneratedCode, name: str, passed: bool) -> None:
    """Record in the folder's ``stamp.json`` that the check ``name`` (:data:`CHECKS`) ran to
    its end, and whether it passed: a folder whose check was interrupted still says
    ``not run``."""
    checks = gen.stamp.setdefault("checks", dict.fromkeys(CHECKS, "not run"))
    checks[name] = "passed" if passed else "failed"
    write_text(gen.folder / "stamp.json", json.dumps(gen.stamp, indent=2) + "\n")


def _write(
    folder: Path,
    opts: CodegenOptions,
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    gains: TrackingGains,
    daqp_tree: Path | None,
) -> GeneratedCode:
    """:func:`generate`'s writing, once its inputs are checked (``daqp_tree``: DAQP's checked
    sources, for ``solver_source``)."""
    folder.mkdir(parents=True, exist_ok=True)
    remove_previous_generation(folder)
    steps = step_function(opts, robot, limits, weights, gains)
    fn = steps.model
    cg = ca.CodeGenerator(
        f"{opts.name}_casadi.c",
        {"with_header": True, "casadi_real": "float" if opts.use_float else "double"},
    )
    for piece in steps.pieces:
        cg.add(piece)
    cg.generate(str(folder) + os.sep)
    mark_unused_parameters(folder / f"{opts.name}_casadi.c")
    if daqp_tree is not None:
        copy_daqp_source(daqp_tree, folder)
    qrqp_solver = None
    if opts.solver == "qrqp":  # in double whatever the build, like the osqp and daqp adapters
        qrqp_solver = conic_solver("qrqp", steps.n, steps.m, name=f"{opts.name}_qrqp")
        cg = ca.CodeGenerator(f"{opts.name}_qrqp.c", {"with_header": True})
        cg.add(qrqp_solver)
        cg.generate(str(folder) + os.sep)
        mark_unused_parameters(folder / f"{opts.name}_qrqp.c")
    stamp = {
        "casadi_version": ca.CasadiMeta.version(),
        "casadi_am_version": _version(),
        "target": opts.target,
        "solver": opts.solver,
        "solver_source": opts.source_label,
        "prefix": opts.prefix,
        "precision": "float" if opts.use_float else "double",
        "dt": opts.dt,
        "rotation_compensation": opts.rotation_compensation,
        "effector_centric": {k: np.asarray(v).tolist() for k, v in asdict(opts.centric).items()},
        "qp_tolerance": QP_TOLERANCE,
        "model_hash": model_hash(fn, opts, robot, limits, weights, gains),
        "files": generated_files(opts),
        "build_products": build_products(opts),
        "checks": dict.fromkeys(CHECKS, "not run"),
    }
    nominal = nominal_inputs(fn, robot, limits)
    write_text(folder / "cam_config.h", _config_header(steps, opts, qrqp_solver))
    write_text(folder / "cam_io.h", _io_header(fn, opts, nominal))
    write_text(folder / "Makefile", _makefile(opts))
    write_text(folder / "CMakeLists.txt", _cmake(opts))
    write_text(folder / "README.md", _readme(fn, opts, stamp, steps.ldp is not None))
    write_text(folder / "stamp.json", json.dumps(stamp, indent=2) + "\n")
    src = resources.files("casadi_am.codegen_c")
    adapter = (f"cam_qp_{opts.solver}.h", f"cam_qp_{opts.solver}.c")
    for name in (*HAND_WRITTEN, *adapter):
        with resources.as_file(src.joinpath(name)) as path:
            shutil.copyfile(path, folder / name)
    return GeneratedCode(folder, opts, steps, stamp)


CLOSED_LOOP_INPUTS = "closed_loop_inputs.bin"
"""Where :func:`~casadi_am.codegen.build.check` leaves the recorded inputs, for ``cam_bench``."""


def generated_files(opts: CodegenOptions) -> list[str]:
    """The files :func:`generate` writes for ``opts`` (listed in ``stamp.json``)."""
    n = opts.name
    files = [f"{n}_casadi.c", f"{n}_casadi.h"]
    if opts.solver == "qrqp":
        files += [f"{n}_qrqp.c", f"{n}_qrqp.h"]
    files += ["cam_config.h", "cam_io.h", "Makefile", "CMakeLists.txt", "README.md", "stamp.json"]
    if opts.solver_source is not None:
        files += daqp_files()
    return [*files, *HAND_WRITTEN, f"cam_qp_{opts.solver}.h", f"cam_qp_{opts.solver}.c"]


def build_products(opts: CodegenOptions) -> list[str]:
    """The files ``make`` and ``check`` write into the folder (listed in ``stamp.json``)."""
    return [
        f"lib{opts.name}.so",
        "example",
        "cam_bench",
        "cam_check",
        "cam_bench_asan",
        CLOSED_LOOP_INPUTS,
        # The microcontroller build (codegen.mcu).
        "example_cm7.elf",
        "cam_check_cm7.elf",
        "cam_mcu_in.bin",
        *(f"mcu_{src.removesuffix('.c')}.o" for src in _sources(opts).split()),
        *_solver_products(opts),
    ]


def remove_previous_generation(folder: Path) -> None:
    """Before a forced generation: remove exactly the files the previous one listed in its
    stamp (sources and build products), so that no source or binary of another solver or
    target is left beside the new ones. Nothing else in the folder is touched."""
    stamp = folder / "stamp.json"
    if not stamp.is_file():
        return
    try:
        old = json.loads(stamp.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return  # not a stamp of ours: leave the folder as it is
    for name in [*old.get("files", []), *old.get("build_products", [])]:
        path, rel = folder / str(name), Path(str(name))
        # A file of the folder, or of the solver's source subfolder: nothing outside.
        inside = rel.name == name or (len(rel.parts) == 2 and rel.parts[0] == FOLDER)
        if inside and ".." not in rel.parts and path.is_file():
            path.unlink()
    sub = folder / FOLDER
    if sub.is_dir() and not any(sub.iterdir()):
        sub.rmdir()  # emptied above: it was the generator's


def _version() -> str:
    from .. import __version__

    return __version__


__all__ = [
    "TARGETS",
    "CodegenError",
    "CodegenOptions",
    "GeneratedCode",
    "OutputNotEmptyError",
    "casadi_root",
    "generate",
    "model_hash",
    "nominal_inputs",
    "step_function",
]
