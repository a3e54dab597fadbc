"""Generated-C QP backends (``c-qrqp``, ``c-osqp``, ``c-daqp``), compiled once and loaded back.

``c-qrqp`` is CasADi's generated qrqp for the problem's shape, loaded with
``casadi.external`` (self-contained and stateless). ``c-osqp`` and ``c-daqp`` are the
hand-written solver adapters of the generated steps (``codegen/cam_qp_<solver>.c``, linked
with the static libraries CasADi's wheel ships), called through ``ctypes``: each backend
instance owns its adapter workspace, set up once per problem shape and then updated and warm
started every call, exactly as the generated C step does; instances are independent.

The compiled libraries are cached in ``$CASADI_AM_CACHE`` (default ``~/.cache/casadi-am``),
keyed by a hash of the CasADi version, the solver, the sources and the settings, so a second
process reuses them. Building needs ``gcc``.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import re
import subprocess
from importlib import resources
from pathlib import Path
from typing import ClassVar

import casadi as ca
import numpy as np

from ..compiled import cache_entry
from ..compiled import compiler_available as gcc_available
from ..exceptions import BackendError, BackendNotInstalledError
from ..fastfn import FastFunction
from .base import Backend, Capabilities, QPProblem, Solution
from .casadi_conic import conic_arguments
from .settings import SolverSettings, daqp_primal_tolerance, solver_options

QP_LIBRARIES: dict[str, str] = {"osqp": "libosqpstatic.a", "daqp": "libdaqpstat.a"}
"""The static libraries of CasADi's wheel that generated osqp and daqp code links."""
_SOLVERS = ("qrqp", *QP_LIBRARIES)

_QRQP: dict[str, FastFunction] = {}
"""One loaded qrqp (and evaluation buffer) per compiled library: it keeps no state between
calls, so backend instances can share it."""


def compiler_available(solver: str) -> bool:
    """Whether a generated ``solver`` can be built here (gcc, and the solver's library from
    CasADi's wheel)."""
    if not gcc_available():
        return False
    lib = QP_LIBRARIES.get(solver)
    return lib is None or (Path(ca.__file__).parent / lib).exists()


STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
"""The generated folders' strict flags, used for the hand-written adapters here too."""


def _compile(folder: Path, lib: Path, sources: list[Path], what: str, strict: bool = False) -> None:
    root = Path(ca.__file__).parent
    flags = STRICT_FLAGS if strict else ("-std=c99",)
    cmd = ["gcc", "-O3", "-fPIC", "-shared", *flags, f"-I{folder}", f"-I{root / 'include'}"]
    cmd += ["-o", str(lib), *map(str, sources)]
    solver_lib = QP_LIBRARIES.get(what)
    if solver_lib is not None:
        cmd.append(str(root / solver_lib))
    cmd.append("-lm")
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise BackendError(f"building c-{what} failed: {proc.stderr[-1000:]}")


_DEFINITION = re.compile(r"^([A-Za-z_][^;{}()]*\(([^()]*)\)) \{$", re.MULTILINE)


def mark_unused_parameters(path: Path) -> None:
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
        raise BackendError(f"{path}: found no function definitions to adapt")
    path.write_text(text, encoding="utf-8")


def qrqp_library(n: int, m: int, settings: SolverSettings) -> tuple[Path, str]:
    """CasADi's generated qrqp for ``n`` variables and ``m`` rows, compiled (cached) with the
    strict flags, its unused parameters marked as in the generated folders."""
    opts = solver_options("casadi-qrqp", settings)
    opts.pop("print_time", None)
    key = hashlib.sha256(
        repr((ca.CasadiMeta.version(), "qrqp", n, m, STRICT_FLAGS, sorted(opts.items()))).encode()
    ).hexdigest()[:16]
    name = f"cqp_qrqp_{key}"
    lib_name = f"lib{name}.so"

    def build(folder: Path) -> None:
        sp = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(ca.conic(name, "qrqp", sp, opts))
        cg.generate(str(folder) + os.sep)
        mark_unused_parameters(folder / f"{name}.c")
        _compile(folder, folder / lib_name, [folder / f"{name}.c"], "qrqp", strict=True)

    return cache_entry(name, build, (lib_name,)) / lib_name, name


def adapter_library(solver: str) -> Path:
    """The hand-written adapter ``cam_qp_<solver>.c`` compiled alone (cached)."""
    src = resources.files("casadi_am.codegen_c")
    files = ("cam_qp.h", f"cam_qp_{solver}.h", f"cam_qp_{solver}.c")
    texts = {f: src.joinpath(f).read_text(encoding="utf-8") for f in files}
    key = hashlib.sha256(
        repr((ca.CasadiMeta.version(), solver, STRICT_FLAGS, sorted(texts.items()))).encode()
    ).hexdigest()[:16]
    lib_name = f"libcam_qp_{solver}.so"

    def build(folder: Path) -> None:
        for f, text in texts.items():
            (folder / f).write_text(text, encoding="utf-8")
        (folder / "cam_config.h").write_text(
            "/* The adapter built alone, for casadi-am's c-* backends: no prefix. */\n",
            encoding="utf-8",
        )
        _compile(folder, folder / lib_name, [folder / f"cam_qp_{solver}.c"], solver, strict=True)

    return cache_entry(f"cam_qp_{solver}_{key}", build, (lib_name,)) / lib_name


class GeneratedBackend(Backend):
    """A QP solver in generated or hand-written C, compiled and loaded back."""

    solver: ClassVar[str] = ""
    package = "casadi"
    extra = ""

    @classmethod
    def available(cls) -> bool:
        return compiler_available(cls.solver)

    @classmethod
    def not_installed(cls) -> BackendNotInstalledError:
        return BackendNotInstalledError(
            cls.name, "gcc", "", "a C compiler on the PATH (Debian: apt-get install gcc)"
        )

    def __init__(self, settings: SolverSettings | None = None) -> None:
        super().__init__(settings)
        self._shape: tuple[int, int] | None = None
        self._qrqp: FastFunction | None = None
        self._lib: ctypes.CDLL | None = None
        self._ws: ctypes.Array[ctypes.c_char] | None = None
        self._buffers: list[np.ndarray] | None = None
        self._pointers: list[ctypes.c_void_p] = []

    def reset(self) -> None:
        """Forget the set-up solver and its warm start."""
        self._release()
        self._shape = None

    def _release(self) -> None:
        if self._lib is not None and self._ws is not None:
            self._lib.cam_qp_free(self._ws)
        self._ws = None

    def __del__(self) -> None:
        self._release()

    def _setup(self, n: int, m: int) -> None:
        self._release()
        if self.solver == "qrqp":
            lib, name = qrqp_library(n, m, self.settings)
            if str(lib) not in _QRQP:
                _QRQP[str(lib)] = FastFunction(ca.external(name, str(lib)))
            self._qrqp = _QRQP[str(lib)]
        else:
            self._lib = ctypes.CDLL(str(adapter_library(self.solver)))
            self._lib.cam_qp_size.restype = ctypes.c_size_t
            self._lib.cam_qp_init.argtypes = [
                ctypes.c_void_p,
                ctypes.c_int,
                ctypes.c_int,
                ctypes.c_double,
            ]
            self._lib.cam_qp_solve.argtypes = [ctypes.c_void_p] * 11
            self._ws = ctypes.create_string_buffer(int(self._lib.cam_qp_size()))
            # H, g, A, lbA, ubA, lb, ub, x, z, y: kept, so a solve only copies numbers in.
            # At least one element each, so that every pointer is a real one even when m = 0.
            shapes = ((n, n), n, (n, max(m, 1)), m, m, n, n, n, n, m)
            self._buffers = [np.zeros(np.maximum(shape, 1)) for shape in shapes]
            self._pointers = [ctypes.c_void_p(b.ctypes.data) for b in self._buffers]
            tol = self.settings.tolerance
            if self.solver == "daqp":  # the Python and CasADi DAQP backends' rule
                tol = daqp_primal_tolerance(tol)
            flag = self._lib.cam_qp_init(self._ws, n, m, tol)
            if flag != 0:
                self._ws = None
                raise BackendError(f"{self.name}: solver set-up failed (code {flag})")
            self.setups += 1
        self._shape = (n, m)

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        n, m = problem.n, problem.m
        if self._shape != (n, m):
            self._setup(n, m)
        if self.solver == "qrqp":
            assert self._qrqp is not None
            try:
                x, _, lam_a, lam_x = self._qrqp(*conic_arguments(problem, x0, y0))
            except RuntimeError as err:  # the generated code's nonzero return: not converged
                return Solution(x=np.full(n, np.nan), found=False, status=str(err))
            # Otherwise the generated qrqp reports no status: a finite answer is accepted
            # here, and Backend.solve rejects one that violates its bounds.
            found = bool(np.all(np.isfinite(x)))
            return Solution(x=x, found=found, status="generated C", z=lam_x, y=lam_a if m else None)
        assert self._lib is not None and self._ws is not None and self._buffers is not None
        # Warm starts are the adapter's own (the previous solve), as in the generated step.
        H, g, A, lbA, ubA, lb, ub, x, z, y = self._buffers
        np.copyto(H, problem.H.T)  # H is column-major (Fortran) in the adapter: H.T, C order
        np.copyto(g, problem.g)
        np.copyto(lb, problem.lb)
        np.copyto(ub, problem.ub)
        if m:
            assert problem.A is not None and problem.l is not None and problem.u is not None
            np.copyto(A, problem.A.T)
            np.copyto(lbA, problem.l)
            np.copyto(ubA, problem.u)
        flag = self._lib.cam_qp_solve(self._ws, *self._pointers)
        return Solution(
            x=x.copy(),
            found=flag == 0 and bool(np.all(np.isfinite(x))),
            status="solved" if flag == 0 else f"adapter code {flag}",
            iterations=int(self._lib.cam_qp_iterations(self._ws)),
            z=z.copy(),
            y=y[:m].copy() if m else None,
        )


def _make(solver: str) -> type[GeneratedBackend]:
    how = (
        "CasADi-generated C code for qrqp"
        if solver == "qrqp"
        else f"the generated steps' C adapter for {solver}"
    )
    return type(
        f"C{solver.capitalize()}Backend",
        (GeneratedBackend,),
        {
            "name": f"c-{solver}",
            "solver": solver,
            # The persistent adapters (daqp, osqp) hot start from their own previous working
            # set or iterate and ignore a given x0: that is ``persistent``, not ``warm_start``.
            "capabilities": Capabilities(
                warm_start=solver == "qrqp", duals=True, codegen=True, persistent=solver != "qrqp"
            ),
            "__doc__": f"{how}, compiled and loaded back.",
            "__module__": __name__,
        },
    )


GENERATED: dict[str, type[GeneratedBackend]] = {s: _make(s) for s in _SOLVERS}

__all__ = [
    "GENERATED",
    "QP_LIBRARIES",
    "GeneratedBackend",
    "adapter_library",
    "compiler_available",
    "qrqp_library",
]
