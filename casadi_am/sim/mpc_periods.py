"""The generated MPC's control periods in C: measurement, the MPC's C step, plant.

The compiled loop runs the MPC through its generated step (``c-daqp``,
:class:`~casadi_am.controllers.mpc_generated.GeneratedMpcController`) with two compiled
Functions around it, ``mpc_c_meas`` and ``mpc_c_post``
(:func:`~casadi_am.sim.compiled_loop.generated_mpc_functions`). Called from Python, a period
was three calls and their buffer copies (about 35 us of Python per period, a quarter of a
study's MPC time). :data:`DRIVER` is C appended to the file of those two Functions: it runs
many periods, calling them by name and the step through the address its loaded library gives
(:meth:`~casadi_am.native.build.CompiledStep.c_handles`), so that Python is called once per
chunk. It does what the Python loop did, in the same order: the same numbers to the bit.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..exceptions import CodegenError, SimulationDivergedError
from ..native.build import CompiledStep

DRIVER = r"""
/* casadi_am.sim.mpc_periods: n MPC periods, measurement, the MPC's C step, plant. */
#include <stdlib.h>
typedef int (*cam_mpc_step_fn)(void *ws, const casadi_real *const *in,
                               casadi_real *const *out);

static casadi_real *cam_work(casadi_int n_arg, casadi_int n_res, casadi_int n_iw,
                             casadi_int n_w, const casadi_real ***arg, casadi_real ***res,
                             casadi_int **iw) {
  casadi_real *w = (casadi_real *)malloc(sizeof(casadi_real) * (size_t)(n_w + 1));
  *arg = (const casadi_real **)malloc(sizeof(casadi_real *) * (size_t)(n_arg + 1));
  *res = (casadi_real **)malloc(sizeof(casadi_real *) * (size_t)(n_res + 1));
  *iw = (casadi_int *)malloc(sizeof(casadi_int) * (size_t)(n_iw + 1));
  return w;
}

/* Periods k0 .. n-1 of one run; returns 0 when all ran, k + 1 after the period k whose plant
   state became non-finite (xa holds it), or -1 on an internal error (a Function's or the
   step's failure, no memory). noise: 21 per period, wind 3, rec
   n_rec. xa (n_xa) is the loop's state, updated in place; its entries nx .. nx + 11 are the
   reference state s_d and the previous command. */
CASADI_SYMBOL_EXPORT int cam_mpc_periods(
    int k0, int n, int nx, int n_xa, int n_rec, casadi_real *xa, const casadi_real *t,
    const casadi_real *noise, const casadi_real *wind, const casadi_real *par,
    const casadi_real *target, cam_mpc_step_fn step, void *ws, casadi_real *const *out,
    int i_sdot, int i_status, casadi_real *rec) {
  casadi_int a1, r1, i1, w1, a2, r2, i2, w2;
  const casadi_real **marg, **parg;
  casadi_real **mres, **pres, *mw, *pw, *next;
  casadi_int *miw, *piw;
  casadi_real R[9], omega[3], p_B[3], p_E[3], fallback, relaxed[6] = {0};
  int k, i, done = -1;
  if (mpc_c_meas_work(&a1, &r1, &i1, &w1) || mpc_c_post_work(&a2, &r2, &i2, &w2)) return -1;
  mw = cam_work(a1, r1, i1, w1, &marg, &mres, &miw);
  pw = cam_work(a2, r2, i2, w2, &parg, &pres, &piw);
  next = (casadi_real *)malloc(sizeof(casadi_real) * (size_t)n_xa);
  if (!mw || !marg || !mres || !miw || !pw || !parg || !pres || !piw || !next) goto end;
  for (k = k0; k < n; ++k) {
    const casadi_real *in[7];
    int status;
    marg[0] = xa;
    marg[1] = t + k;
    marg[2] = noise + 21 * k;
    mres[0] = R;
    mres[1] = omega;
    mres[2] = p_B;
    mres[3] = p_E;
    if (mpc_c_meas(marg, mres, miw, mw, 0)) goto end;
    in[0] = R;
    in[1] = omega;
    in[2] = p_B;
    in[3] = p_E;
    in[4] = target;
    in[5] = xa + nx;
    in[6] = xa + nx + 6;
    if (step(ws, in, out) < 0) goto end;
    status = (int)out[i_status][0];
    fallback = status == 2 ? 1.0 : 0.0;
    parg[0] = xa;
    parg[1] = t + k;
    parg[2] = noise + 21 * k;
    parg[3] = wind + 3 * k;
    parg[4] = par;
    parg[5] = out[i_sdot];
    parg[6] = &fallback;
    parg[7] = relaxed;
    pres[0] = next;
    pres[1] = rec + (size_t)n_rec * (size_t)k;
    if (mpc_c_post(parg, pres, piw, pw, 0)) goto end;
    for (i = 0; i < n_xa; ++i) xa[i] = next[i];
    for (i = 0; i < nx; ++i)
      if (!isfinite(xa[i])) {
        done = k + 1;
        goto end;
      }
  }
  done = 0;
end:
  free(mw);
  free(marg);
  free(mres);
  free(miw);
  free(pw);
  free(parg);
  free(pres);
  free(piw);
  free(next);
  return done;
}
"""
"""The C of :class:`MpcPeriods`, appended to the file of ``mpc_c_meas`` and ``mpc_c_post``."""

_DOUBLES = ctypes.POINTER(ctypes.c_double)


class MpcPeriods:
    """The periods of one generated-MPC loop library (built with :data:`DRIVER`).

    Args:
        library: the loop library (:func:`~casadi_am.compiled.compile_library` of
            ``mpc_c_meas`` and ``mpc_c_post`` with ``extra_source=DRIVER``).
        nx: the plant state's size (the loop state's first entries).
        n_rec: the size of a period's record.
    """

    def __init__(self, library: Path, nx: int, n_rec: int) -> None:
        self._fn = ctypes.CDLL(str(library))["cam_mpc_periods"]
        self._fn.restype = ctypes.c_int
        self.nx, self.n_rec = nx, n_rec

    def run(
        self,
        step: CompiledStep,
        xa: np.ndarray,
        times: np.ndarray,
        noise: np.ndarray,
        winds: np.ndarray,
        par: np.ndarray,
        target: np.ndarray,
        rec_all: np.ndarray,
        progress: Callable[[float], None] | None = None,
        chunk: int = 100,
    ) -> np.ndarray:
        """Run every period; returns the final loop state.

        Args:
            step: the controller's loaded step (its own workspace and warm start).
            xa: (n_xa,) the loop state at the first period.
            times: (n,) the periods' times [s]; noise (21, n), winds (n, 3) [m/s], par the
                task's parameters, target (3,) [m].
            rec_all: (n_rec, n) filled with each period's record.
            progress: called with the simulated time after each ``chunk`` periods.

        Raises:
            SimulationDivergedError: the plant state became non-finite.
            CodegenError: a Function or the step reported an internal error.
        """
        n = times.size
        names = step.output_names
        fn_addr, ws_addr, out = step.c_handles()
        state = np.ascontiguousarray(xa, dtype=float).copy()
        t = np.ascontiguousarray(times, dtype=float)
        draws = np.ascontiguousarray(noise.T, dtype=float)  # 21 per period, contiguous
        wind = np.ascontiguousarray(winds, dtype=float)
        par_c = np.ascontiguousarray(par, dtype=float)
        target_c = np.ascontiguousarray(target, dtype=float)
        rec = np.empty((n, self.n_rec))
        step_fn = ctypes.c_void_p(fn_addr)
        k = 0
        while k < n:
            stop = min(n, k + chunk)
            done = self._fn(
                ctypes.c_int(k),
                ctypes.c_int(stop),
                ctypes.c_int(self.nx),
                ctypes.c_int(state.size),
                ctypes.c_int(self.n_rec),
                state.ctypes.data_as(_DOUBLES),
                t.ctypes.data_as(_DOUBLES),
                draws.ctypes.data_as(_DOUBLES),
                wind.ctypes.data_as(_DOUBLES),
                par_c.ctypes.data_as(_DOUBLES),
                target_c.ctypes.data_as(_DOUBLES),
                step_fn,
                ctypes.c_void_p(ws_addr),
                out,
                ctypes.c_int(names.index("sdot")),
                ctypes.c_int(names.index("status")),
                rec.ctypes.data_as(_DOUBLES),
            )
            if done < 0:
                raise CodegenError("the generated MPC's periods reported an internal error")
            if done > 0:
                raise SimulationDivergedError(
                    f"the plant state became non-finite at t = {times[done - 1]:.3f} s"
                )
            k = stop
            if progress is not None:
                progress(times[k - 1])
        rec_all[:, :] = rec.T
        return state


__all__ = ["DRIVER", "MpcPeriods"]
