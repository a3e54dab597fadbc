"""Calling a CasADi Function from a control loop without conversion overhead.

``Function.__call__`` converts every NumPy argument to a ``DM`` and back, which costs
70 to 90 microseconds for the allocation QP; :meth:`casadi.Function.buffer` evaluates on
caller-owned buffers in about 1. :class:`FastFunction` binds one contiguous buffer for all
inputs and one for all outputs once (each input and output a view into it), so that a call
is a copy per input, one evaluation and one copy of the outputs.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .exceptions import ConfigurationError, EvaluationError


def buffer_views(block: np.ndarray, fn: ca.Function, out: bool) -> list[np.ndarray]:
    """Views of ``block`` shaped as ``fn``'s inputs (or outputs): a column vector as 1-D, a
    matrix column-major (CasADi's storage order)."""
    views, start = [], 0
    n = fn.n_out() if out else fn.n_in()
    for i in range(n):
        rows, cols = fn.sparsity_out(i).shape if out else fn.sparsity_in(i).shape
        part = block[start : start + rows * cols]
        views.append(part if cols == 1 else part.reshape((rows, cols), order="F"))
        start += rows * cols
    return views


class FastFunction:
    """A CasADi Function evaluated on preallocated buffers (dense inputs and outputs).

    Args:
        fn: the Function; every input and output must be dense.

    Calling it with the inputs (arrays of the input shapes) returns the outputs as new
    arrays of the output shapes (a column vector comes back as a 1-D array). The control
    loops use the two halves, :meth:`load` (inputs in, no evaluation) and :meth:`run`,
    to check the loaded inputs in one pass (:meth:`inputs_finite`) in between.
    """

    def __init__(self, fn: ca.Function) -> None:
        self.fn = fn
        for i in range(fn.n_in()):
            if not fn.sparsity_in(i).is_dense():
                raise ConfigurationError(f"{fn.name()}: input {fn.name_in(i)} is not dense")
        for i in range(fn.n_out()):
            if not fn.sparsity_out(i).is_dense():
                raise ConfigurationError(f"{fn.name()}: output {fn.name_out(i)} is not dense")
        self._buf, self._eval = fn.buffer()
        self._arg = np.zeros(sum(fn.nnz_in(i) for i in range(fn.n_in())))
        self._res = np.zeros(sum(fn.nnz_out(i) for i in range(fn.n_out())))
        self._in = buffer_views(self._arg, fn, out=False)
        # CasADi's inline annotations ask for a size argument that its documentation (and
        # the implementation) make optional for a memoryview.
        for i, a in enumerate(self._in):
            self._buf.set_arg(i, memoryview(a.ravel(order="F")))  # type: ignore[call-arg, arg-type]
        for i, a in enumerate(buffer_views(self._res, fn, out=True)):
            self._buf.set_res(i, memoryview(a.ravel(order="F")))  # type: ignore[call-arg, arg-type]
        # Per output: its slice of the output buffer, and its shape where it is a matrix.
        self._slices, self._matrices, start = [], [], 0
        for i, v in enumerate(buffer_views(self._res, fn, out=True)):
            self._slices.append(slice(start, start + v.size))
            if v.ndim == 2:
                self._matrices.append((i, v.shape))
            start += v.size

    def load(self, *args: object) -> None:
        """Copy the inputs (in the Function's order) into the input buffer."""
        for view, arg in zip(self._in, args, strict=True):
            try:
                view[...] = arg  # the common case: an array of the input's shape
            except ValueError:  # a column as (n, 1), a flat matrix: CasADi's storage order
                view[...] = np.asarray(arg, dtype=float).reshape(view.shape, order="F")

    @property
    def inputs(self) -> list[np.ndarray]:
        """The input buffer's views, as last loaded (read them, do not keep them)."""
        return self._in

    def inputs_finite(self) -> bool:
        """Whether every loaded input is finite (one pass over the input buffer)."""
        return bool(np.isfinite(self._arg).all())

    def run(self) -> list[np.ndarray]:
        """Evaluate on the loaded inputs; the outputs as new arrays (views into one copy of
        the output buffer, so a later call does not change them).

        Raises:
            EvaluationError: the Function reported failure.
        """
        self._eval()
        if self._buf.ret() != 0:
            raise EvaluationError(f"{self.fn.name()} failed with return code {self._buf.ret()}")
        res = self._res.copy()
        outs = [res[part] for part in self._slices]
        for i, shape in self._matrices:
            outs[i] = outs[i].reshape(shape, order="F")
        return outs

    def __call__(self, *args: object) -> list[np.ndarray]:
        """Evaluate; inputs in the Function's order, outputs as new arrays."""
        self.load(*args)
        return self.run()

    def stats(self) -> dict[str, object]:
        """The Function's statistics from the last evaluation (e.g. a QP solver's status)."""
        return dict(self._buf.stats())


__all__ = ["FastFunction", "buffer_views"]
