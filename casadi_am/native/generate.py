"""Generating a self-contained C folder for the allocator or the whole controller step.

The folder holds the CasADi-generated ``<prefix>_<target>_casadi.c/.h`` (the pieces of
:mod:`casadi_am.native.steps`) and, for qrqp, ``<prefix>_<target>_qrqp.c/.h`` (the solver,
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
from contextlib import nullcontext
from dataclasses import asdict
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from .._version import __version__
from ..allocation.limits import Limits
from ..allocation.weights import AllocationWeights
from ..backends.casadi_conic import conic_solver
from ..backends.generated import mark_unused_parameters
from ..exceptions import OutputNotEmptyError
from ..io import write_text
from ..model.chain import AerialManipulator, default_robot
from ..tracking.gains import TrackingGains
from .files import (
    cmake,
    config_header,
    io_header,
    makefile,
    mpc_tables_header,
    readme,
    solver_products,
    sources,
)
from .options import (
    HAND_WRITTEN,
    CodegenOptions,
    GeneratedCode,
)
from .solver_source import (
    FOLDER,
    copy_daqp_source,
    daqp_files,
    daqp_source_tree,
)
from .steps import (
    QP_TOLERANCE,
    StepFunctions,
)
from .targets import TARGETS


def step_function(
    options: CodegenOptions,
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    gains: TrackingGains,
) -> StepFunctions:
    """The symbolic step the options describe (its generated pieces and its model): its
    target's builder (:data:`~casadi_am.native.targets.TARGETS`)."""
    return TARGETS[options.target].build(options, robot, limits, weights, gains)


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
        "eso": np.array([-0.3, 0.2, -0.1, 0.0, 0.0, 0.0]),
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
        for n in (
            "generate.py",
            "files.py",
            "options.py",
            "targets.py",
            "steps.py",
            "solver_source.py",
        )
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
        "casadi_am_version": __version__,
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
    write_text(folder / "cam_config.h", config_header(steps, opts, qrqp_solver))
    write_text(folder / "cam_io.h", io_header(fn, opts, nominal))
    write_text(folder / "cam_mpc_tables.h", mpc_tables_header(steps))
    write_text(folder / "Makefile", makefile(opts))
    write_text(folder / "CMakeLists.txt", cmake(opts))
    write_text(folder / "README.md", readme(fn, opts, stamp, steps.tables is not None))
    write_text(folder / "stamp.json", json.dumps(stamp, indent=2) + "\n")
    src = resources.files("casadi_am.codegen_c")
    adapter = (f"cam_qp_{opts.solver}.h", f"cam_qp_{opts.solver}.c")
    for name in (*HAND_WRITTEN, *adapter):
        with resources.as_file(src.joinpath(name)) as path:
            shutil.copyfile(path, folder / name)
    return GeneratedCode(folder, opts, steps, stamp, robot, limits)


CLOSED_LOOP_INPUTS = "closed_loop_inputs.bin"
"""Where :func:`~casadi_am.codegen.check.check` leaves the recorded inputs, for ``cam_bench``."""


def generated_files(opts: CodegenOptions) -> list[str]:
    """The files :func:`generate` writes for ``opts`` (listed in ``stamp.json``)."""
    n = opts.name
    files = [f"{n}_casadi.c", f"{n}_casadi.h"]
    if opts.solver == "qrqp":
        files += [f"{n}_qrqp.c", f"{n}_qrqp.h"]
    files += ["cam_config.h", "cam_io.h", "cam_mpc_tables.h", "Makefile", "CMakeLists.txt"]
    files += ["README.md", "stamp.json"]
    if opts.solver_source is not None:
        files += daqp_files()
    return [*files, *HAND_WRITTEN, f"cam_qp_{opts.solver}.h", f"cam_qp_{opts.solver}.c"]


def build_products(opts: CodegenOptions) -> list[str]:
    """The files ``make`` and ``check`` write into the folder (listed in ``stamp.json``)."""
    return [
        f"lib{opts.name}.so",
        *(f"{src.removesuffix('.c')}.step.o" for src in sources(opts).split()),
        "example",
        "cam_bench",
        "cam_check",
        "cam_bench_asan",
        "cam_contract_asan",
        CLOSED_LOOP_INPUTS,
        # The microcontroller build (codegen.mcu).
        "example_cm7.elf",
        "cam_check_cm7.elf",
        "cam_image_cm7.elf",
        "cam_mcu_in.bin",
        *(f"{src.removesuffix('.c')}.mcu.o" for src in sources(opts).split()),
        *(f"{src.removesuffix('.c')}.asan.o" for src in sources(opts).split()),
        *solver_products(opts),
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


__all__ = [
    "CLOSED_LOOP_INPUTS",
    "build_products",
    "generate",
    "generated_files",
    "generator_hash",
    "model_hash",
    "nominal_inputs",
    "record_check",
    "remove_previous_generation",
    "require_writable",
    "step_function",
]
