r"""Error-based MPC baseline, built with CasADi alone (no acados).

Decision ``X = [sdot_0; ...; sdot_{N-1}]`` (6N). Model: ``s_{k+1} = s_k + dt sdot_k`` and, with
the attitude held over the horizon, ``e_{k+1} = e_k + dt J sdot_k`` from the measured error
``e_0`` (``J = [I, R_B R_D^B]`` from the symbolic chain). Cost
``0.5 sum_k [ q ||e_{k+1}||^2 + sdot_k' W sdot_k + w_c ||sdot_a,k + k_c (s_a,k - p_c)||^2 ]``
with the allocator's ``W`` and centring terms. Hard constraints, the same limits as the
allocator's: position, approached as the allocator approaches it, ``s_{k+1} - s_k <= r (s_max
- s_k)`` and ``>= r (s_min - s_k)`` with ``r = dt / max(dt, T_a)`` per axis (``T_a`` the
limits' approach time; ``r = 1`` is ``s_min <= s_{k+1} <= s_max``), velocity ``|sdot_k| <=
v_max``, acceleration ``|sdot_k - sdot_{k-1}| <= a_max dt`` (``sdot_{-1}`` the previous
command).

Feasibility by construction: the constraints are separable per axis, and on each axis the
maximum-braking plan (the speed driven towards zero at ``a_max``) meets the velocity and
acceleration limits. Where that plan itself breaks a position row (moving fast towards a
limit), the position bound of that stage is widened just enough to contain it: position
safety first, as the allocator does, and a solver never sees an infeasible QP. The step
reports it (``resolved``). With ``N = 1``, ``q = 1/dt^2`` and the allocator's weights, the QP is
the allocator's fed by CLIK with ``K_p = 1/dt`` (checked by a test).

Fallback when the backend fails: the allocator's rule on the first move,
``clip((-H^{-1} g)[:6], box_0)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..allocation.allocator import ReferenceAllocator, fallback_command
from ..backends.base import Backend, QPProblem, Solution
from ..backends.registry import DEFAULT_BACKEND, make_backend
from ..backends.settings import SolverSettings
from ..exceptions import ConfigurationError
from ..fastfn import FastFunction
from ..model._trig import Expr
from .allocated import command_from_step
from .base import ControlCommand, Controller, Measurement, Task


@dataclass(frozen=True)
class MpcSettings:
    """Settings of the error-based MPC.

    Attributes:
        horizon: number of stages ``N``.
        tracking_weight: ``q`` [1/s^2], the weight of ``||e||^2`` per stage.
        backend: QP backend, any name of the registry. DAQP by default: on these QPs (60
            variables, 114 rows at N = 10) OSQP needs 500 to 1800 iterations (9 to 70 ms a
            step) where DAQP needs about 70 (0.2 to 0.6 ms), measured on the static-point
            task; OSQP remains available by name.
        tolerance: solver tolerance. 1e-6 (qpbenchmark's "mid"): OSQP's ADMM needs thousands
            of iterations to reach the allocator's 1e-10 on this larger, ill-conditioned QP,
            and polishing recovers the exact active set anyway.
    """

    horizon: int = 10
    tracking_weight: float = 0.03
    backend: str = DEFAULT_BACKEND
    tolerance: float = 1e-6

    def __post_init__(self) -> None:
        if self.horizon < 1 or self.tracking_weight <= 0:
            raise ConfigurationError(
                f"MPC horizon = {self.horizon}, tracking_weight = {self.tracking_weight}: "
                "the horizon must be >= 1 and the weight positive"
            )


def mpc_cost_function(allocator: ReferenceAllocator, settings: MpcSettings) -> ca.Function:
    """``mpc_qp(R_B[3x3], e0[3] m, s0[6] m) -> (H[6N x 6N], g[6N])``, the MPC's cost."""
    robot, dt, N = allocator.robot, allocator.dt, settings.horizon
    w = allocator.weights
    R_B = ca.SX.sym("R_B", 3, 3)
    e0, s0 = ca.SX.sym("e0", 3), ca.SX.sym("s0", 6)
    X = ca.SX.sym("X", 6 * N)
    J = robot.jacobian_function(R_B)
    W = ca.DM(w.W)
    centre = ca.DM(0.5 * (allocator.limits.arm_lower + allocator.limits.arm_upper))
    cost: Expr = 0
    e, s = e0, s0
    for k in range(N):
        x = X[6 * k : 6 * k + 6]
        cost += ca.sum1(W * x**2)
        if w.center > 0:
            cost += w.center * ca.sumsqr(x[3:] + w.center_gain * (s[3:] - centre))
        e = e + dt * ca.mtimes(J, x)
        s = s + dt * x
        cost += settings.tracking_weight * ca.sumsqr(e)
    cost = 0.5 * cost
    H, g = ca.hessian(cost, X)
    g0 = ca.substitute(g, X, ca.DM.zeros(6 * N))
    return ca.Function(
        "mpc_qp", [R_B, e0, s0], [ca.densify(H), ca.densify(g0)], ["R_B", "e0", "s0"], ["H", "g"]
    )


def position_rate(allocator: ReferenceAllocator) -> np.ndarray:
    """(6,) ``r = dt / max(dt, T_a)``: the share of the distance to a position limit a stage
    may close (module docstring)."""
    return allocator.dt / np.maximum(allocator.dt, allocator.limits.approach_time)


def mpc_qp_function(allocator: ReferenceAllocator, settings: MpcSettings) -> ca.Function:
    """``mpc_qp(R_B[3x3], e0[3] m, s0[6] m, prev[6] m/s) -> (H, g, lb, ub, l, u, relaxed)``:
    the MPC's whole QP for a period but its constant row matrix ``A``: the cost
    (:func:`mpc_cost_function`), the velocity and first-move acceleration bounds, and the
    position and acceleration rows, the position bounds of each stage widened to contain the
    maximum-braking plan (module docstring); ``relaxed`` (6) flags the axes widened."""
    N, dt, lim = settings.horizon, allocator.dt, allocator.limits
    R_B, e0 = ca.SX.sym("R_B", 3, 3), ca.SX.sym("e0", 3)
    s0, prev = ca.SX.sym("s0", 6), ca.SX.sym("prev", 6)
    H, g = mpc_cost_function(allocator, settings)(R_B, e0, s0)
    v, a = ca.DM(lim.v_max), ca.DM(lim.a_max * dt)
    rate, s_min, s_max = ca.DM(position_rate(allocator)), ca.DM(lim.s_min), ca.DM(lim.s_max)
    lb = ca.vertcat(ca.fmax(-v, prev - a), *([-v] * (N - 1)))
    ub = ca.vertcat(ca.fmin(v, prev + a), *([v] * (N - 1)))
    # Braking, each stage's speed drops by a towards 0 and is held within v:
    # |vel_k| = max(0, min(|prev| - k a, v - (k - 1) a)), k = 1..N, in closed form.
    lo, hi, relaxed = [], [], ca.SX.zeros(6)
    pos = s0
    for k in range(1, N + 1):
        vel = ca.sign(prev) * ca.fmax(0.0, ca.fmin(ca.fabs(prev) - k * a, v - (k - 1) * a))
        reach = pos + dt * vel / rate
        p_lo, p_hi = ca.fmin(s_min, reach), ca.fmax(s_max, reach)
        relaxed = ca.fmax(relaxed, ca.logic_or(p_lo < s_min, p_hi > s_max))
        lo.append(rate * (p_lo - s0))
        hi.append(rate * (p_hi - s0))
        pos = pos + dt * vel
    l_rows = ca.vertcat(*lo, *([-a] * (N - 1)))
    u_rows = ca.vertcat(*hi, *([a] * (N - 1)))
    return ca.Function(
        "mpc_qp",
        [R_B, e0, s0, prev],
        [H, g, lb, ub, l_rows, u_rows, relaxed],
        ["R_B", "e0", "s0", "prev"],
        ["H", "g", "lb", "ub", "l", "u", "relaxed"],
    )


class MpcController(Controller):
    """Error-based MPC over the allocator's model, state and limits.

    Args:
        allocator: supplies the model, limits, weights, period and the reference state.
        settings: horizon, tracking weight, backend.
    """

    name = "mpc"

    def __init__(self, allocator: ReferenceAllocator, settings: MpcSettings | None = None) -> None:
        self.allocator = allocator
        self.settings = settings or MpcSettings()
        N, dt = self.settings.horizon, allocator.dt
        self.backend: Backend = make_backend(
            self.settings.backend, SolverSettings(tolerance=self.settings.tolerance)
        )
        # Not compiled with a compiled allocator: the compiled MPC loop
        # (casadi_am.sim.compiled_loop) builds these expressions into its own library.
        self.qp_function = mpc_qp_function(allocator, self.settings)
        self._qp = FastFunction(self.qp_function)
        eye = np.eye(6)
        # Position rows, stage k: dt x_k + r dt sum_{j<k} x_j (r = 1: s_{k+1} - s_0).
        self._rate = position_rate(allocator)
        pos = np.kron(np.eye(N), eye * dt) + np.kron(
            np.tril(np.ones((N, N)), -1), np.diag(self._rate) * dt
        )
        acc = (
            np.kron(np.eye(N - 1, N) * -1 + np.eye(N - 1, N, 1), eye) if N > 1 else np.zeros((0, 6))
        )
        self.A = np.vstack([pos, acc])
        self.task: Task | None = None
        self.last_qp: QPProblem | None = None
        """The QP of the latest :meth:`build_qp` (what the solver was handed)."""
        self._X: np.ndarray | None = None

    def reset(self, task: Task, meas: Measurement) -> None:
        meas = meas.validated()
        self.task = task
        self.allocator.reset(meas.p_B, self.allocator.robot.arm.fk(meas.q))
        self._X = None
        self.backend.reset()

    def build_qp(self, meas: Measurement) -> tuple[QPProblem, np.ndarray]:
        """The MPC's QP for the current state, and the per-axis flags of relaxed position
        bounds (see the module docstring)."""
        task = self._require_task()
        al = self.allocator
        H, g, lb, ub, l_rows, u_rows, relaxed = self._qp(
            meas.R_B, meas.p_E - task.target, al.s_d, al.sdot_prev
        )
        self.last_qp = QPProblem(H, g, lb, ub, self.A, l_rows, u_rows)
        return self.last_qp, relaxed > 0.5

    def solve(self, qp: QPProblem) -> tuple[np.ndarray, Solution, bool]:
        """The first move of ``qp``'s solution, warm started from the previous one shifted by
        a stage, or the fallback: ``(sdot, solution, fallback)``."""
        x0 = None
        if self._X is not None:
            x0 = np.concatenate([self._X[6:], self._X[-6:]])
        sol: Solution = self.backend.solve(qp, x0=x0)
        if sol.found:
            self._X = sol.x
            return np.clip(sol.x[:6], qp.lb[:6], qp.ub[:6]), sol, False
        self._X = None
        return fallback_command(qp)[:6], sol, True

    def step(self, meas: Measurement) -> ControlCommand:
        meas = meas.validated()
        qp, relaxed = self.build_qp(meas)
        sdot, sol, fallback = self.solve(qp)
        prev = self.allocator.sdot_prev[:3].copy()
        st = self.allocator.apply(
            sdot, sol, fallback, relaxed.astype(int), meas.R_B, meas.omega, meas.p_B
        )
        J = self.allocator.robot.jacobian(meas.R_B)
        return command_from_step(st, prev, self.allocator.dt, J @ sdot, {})


__all__ = ["MpcController", "MpcSettings", "mpc_cost_function", "mpc_qp_function", "position_rate"]
