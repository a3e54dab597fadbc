"""The generated step on a microcontroller: built for a Cortex-M7 and run on an emulated one.

``casadi-am codegen ... --solver qrqp --target-cpu cortex-m7`` (or ``--solver daqp
--solver-source pypi``: DAQP compiled from its C sources) builds the folder's example
(``make mcu``: ``arm-none-eabi-gcc`` with newlib, the folder's strict flags, ``-Os``, hard
float) for QEMU's MPS2-AN500 board (``cam_mcu_startup.c``, ``cam_mcu.ld``), runs it there
(``make qemu``: ``qemu-system-arm`` with semihosting for the output) and compares what it
prints with the host build of the same example. It measures the step's code (the text of
its objects, ``make mcu-size``), its static data, the workspace struct the caller
allocates (printed by the example on the target), the step as a whole image with its
libraries (flash and static RAM), the stack's high-water mark and the worst step's
instruction count on the emulated core (QEMU's ``-icount``), and writes them into the
folder's README.

The qrqp step, and the daqp step generated with ``solver_source``, build for the MCU: the osqp
step, and the daqp step without it, link the host's static libraries from CasADi's wheel. The
tools are Debian's ``gcc-arm-none-eabi``,
``libnewlib-arm-none-eabi`` and ``qemu-system-arm``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import CodegenError, ConfigurationError
from ..io import write_text
from ..native.build import build
from ..native.generate import record_check
from ..native.options import CodegenOptions, GeneratedCode
from ..native.solver_source import SOURCE_SOLVERS
from .check import check_tolerance, compare_outputs, run_compiled
from .closed_loop import recorded_inputs
from .inputs import flight_inputs, random_inputs

CPUS = ("cortex-m7",)
"""The targets ``--target-cpu`` accepts."""
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm", "make", "gcc")
PACKAGES = "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"
"""The Debian packages that bring :data:`TOOLS`."""
DOUBLE_TOLERANCE = 1e-8
"""Largest relative difference accepted between the host and the target in double: the
example prints 9 significant digits, and the two C libraries' ``sin``, ``cos`` and ``sqrt``
may differ in the last bit."""
FLOAT_TOLERANCE = 1e-4
"""The same in single precision (float's 24-bit mantissa, through the Delta kinematics)."""


@dataclass
class McuReport:
    """What :func:`check_mcu` measured.

    Attributes:
        cpu: the target.
        use_float: single precision build.
        code_bytes: text of the step's objects (generated pieces, step, solver adapter) [B].
        static_data_bytes: their data and bss [B] (0: the step keeps no static state).
        workspace_bytes: ``sizeof`` the workspace struct on the target [B] (the RAM a caller
            allocates for one step).
        heap_bytes: what ``cam_init`` allocates on the target's heap, once [B] (newlib's
            ``mallinfo``; 0 with qrqp, DAQP's workspace with daqp): the step's RAM is
            ``workspace_bytes + heap_bytes``.
        example_text_bytes: text of the whole example image (with newlib's printf) [B].
        image_flash_bytes: flash of the step as a whole image (``cam_image_cm7.elf``: the
            vector table, start-up, ``cam_init`` and ``cam_step`` with every library function
            they reach, libm and newlib's ``malloc`` included, and the initial values of
            ``.data``) [B].
        image_ram_bytes: its static RAM, ``.data`` and ``.bss`` (the image keeps the
            workspace struct there, so this includes ``workspace_bytes``) [B]; the step's
            whole RAM is ``image_ram_bytes + heap_bytes + stack_bytes_max``.
        stack_bytes_max: the stack's high-water mark over ``cam_check``'s run on the target
            (its own frame and the semihosting I/O included: an upper bound for the step) [B].
        step_instructions_max: the most instructions one step executed over the
            ``model_inputs`` (random, flight extremes and a recorded closed-loop run), counted
            by QEMU (``-icount shift=0``: SysTick then counts virtual nanoseconds, one per
            instruction; calibrated on a loop of known length). An instruction count, not
            cycles: QEMU models no pipeline, caches or wait states.
        max_rel_diff: largest relative difference of the example's printed outputs on the
            target to the host's.
        tolerance: the bound it is held to.
        model_inputs: input sets ``cam_check`` ran on the target (random and recorded).
        max_abs_diff_model: largest ``|target - model|`` over them, where the target's step
            solved (the host check's measure, :func:`~casadi_am.codegen.check.compare`; on
            the flight extremes relative to each set's largest input, as on the host).
        model_tolerance: its bound (:func:`~casadi_am.codegen.check.check_tolerance`).
        passed: the target printed every output of the host within ``tolerance``, and
            agreed with the model within ``model_tolerance``.
    """

    cpu: str
    use_float: bool
    code_bytes: int
    static_data_bytes: int
    workspace_bytes: int
    heap_bytes: int
    example_text_bytes: int
    image_flash_bytes: int
    image_ram_bytes: int
    stack_bytes_max: int
    step_instructions_max: int
    max_rel_diff: float
    tolerance: float
    model_inputs: int
    max_abs_diff_model: float
    model_tolerance: float
    passed: bool

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def mcu_tools_available() -> bool:
    """Whether every tool of :data:`TOOLS` is on the PATH."""
    return all(shutil.which(t) for t in TOOLS)


def _outputs(text: str) -> dict[str, np.ndarray]:
    """The example's ``name: v1 v2 ...`` lines."""
    out = {}
    for line in text.splitlines():
        m = re.match(r"^(\w+):\s*(.*)$", line)
        if m:
            out[m.group(1)] = np.array([float(v) for v in m.group(2).split()])
    return out


def _sizes(text: str) -> tuple[int, int]:
    """Sum of text and of data + bss over the lines of ``arm-none-eabi-size``."""
    code = data = 0
    for line in text.splitlines()[1:]:
        parts = line.split()
        if len(parts) >= 4 and parts[0].isdigit():
            code += int(parts[0])
            data += int(parts[1]) + int(parts[2])
    return code, data


IMAGE_FLASH = (
    ".vectors",
    ".text",
    ".ARM.extab",
    ".ARM.exidx",
    ".preinit_array",
    ".init_array",
    ".fini_array",
    ".data",
)
"""The sections of ``cam_mcu.ld`` stored in flash (``.data``: its initial values)."""
IMAGE_RAM = (".data", ".bss")
"""Those in RAM."""


def _image(text: str) -> tuple[int, int]:
    """``(flash, static RAM)`` [B] from ``arm-none-eabi-size -A``'s section lines."""
    sizes = dict.fromkeys(IMAGE_FLASH + IMAGE_RAM, 0)
    for line in text.splitlines():
        m = re.match(r"^(\.[\w.]+)\s+(\d+)\s+\d+\s*$", line)
        if m and m.group(1) in sizes:
            sizes[m.group(1)] = int(m.group(2))
    if not sizes[".text"]:
        raise CodegenError(f"no .text section in the whole image's size report:\n{text}")
    return sum(sizes[k] for k in IMAGE_FLASH), sum(sizes[k] for k in IMAGE_RAM)


def _measure(text: str, name: str, cpu: str) -> int:
    """The integer ``cam_check`` or the example printed on the target as ``name N``."""
    m = re.search(rf"^{name} (\d+)\s*$", text, re.MULTILINE)
    if m is None:
        raise CodegenError(f"the run on {cpu} printed no {name}:\n{text}")
    return int(m.group(1))


def require_mcu_target(cpu: str, options: CodegenOptions) -> None:
    """Check that the step ``options`` describe can be built for ``cpu`` (before anything is
    generated).

    Raises:
        ConfigurationError: an unknown ``cpu``, or a solver that links a host library.
    """
    if cpu not in CPUS:
        raise ConfigurationError(f"target CPU {cpu!r}: expected one of {', '.join(CPUS)}")
    if options.solver != "qrqp" and options.solver_source is None:
        hint = (
            "add --solver-source pypi (DAQP compiled from its C sources)"
            if options.solver in SOURCE_SOLVERS
            else "use --solver qrqp, or --solver daqp --solver-source pypi"
        )
        raise ConfigurationError(
            f"the {options.solver} step links the host's static library from CasADi's wheel "
            f"and cannot be built for a microcontroller ({cpu}) as generated: {hint}"
        )


class _QemuCheck:
    """``cam_check`` on the emulated target, as a runner of
    :func:`~casadi_am.codegen.check.compare`: its files are the folder's, through
    semihosting; what it printed is kept in :attr:`printed`."""

    def __init__(self) -> None:
        self.printed = ""

    def __call__(self, gen: GeneratedCode, src: Path, dst: Path) -> None:
        shutil.copyfile(src, gen.folder / "cam_mcu_in.bin")
        out = gen.folder / "cam_mcu_out.bin"
        out.unlink(missing_ok=True)
        self.printed = build(gen, ("qemu-check",))
        shutil.move(out, dst)


def check_mcu(gen: GeneratedCode, cpu: str = "cortex-m7", n_random: int = 300) -> McuReport:
    """Build ``gen``'s example and check driver for ``cpu``, run them on QEMU, and compare
    the example's outputs with the host build's and the driver's, on ``n_random`` random
    input sets and a recorded static-point run, with the symbolic model.

    Raises:
        ConfigurationError: an unknown ``cpu``, or a solver that links a host library.
        CodegenError: a tool missing (the message names the Debian packages) or a failed
            build or run (with its output).
    """
    require_mcu_target(cpu, gen.options)
    missing = [t for t in TOOLS if not shutil.which(t)]
    if missing:
        raise CodegenError(
            f"building for {cpu} needs {', '.join(missing)} on the PATH (Debian: apt-get "
            f"install {PACKAGES})"
        )
    build(gen, ("example",))
    host = subprocess.run(
        [str(gen.folder / "example")], capture_output=True, text=True, timeout=60, check=False
    )
    build(gen, ("mcu",))
    sizes = build(gen, ("mcu-size",))
    code, data = _sizes(sizes)
    flash, ram = _image(sizes)
    elf = subprocess.run(
        ["arm-none-eabi-size", "example_cm7.elf"],
        cwd=gen.folder,
        capture_output=True,
        text=True,
        check=True,
    )
    example_text, _ = _sizes(elf.stdout)
    run = build(gen, ("qemu",), timeout=120)
    ours, theirs = _outputs(run), _outputs(host.stdout)
    tol = FLOAT_TOLERANCE if gen.options.use_float else DOUBLE_TOLERANCE
    worst = 0.0
    same = set(ours) == set(theirs) and bool(theirs)
    for name, v in theirs.items():
        w = ours.get(name)
        if w is None or w.shape != v.shape:
            same = False
            continue
        if v.size:
            worst = max(worst, float(np.max(np.abs(w - v) / np.maximum(1.0, np.abs(v)))))

    plain = random_inputs(gen, n_random, seed=3) + recorded_inputs(gen, "static-point")[::5]
    flight = flight_inputs(gen, max(1, n_random // 3), seed=3)
    inputs = plain + flight
    runner = _QemuCheck()  # one run on the target: the worst step over every input
    outs = run_compiled(gen, inputs, runner)
    model_diff = compare_outputs(gen, plain, outs[: len(plain)]).worst_solved
    # The flight extremes judged as on the host (check): relative to the set's size.
    flight_diff = compare_outputs(gen, flight, outs[len(plain) :], scaled=True).worst_solved
    model_diff = max(model_diff, flight_diff)
    model_tol = check_tolerance(gen)
    report = McuReport(
        cpu,
        gen.options.use_float,
        code,
        data,
        _measure(run, "workspace_bytes", cpu),
        _measure(run, "heap_bytes", cpu),
        example_text,
        flash,
        ram,
        _measure(runner.printed, "stack_bytes_max", cpu),
        _measure(runner.printed, "step_instructions_max", cpu),
        worst,
        tol,
        len(inputs),
        model_diff,
        model_tol,
        same and worst <= tol and model_diff <= model_tol,
    )
    _write_readme(gen, report)
    record_check(gen, "mcu", report.passed)
    return report


def _write_readme(gen: GeneratedCode, r: McuReport) -> None:
    """Append (or replace) the measured sizes in the folder's README."""
    readme = gen.folder / "README.md"
    text = readme.read_text(encoding="utf-8")
    head = "## Measured on a Cortex-M7"
    text = text.split(f"\n{head}")[0].rstrip("\n")
    precision = "float" if r.use_float else "double"
    text += (
        f"\n\n{head}\n\n"
        f"`make mcu` (`arm-none-eabi-gcc`, `-mcpu={r.cpu} -mthumb -mfloat-abi=hard "
        f"-mfpu=fpv5-d16 -Os`, {precision}), run on QEMU's MPS2-AN500 (`make qemu`):\n\n"
        "| flash: the step's code (solver included) | static data | RAM: the workspace struct "
        "| RAM: heap allocated by `init` | the example image |\n"
        "|---|---|---|---|---|\n"
        f"| {r.code_bytes} B | {r.static_data_bytes} B | {r.workspace_bytes} B | "
        f"{r.heap_bytes} B | "
        f"{r.example_text_bytes} B (with newlib's printf) |\n\n"
        "The step as a whole image (`cam_image_cm7.elf`: start-up, `cam_init`, `cam_step` and "
        "every library function they reach, libm and newlib's `malloc` included), and the "
        "worst step on the target (QEMU's instruction counting, `-icount shift=0`):\n\n"
        "| flash | RAM: static (workspace included) + heap + stack high-water | "
        "instructions, worst step |\n"
        "|---|---|---|\n"
        f"| {r.image_flash_bytes} B | {r.image_ram_bytes} + {r.heap_bytes} + "
        f"{r.stack_bytes_max} = {r.image_ram_bytes + r.heap_bytes + r.stack_bytes_max} B | "
        f"{r.step_instructions_max} (over {r.model_inputs} input sets) |\n\n"
        f"The emulated target printed the host's outputs to {r.max_rel_diff:.1e} (relative; "
        f"bound {r.tolerance:.0e}); `cam_check` there agreed with the model to "
        f"{r.max_abs_diff_model:.1e} on {r.model_inputs} input sets (random, flight extremes "
        f"and a recorded closed-loop run; bound {r.model_tolerance:.0e}): "
        f"{'passed' if r.passed else 'FAILED'}.\n"
    )
    write_text(readme, text)


__all__ = [
    "CPUS",
    "DOUBLE_TOLERANCE",
    "FLOAT_TOLERANCE",
    "PACKAGES",
    "TOOLS",
    "McuReport",
    "check_mcu",
    "mcu_tools_available",
    "require_mcu_target",
]
