r"""The closed loop as generated C: for the preset method and CLIK a whole control period in
one Function; for the MPC the period around its QP solve (:func:`mpc_functions`), or around
its generated C step (:func:`generated_mpc_functions`, what the studies' compiled path runs).

``<method>_period`` composes, symbolically, exactly the Functions the Python path evaluates
one by one: ``plant_outputs`` (the true state), the measurement noise, the method's law
(``preset_law``, or CLIK's filtered proportional-derivative law), ``allocation_qp`` (the QP
data), the QP solve (DAQP, the Python path's default, through CasADi's ``conic`` linked with
the DAQP library CasADi's wheel ships, exact at tolerance 1e-10; CasADi's generated ``qrqp``
where that library is missing, which fails on a few hard problems that DAQP solves) with the
allocator's acceptance check and its fallback ``clip(-H^{-1} g, lb, ub)``,
``reference_update`` (the effector-centric update and the Delta inverse kinematics), the
four-bar servo map, and ``plant_step``. ``mapaccum`` folds it over a chunk of periods; the
chunk and the single period are compiled together
(:mod:`casadi_am.compiled`), so a run is a few calls into C with the noise and the wind
drawn beforehand from the same generator, in the same order, as the Python path.

What the compiled loop does not do: call a per-period Python hook (``on_step``), raise on a
bad measurement (the plant's are finite by construction; a non-finite plant state still
raises :class:`~casadi_am.exceptions.SimulationDivergedError`, checked after each chunk), or
time the QP per period (``solve_time`` is NaN). Everything the Python path records, the
``Delta`` decomposition included, is recorded.

Accumulated state ``xa`` = plant state (29), the law's state (preset: ``z_int`` and the
observer of ``Delta``, 9; CLIK:
the previous error and the filtered error rate, 6), ``s`` (6), ``sdot_prev`` (6), and with a
measurement latency of ``L`` periods the last ``L`` measurements (21 each: ``p_E``, ``p_B``,
``R_B``, ``omega``, ``q``). Per-period inputs: ``t`` [s], the noise row (7 x 3, the order of
:meth:`Simulator.draw_noise`), the wind (3) [m/s]. Constant: the task's parameters by name
(:data:`~casadi_am.controllers.compiled_form.TASK_PARAMETERS`: ``p_O``, ``pdot_O``, for the
preset method ``e0``, ``b``, ``c``, ``decay``, the unmodelled payload [kg] and the true
vehicle's parameters).

The loop asks the controller only what :mod:`casadi_am.controllers.compiled_form` names: how
it compiles (``compiled_form``), its law (``compiled_law``), the state that law carries, its
task's parameters, and a fingerprint (the cache key of :meth:`Simulator.run_compiled`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import casadi as ca
import numpy as np

from ..allocation.allocator import ReferenceAllocator
from ..allocation.update import UPDATE_OUTPUTS
from ..backends.base import QPProblem
from ..backends.generated import QP_LIBRARIES, compiler_available
from ..compiled import compile_functions, compile_library
from ..controllers.allocated import AllocatedController
from ..controllers.base import Controller, Task
from ..controllers.compiled_form import TASK_PARAMETERS
from ..controllers.mpc import MpcController
from ..controllers.mpc_generated import GeneratedMpcController
from ..exceptions import ConfigurationError, SimulationDivergedError
from ..fastfn import FastFunction
from ..native.steps import QP_TOLERANCE
from .casadi_plant import CasadiPlant
from .dispersion import vehicle_parameters
from .loop_host import LoopHost
from .mpc_periods import DRIVER, MpcPeriods
from .plant import NX, X_P, X_T
from .recording import Recorder, SimulationResult

NM = 21
"""Size of one buffered measurement."""
CHUNK = 100
"""Periods per call into C."""

# The recorded quantities, in the order of the period's ``rec`` output, with their sizes.
RECORD = (
    ("p_E", 3),
    ("p_B_meas", 3),
    ("p_B", 3),
    ("R_B", 9),
    ("q", 3),
    ("alpha", 3),
    ("pdot_Ed", 3),
    ("p_B_d", 3),
    ("q_d", 3),
    ("sdot", 6),
    ("plan", 3),
    ("unclipped", 3),
    ("reference", 3),
    ("resolved", 1),
    ("fallback", 1),
    ("thrust", 4),
    ("delta_hat", 3),
    ("z_sigma", 6),
)
_SLICES = {}
_i = 0
for _name, _n in RECORD:
    _SLICES[_name] = slice(_i, _i + _n)
    _i += _n
NREC = _i


def loop_solver() -> str:
    """The QP solver of the compiled loop: ``daqp`` where CasADi's wheel has its library,
    else ``qrqp``."""
    return "daqp" if compiler_available("daqp") else "qrqp"


def generated_mpc_functions(
    sim: LoopHost, al: ReferenceAllocator
) -> tuple[ca.Function, ca.Function]:
    """The period of the MPC through its generated C step (``backend = "c-daqp"``), in two
    Functions around that step:

    - ``mpc_c_meas(xa, t, noise) -> (R_B, omega, p_B, p_E)``: the controller's measurement;
    - ``mpc_c_post``: as :func:`mpc_functions`' ``mpc_post``.
    """
    v = _symbols(sim, 0)
    p_E_m, p_B_m, R, omega_m, _ = v.used
    meas = ca.Function(
        "mpc_c_meas",
        [v.xa, v.t, v.noise],
        [R, omega_m, p_B_m, p_E_m],
        ["xa", "t", "noise"],
        ["R_B", "omega", "p_B", "p_E"],
    )
    return meas, _post_function(sim, al, v, "mpc_c_post")


def _post_function(sim: LoopHost, al: ReferenceAllocator, v: _Symbols, name: str) -> ca.Function:
    """``name(xa, t, noise, wind, task, sdot, fallback, relaxed) -> (xa_next, rec)``: a
    command's reference update, servo map and plant step."""
    _, p_B_m, R, omega_m, _ = v.used
    sdot, fallback, relaxed = ca.MX.sym("sdot", 6), ca.MX.sym("fallback"), ca.MX.sym("relaxed", 6)
    pdot_Ed = ca.mtimes(sim.robot.jacobian_function(R), sdot)
    update = tuple(al.update_function(v.s, sdot, p_B_m, R, omega_m))
    xa_next, rec = _finish(
        sim, al, v, sdot, update, fallback, ca.mmax(relaxed) > 0, pdot_Ed, ca.DM.nan(3),
        ca.MX(0, 1), ca.DM.zeros(3), ca.DM.nan(6),
    )  # fmt: skip
    return ca.Function(
        name,
        [v.xa, v.t, v.noise, v.wind, v.par, sdot, fallback, relaxed],
        [xa_next, rec],
        ["xa", "t", "noise", "wind", "task", "sdot", "fallback", "relaxed"],
        ["xa_next", "rec"],
    )


def supports_compiled_loop(controller: Controller) -> bool:
    """Whether ``controller``'s whole period can run as generated C: the preset method and
    CLIK on the DAQP backend (the loop's solver; with another backend, or for the MPC, the
    controller runs in Python on the compiled plant).

    The MPC's period is compiled around its QP solve (:func:`mpc_functions`), which stays
    in Python with the MPC's own backend: its period compiled whole, with CasADi's DAQP
    ``conic``, ran at a real-time factor of 5 against 11 in Python (the N = 20 condensed QP,
    static point, measured in this project): the plugin updates a kept DAQP workspace,
    and DAQP's one-shot set-up (the package's) skips most of its work on QPs whose
    unconstrained minimiser is feasible, which an update does not. With the ``c-daqp``
    backend the MPC is its generated C step
    (:class:`~casadi_am.controllers.mpc_generated.GeneratedMpcController`), called between
    two compiled pieces (:func:`generated_mpc_functions`): 5 to 6 times the Python MPC's
    speed, and what :func:`~casadi_am.sim.runner.run_scenario` (so every study) takes on the
    compiled path for the MPC on DAQP.
    """
    form = controller.compiled_form
    if form == "law":
        al = cast(AllocatedController, controller).allocator
        return al.backend.name == loop_solver() == "daqp"
    return form in ("mpc", "mpc-c")


@dataclass
class _Symbols:
    """The inputs of a compiled period and what every method computes from them first: the
    true state, and the controller's (possibly delayed) measurement."""

    xa: ca.MX
    t: ca.MX
    noise: ca.MX
    wind: ca.MX
    par: ca.MX
    na: int
    x: ca.MX
    law_state: ca.MX
    s: ca.MX
    sdot_prev: ca.MX
    d: list[ca.MX]
    true: tuple[ca.MX, ...]  # p_E, p_B, R_B, q
    used: tuple[ca.MX, ...]  # the measured p_E, p_B, R_B, omega, q
    buffer: ca.MX


def _symbols(sim: LoopHost, n_law: int) -> _Symbols:
    plant = sim.plant
    if not isinstance(plant, CasadiPlant):
        raise ConfigurationError(
            f"the compiled loop runs on the casadi plant, not on {plant.name!r}; run without "
            "--compiled on that plant"
        )
    lat = sim.settings.latency
    na = NX + n_law + 12
    xa, t = ca.MX.sym("xa", na + NM * lat), ca.MX.sym("t")
    noise, wind = ca.MX.sym("noise", 21), ca.MX.sym("wind", 3)
    par = ca.MX.sym("task", TASK_PARAMETERS.size)
    x = xa[:NX]
    d = [noise[3 * i : 3 * i + 3] for i in range(7)]
    p_E, _, R_true, q, omega = plant.compiled_parts()[1](x)
    p_B = x[X_P]
    now = ca.vertcat(
        p_E + d[0], p_B + d[1], ca.vec(R_true), omega + ca.mtimes(R_true, d[2]), q + d[3]
    )
    # The controller's measurement: this period's, or the oldest of the buffer.
    used = xa[na : na + NM] if lat else now
    buffer = ca.vertcat(xa[na + NM :], now) if lat else ca.MX(0, 1)
    meas = (used[0:3], used[3:6], ca.reshape(used[6:15], 3, 3), used[15:18], used[18:21])
    return _Symbols(
        xa,
        t,
        noise,
        wind,
        par,
        na,
        x,
        xa[NX : NX + n_law],
        xa[NX + n_law : na - 6],
        xa[na - 6 : na],
        d,
        (p_E, p_B, R_true, q),
        meas,
        buffer,
    )


def _plant_library(sim: LoopHost) -> tuple[Path]:
    """The compiled plant's library, which every loop's library calls and links (the plant is
    most of a period's source: generated into each loop, it made each build about 8 s)."""
    plant = sim.plant
    assert isinstance(plant, CasadiPlant)
    return (plant.compiled_parts()[2],)


def _finish(
    sim: LoopHost,
    al: ReferenceAllocator,
    v: _Symbols,
    sdot: ca.MX,
    update: tuple[ca.MX, ...],
    failed: ca.MX,
    resolved_any: ca.MX,
    pdot_Ed: ca.MX,
    alpha: Any,
    law_next: ca.MX,
    delta_hat: Any,
    z_sigma: Any,
) -> tuple[ca.MX, ca.MX]:
    """``(xa_next, rec)`` from the period's command ``sdot`` and its reference update
    (``update``: ``reference_update``'s outputs): the servo map and the plant step (the tail
    every method shares); ``delta_hat`` the law's estimate of ``Delta`` (zeros without one),
    ``z_sigma`` its own ``z`` and ``sigma`` (NaN without them)."""
    plant = sim.plant
    assert isinstance(plant, CasadiPlant)
    s_next, p_B_d, plan, unclipped, arm_ref, q_d = update
    p_B_m = v.used[1]
    theta = sim.robot.arm.servo_functions[1](q_d)[0]
    d = v.d
    u = ca.vertcat(
        p_B_d,
        sdot[:3],
        (sdot[:3] - v.sdot_prev[:3]) / al.dt,
        sim.settings.yaw,
        theta,
        v.wind,
        d[4],
        d[5],
        d[6],
        TASK_PARAMETERS.split(v.par)["payload"],
        TASK_PARAMETERS.split(v.par)["plant"],
    )
    x_next = plant.compiled_parts()[0](v.x, u)
    p_E, p_B, R_true, q = v.true
    rec = ca.vertcat(
        p_E,
        p_B_m,
        p_B,
        ca.vec(R_true),
        q,
        alpha,
        pdot_Ed,
        p_B_d,
        q_d,
        sdot,
        plan,
        unclipped,
        arm_ref,
        resolved_any,
        failed,
        v.x[X_T],
        delta_hat,
        z_sigma,
    )
    return ca.vertcat(x_next, law_next, s_next, sdot, v.buffer), rec


def period_function(sim: LoopHost, controller: AllocatedController) -> ca.Function:
    """``<method>_period(xa, t, noise[21], wind[3], task) -> (xa_next, rec)``: one control
    period of ``controller`` (its :meth:`~AllocatedController.compiled_law` and its
    allocator's ``allocation_step``, solved by the loop's solver) on ``sim``'s CasADi plant,
    with ``sim.settings.latency`` (module docstring; ``task``: :data:`TASK_PARAMETERS`).

    Raises:
        ConfigurationError: not the CasADi plant, or a method without a compiled law.
    """
    law = controller.compiled_law()
    v = _symbols(sim, law.n_state)
    al = controller.allocator
    p_E_m, p_B_m, R, omega_m, q_m = v.used
    pdot_Ed, law_next, alpha, delta_hat, z_sigma = law.expr(
        v.t, p_E_m, TASK_PARAMETERS.split(v.par), v.law_state
    )
    step = al.step_function(loop_solver(), QP_TOLERANCE)
    out = dict(
        zip(
            step.name_out(),
            step(R, omega_m, q_m, v.s, v.sdot_prev, pdot_Ed, p_B_m),
            strict=True,
        )
    )
    update = tuple(out[n] for n in UPDATE_OUTPUTS)
    if law.after_update is not None:
        law_next = law.after_update(law_next, v.s[:3], out["sdot"][:3], out["p_B_d"])
    resolved_any = ca.mmax(ca.fabs(out["resolved"])) > 0
    xa_next, rec = _finish(
        sim, al, v, out["sdot"], update, out["failed"], resolved_any, pdot_Ed, alpha, law_next,
        delta_hat, z_sigma,
    )  # fmt: skip
    return ca.Function(
        f"{controller.name}_period",
        [v.xa, v.t, v.noise, v.wind, v.par],
        [xa_next, rec],
        ["xa", "t", "noise", "wind", "task"],
        ["xa_next", "rec"],
    )


def mpc_functions(sim: LoopHost, mpc: MpcController) -> tuple[ca.Function, ca.Function]:
    """The MPC's period in two Functions around its QP solve, which stays the Python
    path's (the DAQP package, warm started by :meth:`MpcController.solve`):

    - ``mpc_pre(xa, t, noise, task) -> (H, g, lb, ub, l, u, relaxed, free, free_ok)``: the
      measurement and :func:`~casadi_am.allocation.mpc_qp.mpc_qp_function`;
    - ``mpc_post(xa, t, noise, wind, task, sdot, fallback, relaxed) -> (xa_next, rec)``: the
      command's reference update, servo map and plant step.
    """
    al = mpc.allocator
    v = _symbols(sim, 0)
    p_E_m, _, R, _, _ = v.used
    qp = mpc.qp_function(R, p_E_m - TASK_PARAMETERS.split(v.par)["p_O"], v.s, v.sdot_prev)
    pre = ca.Function(
        "mpc_pre",
        [v.xa, v.t, v.noise, v.par],
        list(qp),
        ["xa", "t", "noise", "task"],
        ["H", "g", "lb", "ub", "l", "u", "relaxed", "free", "free_ok"],
    )
    return pre, _post_function(sim, al, v, "mpc_post")


class CompiledLoop:
    """The compiled period and chunk of one controller configuration on one simulator.

    Building it costs the code generation (about a second) and, the first time on this
    machine, the compilation (cached by the source's hash).
    """

    def __init__(self, sim: LoopHost, controller: Controller, chunk: int = CHUNK) -> None:
        self.chunk = chunk
        self.latency = sim.settings.latency
        self.form = controller.compiled_form
        if self.form == "mpc-c":
            al = cast(GeneratedMpcController, controller).allocator
            fns = list(generated_mpc_functions(sim, al))
            lib = compile_library(
                "cam_mpc_c_loop", fns, needs=_plant_library(sim), extra_source=DRIVER
            )
            self._periods = MpcPeriods(lib, NX, NREC)
            return
        if self.form == "mpc":
            mpc = cast(MpcController, controller)
            fns = list(mpc_functions(sim, mpc))
            built = compile_functions("cam_mpc_loop", fns, needs=_plant_library(sim))
            self._pre, self._post = FastFunction(built["mpc_pre"]), FastFunction(built["mpc_post"])
            return
        if self.form != "law":
            raise ConfigurationError(
                f"the compiled loop runs the preset method, CLIK and the MPC, not "
                f"{controller.name!r} (which runs in Python, on the compiled plant)"
            )
        period = period_function(sim, cast(AllocatedController, controller))
        name = controller.name
        acc = period.mapaccum(chunk)  # named after ``period``; renamed below for the library
        many = ca.Function(
            f"{name}_chunk", acc.mx_in(), acc.call(acc.mx_in()), acc.name_in(), acc.name_out()
        )
        solver = loop_solver()
        link = [QP_LIBRARIES[solver]] if solver in QP_LIBRARIES else []
        built = compile_functions(
            f"cam_{name}_loop", [period, many], link, needs=_plant_library(sim)
        )
        self._one = FastFunction(built[f"{name}_period"])
        self._many = FastFunction(built[f"{name}_chunk"])

    def run(
        self,
        sim: LoopHost,
        controller: Controller,
        task: Task,
        start: np.ndarray,
        duration: float,
        seed: int = 0,
        progress: Callable[[float], None] | None = None,
    ) -> SimulationResult:
        """As :meth:`Simulator.run` (same seed, same draws), in chunks of compiled periods."""
        s = sim.settings
        target, n, x0, draws, winds, flight = sim.prepare(task, start, duration, seed)
        t_wall = time.perf_counter()
        m0 = sim.measure(0.0, sim.plant.outputs(x0), draws[0])
        warnings_seen = sim.reset(controller, task, m0)
        if sim.settings.latency != self.latency:
            raise ConfigurationError(
                f"this compiled loop was built for a latency of {self.latency} periods, the "
                f"simulator's is {sim.settings.latency}"
            )
        lawful = cast(AllocatedController, controller) if self.form == "law" else None
        al: ReferenceAllocator = cast(Any, controller).allocator
        params = (
            lawful.task_parameters(task)
            if lawful is not None
            else {"p_O": task.target, "pdot_O": task.target_velocity}
        )
        vehicle = vehicle_parameters(flight)
        par = TASK_PARAMETERS.pack({**params, "payload": [s.payload], "plant": vehicle})
        law_state = lawful.law_state() if lawful is not None else np.zeros(0)
        first = np.concatenate([m0.p_E, m0.p_B, m0.R_B.ravel(order="F"), m0.omega, m0.q])
        xa = np.concatenate([x0, law_state, al.s_d, al.sdot_prev, np.tile(first, self.latency)])
        n_law = law_state.size
        na = NX + n_law + 12
        rec_all = np.empty((NREC, n))
        noise = draws.reshape(n, 21).T
        times = np.arange(n) * s.dt
        k = 0
        if self.form == "mpc-c":  # the periods in C, around the MPC's generated step
            step = cast(GeneratedMpcController, controller).compiled_step
            p_O = TASK_PARAMETERS.split(par)["p_O"]
            xa = self._periods.run(step, xa, times, noise, winds, par, p_O, rec_all, progress)
            k = n
        if self.form == "mpc":  # period by period
            command = self._mpc_command(controller, par)
            xa = self._run_periods(command, xa, times, noise, winds, par, rec_all, progress)
            k = n
        while k < n:
            m = self.chunk if n - k >= self.chunk else 1
            fn = self._many if m == self.chunk else self._one
            sl = slice(k, k + m)
            states, rec = fn(xa, times[sl], noise[:, sl], winds[sl].T, np.tile(par, (m, 1)).T)
            states = states.reshape(xa.size, m) if states.ndim > 1 else states[:, None]
            rec_all[:, sl] = rec.reshape(NREC, m) if rec.ndim > 1 else rec[:, None]
            xa = states[:, -1].copy()
            if not np.all(np.isfinite(xa[:NX])):
                raise SimulationDivergedError(
                    f"the plant state became non-finite by t = {(k + m) * s.dt:.3f} s"
                )
            k += m
            if progress is not None:
                progress(k * s.dt)
        out_end = sim.plant.outputs(xa[:NX])
        wall = time.perf_counter() - t_wall
        rec_obj = _fill(Recorder(n), rec_all, out_end, target, s.dt)
        if lawful is not None:
            lawful.set_law_state(xa[NX : NX + n_law])
        al.s_d, al.sdot_prev = xa[NX + n_law : na - 6], xa[na - 6 : na]
        return sim._result(controller, task, rec_obj, seed, wall, warnings_seen, xa[:NX], flight)

    def _mpc_command(
        self, controller: Controller, par: np.ndarray
    ) -> Callable[[np.ndarray, float, np.ndarray], tuple[np.ndarray, float, np.ndarray]]:
        """``command(xa, t, noise) -> (sdot, fallback, relaxed)`` of one period of the Python
        MPC: the compiled QP data and its Python solve."""
        mpc = cast(MpcController, controller)

        def python(xa: np.ndarray, t: float, noise: np.ndarray) -> Any:
            H, g, lb, ub, l_rows, u_rows, relaxed, free, ok = self._pre(xa, t, noise, par)
            qp = QPProblem(H, g, lb, ub, mpc.A, l_rows, u_rows)
            sdot, _, fallback = mpc.solve(qp, free if ok > 0.5 else None)
            return sdot, float(fallback), relaxed

        return python

    def _run_periods(
        self,
        command: Callable[[np.ndarray, float, np.ndarray], tuple[np.ndarray, float, np.ndarray]],
        xa: np.ndarray,
        times: np.ndarray,
        noise: np.ndarray,
        winds: np.ndarray,
        par: np.ndarray,
        rec_all: np.ndarray,
        progress: Callable[[float], None] | None,
    ) -> np.ndarray:
        """Period by period: ``command`` (see :meth:`_mpc_command`), then the compiled
        reference update and plant step."""
        for k in range(times.size):
            sdot, fallback, relaxed = command(xa, times[k], noise[:, k])
            xa, rec_all[:, k] = self._post(
                xa, times[k], noise[:, k], winds[k], par, sdot, fallback, relaxed
            )
            if not np.all(np.isfinite(xa[:NX])):
                raise SimulationDivergedError(
                    f"the plant state became non-finite at t = {times[k]:.3f} s"
                )
            if progress is not None and k % 100 == 99:
                progress(times[k])
        return xa


def _fill(rec, data: np.ndarray, out_end, target: np.ndarray, dt: float):  # type: ignore[no-untyped-def]
    """The recorder of the Python path, filled from the compiled loop's ``rec`` rows."""
    n = rec.n
    col = {name: data[sl].T for name, sl in _SLICES.items()}
    p_E_next = np.vstack([col["p_E"][1:], out_end.p_E])
    sr = rec.series
    sr["p_E"][:] = col["p_E"]
    sr["p_B"][:] = col["p_B_meas"]
    sr["e"][:] = col["p_E"] - target
    sr["alpha"][:] = col["alpha"]
    sr["delta_hat"][:] = col["delta_hat"]
    rec.law["z"][:], rec.law["sigma"][:] = col["z_sigma"][:, :3], col["z_sigma"][:, 3:]
    sr["pdot_Ed"][:] = col["pdot_Ed"]
    sr["p_B_d"][:] = col["p_B_d"]
    sr["q"][:] = col["q"]
    sr["q_d"][:] = col["q_d"]
    sr["delta"][:] = (p_E_next - col["p_E"]) / dt - col["pdot_Ed"]
    rec.alloc["sdot"][:] = col["sdot"]
    rec.alloc["plan"][:] = col["plan"]
    rec.alloc["unclipped"][:] = col["unclipped"]
    rec.alloc["reference"][:] = col["reference"]
    rec.flags["fallback"][:] = col["fallback"][:, 0] > 0.5
    rec.flags["resolved"][:] = col["resolved"][:, 0] > 0.5
    rec.flags["clamped"][:] = np.any(np.abs(col["reference"] - col["unclipped"]) > 1e-12, axis=1)
    rec.solve_time[:] = np.nan
    R = col["R_B"].reshape(n, 3, 3).transpose(0, 2, 1)  # column-major vec(R) per row
    p_B_true = col["p_B"]
    rec.truth["p_B"][:n], rec.truth_R[:n] = p_B_true, R
    rec.truth["r"][:n] = np.einsum("kji,kj->ki", R, col["p_E"] - p_B_true)
    rec.thrust[:n] = col["thrust"]
    rec.state(n, out_end)
    return rec


__all__ = ["CHUNK", "CompiledLoop", "period_function", "supports_compiled_loop"]
