"""Building a generated folder and loading its step back into Python.

:func:`build` runs the folder's ``make`` with this environment's CasADi; :func:`load` opens
the built library through ``ctypes`` as a :class:`CompiledStep` with its own workspace. The
compiled loop, the generated MPC controller and ``casadi-am codegen`` all build and load so.
"""

from __future__ import annotations

import ctypes
import itertools
import shutil
import subprocess
from typing import Any

import numpy as np

from ..exceptions import CodegenError
from ..fastfn import buffer_views
from .options import GeneratedCode, casadi_root


def run_tool(
    cmd: list[str], cwd: Any, what: str, timeout: float = 600, ok_codes: tuple[int, ...] = (0,)
) -> str:
    try:
        proc = subprocess.run(
            cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False
        )
    except (OSError, subprocess.TimeoutExpired) as err:
        raise CodegenError(f"{what}: could not run {' '.join(cmd)}: {err}") from err
    if proc.returncode not in ok_codes:
        raise CodegenError(
            f"{what} failed (exit {proc.returncode}): {' '.join(cmd)}\n{proc.stdout[-2000:]}"
            f"\n{proc.stderr[-2000:]}"
        )
    return proc.stdout


def build(gen: GeneratedCode, targets: tuple[str, ...] = ("all",), timeout: float = 600) -> str:
    """Run ``make`` in the folder (strict flags: ``-std=c99 -Wall -Wextra -Werror -pedantic``);
    returns what it printed.

    Raises:
        CodegenError: no C compiler or ``make``, or the build failed (with its output).
    """
    if shutil.which("make") is None or shutil.which("gcc") is None:
        raise CodegenError("building generated code needs gcc and make on the PATH")
    # This environment's casadi, given on the command line: the folder itself names none.
    cmd = ["make", "-s", f"CASADI_ROOT={casadi_root()}", *targets]
    return run_tool(cmd, gen.folder, "make", timeout=timeout)


class CompiledStep:
    """The compiled step called in-process through ``ctypes``, with its own workspace.

    ``step(*inputs)`` takes the inputs in the order of ``gen.function`` and returns the
    outputs as arrays; successive calls share the solver's warm start, as the C loop does.
    Double precision only (``run_compiled`` covers float builds). Several instances are
    independent.
    """

    def __init__(self, gen: GeneratedCode) -> None:
        if gen.options.use_float:
            raise CodegenError("a float build cannot be called as double; use run_compiled()")
        if not gen.library.exists():
            build(gen)
        self._fn = gen.function
        self._lib = ctypes.CDLL(str(gen.library))
        name = gen.options.name
        self._lib[f"{name}_workspace_size"].restype = ctypes.c_size_t
        size = int(self._lib[f"{name}_workspace_size"]())
        self._ws: ctypes.Array[ctypes.c_char] | None = ctypes.create_string_buffer(size)
        self._step = self._lib[f"{name}_step"]
        self._free = self._lib[f"{name}_free"]
        self._init = self._lib[f"{name}_init"]
        self._name = name
        self.reset()
        fn = self._fn
        # One block per side, an input's or output's view into it (see casadi_am.fastfn):
        # a call is a copy per input, the C step, and one copy of the outputs.
        self._arg = np.zeros(sum(fn.nnz_in(i) for i in range(fn.n_in())))
        self._res = np.zeros(sum(fn.nnz_out(i) for i in range(fn.n_out())))
        self._in = buffer_views(self._arg, fn, out=False)
        ptr = ctypes.POINTER(ctypes.c_double)
        in_parts = [v.ravel(order="F") for v in self._in]
        out_parts = [v.ravel(order="F") for v in buffer_views(self._res, fn, out=True)]
        self._in_ptr = (ptr * fn.n_in())(*(a.ctypes.data_as(ptr) for a in in_parts))
        self._out_ptr = (ptr * fn.n_out())(*(a.ctypes.data_as(ptr) for a in out_parts))
        bounds = np.cumsum([0] + [a.size for a in out_parts])
        self._slices = [slice(a, b) for a, b in itertools.pairwise(bounds)]

    def reset(self) -> None:
        """Set the workspace up afresh (``<name>_init``): the next call starts cold, as the
        first did.

        Raises:
            CodegenError: the solver's set-up failed.
        """
        assert self._ws is not None
        if self._init(self._ws) != 0:  # init releases what an earlier init set up
            raise CodegenError(f"{self._name}_init failed (the QP solver's set-up)")

    def c_handles(self) -> tuple[int, int, Any]:
        """For a C caller in this process (the compiled loop's MPC periods,
        :mod:`casadi_am.sim.mpc_periods`): the addresses of the step function and of this
        instance's workspace, and its array of output pointers (this instance's own output
        buffers). Valid while the instance lives."""
        assert self._ws is not None
        step = ctypes.cast(self._step, ctypes.c_void_p).value
        return int(step or 0), ctypes.addressof(self._ws), self._out_ptr

    @property
    def output_names(self) -> list[str]:
        """The outputs' names, in the order :meth:`__call__` returns them."""
        return list(self._fn.name_out())

    def __call__(self, *inputs: np.ndarray) -> list[np.ndarray]:
        """The outputs (flat, column-major) for ``inputs`` (arrays of the input shapes, or
        flat in CasADi's order)."""
        for view, value in zip(self._in, inputs, strict=True):
            try:
                view[...] = value
            except ValueError:  # flat, or a column as (n, 1)
                view[...] = np.asarray(value, dtype=float).reshape(view.shape, order="F")
        if self._step(self._ws, self._in_ptr, self._out_ptr) < 0:
            raise CodegenError("the compiled step reported an internal error")
        res = self._res.copy()
        return [res[part] for part in self._slices]

    def __del__(self) -> None:
        if getattr(self, "_ws", None) is not None:
            self._free(self._ws)
            self._ws = None


def load(gen: GeneratedCode) -> CompiledStep:
    """The compiled step, callable from Python (see :class:`CompiledStep`)."""
    return CompiledStep(gen)


__all__ = ["CompiledStep", "build", "load", "run_tool"]
