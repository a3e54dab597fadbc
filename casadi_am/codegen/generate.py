"""Generating a self-contained C folder for the allocator or the whole controller step.

The folder holds the CasADi-generated ``<prefix>_<target>.c/.h``, the hand-written harness
and example from the project's ``codegen/`` folder, a ``cam_step.h`` that adapts them to this
step, a ``Makefile`` and a ``CMakeLists.txt``, a ``README.md`` describing every input and
output, and ``stamp.json`` (CasADi version, solver, options, and a hash of the model and
options). It refuses to write into a non-empty folder unless ``force``; it never deletes
anything, and with ``force`` it only overwrites the files it writes.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..allocation.limits import Limits
from ..allocation.weights import AllocationWeights
from ..exceptions import CasadiAmError, ConfigurationError
from ..io import write_text
from ..model.chain import AerialManipulator
from ..tracking.gains import TrackingGains
from .steps import SOLVERS, allocator_step_function, controller_step_function

TARGETS = ("allocator", "controller")
HAND_WRITTEN = ("cam_bench.c", "cam_example.c", "cam_check.c", "FindCasadiQP.cmake")

UNITS = {
    "t": ("s", "time since the task started"),
    "p_E": ("m", "measured end-effector position, inertial frame (z down)"),
    "p_O": ("m", "target position"),
    "pdot_O": ("m/s", "target velocity"),
    "R_B": ("-", "attitude, body to inertial, column-major"),
    "omega": ("rad/s", "base angular velocity, inertial frame"),
    "q": ("rad", "measured Delta joint angles"),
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


class CodegenError(CasadiAmError):
    """Code generation, compilation or verification failed (the message says which step)."""


class OutputNotEmptyError(CodegenError, FileExistsError):
    """The output folder already has files and ``force`` was not given."""


@dataclass(frozen=True)
class CodegenOptions:
    """What to generate.

    Attributes:
        target: ``allocator`` or ``controller``.
        solver: ``qrqp`` (self-contained), ``osqp`` or ``daqp`` (linked from CasADi's wheel).
        prefix: prefix of the C function names.
        use_float: generate with ``float`` instead of ``double``.
        dt: control period [s].
        rotation_compensation: the allocation's rotation term (see the allocator).
    """

    target: str = "allocator"
    solver: str = "qrqp"
    prefix: str = "cam"
    use_float: bool = False
    dt: float = 0.01
    rotation_compensation: bool = False

    def __post_init__(self) -> None:
        if self.target not in TARGETS:
            raise ConfigurationError(f"target {self.target!r}: expected one of {TARGETS}")
        if self.solver not in SOLVERS:
            raise ConfigurationError(f"solver {self.solver!r}: expected one of {SOLVERS}")
        if not self.prefix.isidentifier():
            raise ConfigurationError(f"prefix {self.prefix!r} is not a valid C identifier")

    @property
    def name(self) -> str:
        """The generated C function's name."""
        return f"{self.prefix}_{self.target}"


@dataclass
class GeneratedCode:
    """A generated folder and what it was made from."""

    folder: Path
    options: CodegenOptions
    function: ca.Function
    stamp: dict[str, Any] = field(default_factory=dict)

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
) -> ca.Function:
    """The symbolic step the options describe."""
    if options.target == "allocator":
        return allocator_step_function(
            robot,
            limits,
            weights,
            options.dt,
            options.solver,
            options.prefix,
            options.rotation_compensation,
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


def _step_header(fn: ca.Function, opts: CodegenOptions, nominal: list[np.ndarray]) -> str:
    n_in, n_out = fn.n_in(), fn.n_out()
    in_off = np.concatenate([[0], np.cumsum([fn.nnz_in(i) for i in range(n_in)])]).astype(int)
    out_off = np.concatenate([[0], np.cumsum([fn.nnz_out(i) for i in range(n_out)])]).astype(int)
    flat = np.concatenate([v.ravel(order="F") for v in nominal])
    perturbed = "pdot_Ed" if opts.target == "allocator" else "p_E"
    k = fn.name_in().index(perturbed)
    name = opts.name
    names_out = ", ".join(f'"{n}"' for n in fn.name_out())
    return f"""/* Adapter between the generated {name} and the hand-written harness (generated). */
#ifndef CAM_STEP_H
#define CAM_STEP_H
#include "{name}.h"

#define STEP_FN {name}
#define STEP_CHECKOUT {name}_checkout
#define STEP_RELEASE {name}_release
#define STEP_N_IN {n_in}
#define STEP_N_OUT {n_out}
#define STEP_N_IN_TOTAL {in_off[-1]}
#define STEP_N_OUT_TOTAL {out_off[-1]}
#define STEP_SZ_ARG {fn.sz_arg()}
#define STEP_SZ_RES {fn.sz_res()}
#define STEP_SZ_IW {fn.sz_iw()}
#define STEP_SZ_W {fn.sz_w()}
#define STEP_STATUS_INDEX {fn.name_out().index("status")}

static const int step_in_offset[STEP_N_IN + 1] = {_c_array(in_off, "int")};
static const int step_out_offset[STEP_N_OUT + 1] = {_c_array(out_off, "int")};
static const char *const step_out_name[STEP_N_OUT] = {{{names_out}}};
static const casadi_real step_nominal[STEP_N_IN_TOTAL] = {_c_array(flat)};

/* The nominal inputs: hover, arm at the centre of its box. */
static void step_nominal_inputs(casadi_real *in) {{
  int i;
  for (i = 0; i < STEP_N_IN_TOTAL; ++i) in[i] = step_nominal[i];
}}

#ifdef CAM_BENCH
/* Random inputs for the benchmark: the command input "{perturbed}" varies by up to +-1.5
   (active velocity and acceleration limits on many calls). */
static void step_perturb_inputs(casadi_real *in, unsigned seed) {{
  int i;
  for (i = step_in_offset[{k}]; i < step_in_offset[{k + 1}]; ++i) {{
    seed = seed * 1664525u + 1013904223u;
    in[i] = step_nominal[i] + (casadi_real)(3.0 * ((double)(seed >> 8) / 16777216.0 - 0.5));
  }}
}}
#endif
#endif
"""


def _makefile(opts: CodegenOptions) -> str:
    name = opts.name
    qp_inc, qp_lib = "", ""
    if opts.solver == "osqp":
        qp_inc, qp_lib = "-I$(CASADI_ROOT)/include", "$(CASADI_ROOT)/libosqpstatic.a"
    elif opts.solver == "daqp":
        qp_inc, qp_lib = "-I$(CASADI_ROOT)/include", "$(CASADI_ROOT)/libdaqpstat.a"
    return f"""# Builds the generated step (generated by casadi-am). Targets:
#   make            lib{name}.so, cam_example, cam_bench (strict flags, -O3)
#   make sanitize   cam_bench_asan with AddressSanitizer and UndefinedBehaviorSanitizer
#                   (warnings on but not errors: the instrumentation makes gcc report
#                   false "maybe-uninitialized" in CasADi's qrqp; the strict build is "all")
# qrqp needs nothing else; osqp and daqp link the static libraries CasADi's wheel ships:
#   CASADI_ROOT=$$(python3 -c "import casadi, os; print(os.path.dirname(casadi.__file__))")
CC ?= gcc
CASADI_ROOT ?= {casadi_root()}
STRICT = -std=c99 -Wall -Wextra -Werror -pedantic
CFLAGS ?= -O3
QP_INC = {qp_inc}
QP_LIB = {qp_lib}
WRAP = -Wl,--wrap=malloc -Wl,--wrap=calloc -Wl,--wrap=realloc

all: lib{name}.so cam_example cam_bench cam_check

lib{name}.so: {name}.c {name}.h
\t$(CC) $(STRICT) $(CFLAGS) $(QP_INC) -fPIC -shared -o $@ {name}.c $(QP_LIB) -lm

cam_example: cam_example.c cam_step.h {name}.c
\t$(CC) $(STRICT) $(CFLAGS) $(QP_INC) -o $@ cam_example.c {name}.c $(QP_LIB) -lm

cam_check: cam_check.c cam_step.h {name}.c
\t$(CC) $(STRICT) $(CFLAGS) $(QP_INC) -o $@ cam_check.c {name}.c $(QP_LIB) -lm

cam_bench: cam_bench.c cam_step.h {name}.c
\t$(CC) $(STRICT) $(CFLAGS) $(QP_INC) -o $@ cam_bench.c {name}.c $(QP_LIB) -lm $(WRAP)

sanitize: cam_bench_asan
cam_bench_asan: cam_bench.c cam_step.h {name}.c
\t$(CC) -std=c99 -Wall -Wextra -pedantic -O1 -g -fsanitize=address,undefined \\
\t  -fno-sanitize-recover=all $(QP_INC) \\
\t  -o $@ cam_bench.c {name}.c $(QP_LIB) -lm $(WRAP)

.PHONY: all sanitize
"""


def _cmake(opts: CodegenOptions) -> str:
    name = opts.name
    link = (
        ""
        if opts.solver == "qrqp"
        else (
            "include(${CMAKE_CURRENT_SOURCE_DIR}/FindCasadiQP.cmake)\n"
            "set(CAM_QP_INC ${CASADI_QP_INCLUDE_DIR})\nset(CAM_QP_LIB ${CASADI_QP_LIBRARY})\n"
        )
    )
    return f"""# Generated by casadi-am: the {opts.target} step with {opts.solver}.
cmake_minimum_required(VERSION 3.13)
project({name} C)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CAM_SOLVER {opts.solver})
{link}add_compile_options(-Wall -Wextra -Werror -pedantic)
add_library({name} SHARED {name}.c)
target_include_directories({name} PRIVATE ${{CAM_QP_INC}})
target_link_libraries({name} ${{CAM_QP_LIB}} m)
add_executable(cam_example cam_example.c {name}.c)
target_include_directories(cam_example PRIVATE ${{CAM_QP_INC}})
target_link_libraries(cam_example ${{CAM_QP_LIB}} m)
add_executable(cam_bench cam_bench.c {name}.c)
target_include_directories(cam_bench PRIVATE ${{CAM_QP_INC}})
target_link_libraries(cam_bench ${{CAM_QP_LIB}} m
  -Wl,--wrap=malloc -Wl,--wrap=calloc -Wl,--wrap=realloc)
"""


def _readme(fn: ca.Function, opts: CodegenOptions, stamp: dict[str, Any]) -> str:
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
        "(`$CASADI_ROOT/libosqpstatic.a`, headers in `$CASADI_ROOT/include`).",
        "daqp": "Links DAQP's static library shipped in CasADi's Python wheel "
        "(`$CASADI_ROOT/libdaqpstat.a`, headers in `$CASADI_ROOT/include`).",
    }[opts.solver]
    return f"""# {opts.name}: generated by casadi-am

The {opts.target} step of the prespecified-performance kinematic controller, with the QP solver
{opts.solver}, in {"float" if opts.use_float else "double"} precision, control period
{opts.dt} s. CasADi {stamp["casadi_version"]}, model hash `{stamp["model_hash"][:16]}`.

## Calling it

`int {opts.name}(const casadi_real** arg, casadi_real** res, casadi_int* iw,
casadi_real* w, int mem)` (the CasADi calling convention): `arg[i]` points to input `i`,
`res[i]` to output `i`, each a dense column-major array of the size below; `iw` and `w`
are work arrays of `{opts.name}_work` sizes (allocate them statically); `mem` comes from
`{opts.name}_checkout()`. With qrqp the step does no heap allocation (the benchmark harness
counts allocations to show it); CasADi's generated calls into osqp and daqp do allocate.
`cam_example.c` is a complete example. The function is pure: the states (`s`, `sdot_prev`
and, for the controller, `z_int`) go in and their next values come out.

## Inputs

| # | name | size | unit | meaning |
|---|---|---|---|---|
{chr(10).join(rows_in)}

## Outputs

| # | name | size | unit | meaning |
|---|---|---|---|---|
{chr(10).join(rows_out)}

Status codes match the Python library: 0 success; 1 a non-finite input (Python raises
`MeasurementError`): the references are held; 2 the QP solution failed its check: the
documented fallback `clip(-H^-1 g, lb, ub)` is used (Python's `fallback=True`).

## Building

{link}

    make              # lib{opts.name}.so, cam_example, cam_bench, cam_check
                      #   (-std=c99 -Wall -Wextra -Werror -pedantic -O3)
    ./cam_bench 20000 # JSON: median_us, p99_us, mallocs_in_loop
    make sanitize && ./cam_bench_asan 2000
    cmake -S . -B build && cmake --build build

## Stamp

```json
{json.dumps(stamp, indent=2)}
```
"""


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
        "options": asdict(opts),
        "geometry": asdict(robot.arm.geometry),
        "linkage": None if robot.arm.linkage is None else asdict(robot.arm.linkage),
        "p_C_B": robot.p_C_B.tolist(),
        "R_D_B": robot.R_D_B.tolist(),
        "limits": {k: np.asarray(v).tolist() for k, v in asdict(limits).items()},
        "weights": {k: np.asarray(v).tolist() for k, v in asdict(weights).items()},
        "gains": {k: np.asarray(v).tolist() for k, v in asdict(gains).items()},
        "function": str(fn),
    }
    return hashlib.sha256(json.dumps(desc, sort_keys=True).encode()).hexdigest()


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
    """
    from ..sim.runner import default_robot

    opts = options or CodegenOptions()
    robot = robot or default_robot()
    limits = limits or Limits()
    weights = weights or AllocationWeights()
    gains = gains or TrackingGains()
    folder = Path(out)
    if folder.exists() and any(folder.iterdir()) and not force:
        present = sorted(p.name for p in folder.iterdir())[:5]
        raise OutputNotEmptyError(
            f"output folder {folder} is not empty ({', '.join(present)}, ...); pass force "
            "(--force) to overwrite the files the generator writes"
        )
    folder.mkdir(parents=True, exist_ok=True)
    fn = step_function(opts, robot, limits, weights, gains)
    cg = ca.CodeGenerator(
        f"{opts.name}.c",
        {"with_header": True, "casadi_real": "float" if opts.use_float else "double"},
    )
    cg.add(fn)
    cg.generate(str(folder) + os.sep)
    _mark_unused_parameters(folder / f"{opts.name}.c")
    stamp = {
        "casadi_version": ca.CasadiMeta.version(),
        "casadi_am_version": _version(),
        "target": opts.target,
        "solver": opts.solver,
        "prefix": opts.prefix,
        "precision": "float" if opts.use_float else "double",
        "dt": opts.dt,
        "rotation_compensation": opts.rotation_compensation,
        "model_hash": model_hash(fn, opts, robot, limits, weights, gains),
    }
    nominal = nominal_inputs(fn, robot, limits)
    write_text(folder / "cam_step.h", _step_header(fn, opts, nominal))
    write_text(folder / "Makefile", _makefile(opts))
    write_text(folder / "CMakeLists.txt", _cmake(opts))
    write_text(folder / "README.md", _readme(fn, opts, stamp))
    write_text(folder / "stamp.json", json.dumps(stamp, indent=2) + "\n")
    src = resources.files("casadi_am.codegen_c")
    for name in HAND_WRITTEN:
        with resources.as_file(src.joinpath(name)) as path:
            shutil.copyfile(path, folder / name)
    return GeneratedCode(folder, opts, fn, stamp)


_DEFINITION = re.compile(r"^([A-Za-z_][^;{}()]*\(([^()]*)\)) \{$", re.MULTILINE)


def _mark_unused_parameters(path: Path) -> None:
    """Mark the parameters of every generated function definition as used.

    CasADi gives its generated helpers fixed signatures (``arg, res, iw, w, mem`` and the
    like) whether they use every parameter or not; under ``-Wextra -Werror`` that is the only
    warning the generated code raises (``-Wunused-parameter``). A ``(void)`` cast of each
    parameter is a no-op that keeps the strict flags meaningful for everything else, rather
    than turning the warning off.
    """
    text = path.read_text(encoding="utf-8")

    def add_casts(m: re.Match[str]) -> str:
        names = []
        for param in m.group(2).split(","):
            words = re.findall(r"[A-Za-z_]\w*", param)
            if words and param.strip() != "void":
                names.append(words[-1])
        casts = " ".join(f"(void){n};" for n in names)
        return m.group(0) + (f"\n  {casts}" if casts else "")

    text, count = _DEFINITION.subn(add_casts, text)
    if count == 0:
        raise CodegenError(f"{path}: found no function definitions to adapt")
    write_text(path, text)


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
