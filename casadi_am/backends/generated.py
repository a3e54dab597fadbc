"""Generated-C QP backends (``c-qrqp``, ``c-osqp``, ``c-daqp``): CasADi's generated code for
the solver, compiled once per problem shape and loaded back with ``casadi.external``.

The compiled libraries are cached in ``$CASADI_AM_CACHE`` (default ``~/.cache/casadi-am``),
keyed by a hash of the CasADi version, the solver, the shape and the settings, so a second
process reuses them. Building needs ``gcc``; osqp and daqp link the static libraries that
CasADi's wheel ships.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from pathlib import Path
from typing import ClassVar

import casadi as ca
import numpy as np

from ..fastfn import FastFunction
from .base import Backend, Capabilities, QPProblem, Solution
from .casadi_conic import conic_arguments
from .settings import SolverSettings, solver_options

_LIBS: dict[str, str | None] = {
    "qrqp": None,
    "osqp": "libosqpstatic.a",
    "daqp": "libdaqpstat.a",
}


_LOADED: dict[str, FastFunction] = {}
"""One loaded solver (and one evaluation buffer) per compiled library, shared by every
backend instance: CasADi's generated osqp and daqp code has a single memory slot, and a
second checkout of it crashes."""


def cache_dir() -> Path:
    """Where compiled solvers are kept."""
    return Path(os.environ.get("CASADI_AM_CACHE", Path.home() / ".cache" / "casadi-am"))


def compiler_available(solver: str) -> bool:
    """Whether a generated ``solver`` can be built here."""
    if shutil.which("gcc") is None:
        return False
    lib = _LIBS[solver]
    return lib is None or (Path(ca.__file__).parent / lib).exists()


class GeneratedBackend(Backend):
    """A QP solver generated as C by CasADi and compiled."""

    solver: ClassVar[str] = ""
    package = "casadi"
    extra = ""

    def __init__(self, settings: SolverSettings | None = None) -> None:
        super().__init__(settings)
        self._fn: FastFunction | None = None
        self._shape: tuple[int, int] | None = None

    def reset(self) -> None:
        pass  # nothing to forget: warm starts come from the caller

    def _library(self, n: int, m: int) -> tuple[Path, str]:
        opts = solver_options(f"casadi-{self.solver}", self.settings)
        opts.pop("print_time", None)
        key = hashlib.sha256(
            repr((ca.CasadiMeta.version(), self.solver, n, m, sorted(opts.items()))).encode()
        ).hexdigest()[:16]
        name = f"cqp_{self.solver}_{key}"
        folder = cache_dir() / name
        lib = folder / f"lib{name}.so"
        if lib.exists():
            return lib, name
        folder.mkdir(parents=True, exist_ok=True)
        sp = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
        fn = ca.conic(name, self.solver, sp, opts)
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(fn)
        cg.generate(str(folder) + os.sep)
        root = Path(ca.__file__).parent
        cmd = [
            "gcc",
            "-O3",
            "-fPIC",
            "-shared",
            "-std=c99",
            "-o",
            str(lib) + ".tmp",
            str(folder / f"{name}.c"),
            f"-I{root / 'include'}",
        ]
        qp_lib = _LIBS[self.solver]
        if qp_lib is not None:
            cmd.append(str(root / qp_lib))
        cmd.append("-lm")
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            from ..exceptions import BackendError

            raise BackendError(f"building {self.name} failed: {proc.stderr[-1000:]}")
        os.replace(str(lib) + ".tmp", lib)  # complete or absent, even with two processes
        return lib, name

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        n, m = problem.n, problem.m
        if self._shape != (n, m):
            lib, name = self._library(n, m)
            if str(lib) not in _LOADED:
                _LOADED[str(lib)] = FastFunction(ca.external(name, str(lib)))
            self._fn = _LOADED[str(lib)]
            self._shape = (n, m)
        assert self._fn is not None
        x, _, lam_a, lam_x = self._fn(*conic_arguments(problem, x0, y0))
        # The generated code reports no status: a finite answer is accepted here, and
        # Backend.solve rejects one that violates its bounds.
        return Solution(
            x=x,
            found=bool(np.all(np.isfinite(x))),
            status="generated C",
            z=lam_x,
            y=lam_a if m else None,
        )


def _make(solver: str) -> type[GeneratedBackend]:
    return type(
        f"C{solver.capitalize()}Backend",
        (GeneratedBackend,),
        {
            "name": f"c-{solver}",
            "solver": solver,
            "capabilities": Capabilities(warm_start=True, duals=True, codegen=True),
            "silence_c_stdout": solver == "osqp",
            "__doc__": f"CasADi-generated C code for {solver}, compiled and loaded back.",
            "__module__": __name__,
        },
    )


GENERATED: dict[str, type[GeneratedBackend]] = {s: _make(s) for s in _LIBS}

__all__ = ["GENERATED", "GeneratedBackend", "cache_dir", "compiler_available"]
