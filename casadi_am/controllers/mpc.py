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
from ..compiled import compile_functions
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
        cost = mpc_cost_function(allocator, self.settings)
        if allocator.compiled:  # the allocator's Functions are generated C: so is the cost
            cost = compile_functions("cam_mpc_cost", [cost])[cost.name()]
        self._cost = FastFunction(cost)
        eye = np.eye(6)
        # Position rows, stage k: dt x_k + r dt sum_{j<k} x_j (r = 1: s_{k+1} - s_0).
        self._rate = dt / np.maximum(dt, allocator.limits.approach_time)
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
        al, N, dt = self.allocator, self.settings.horizon, self.allocator.dt
        lim = al.limits
        s0, prev = al.s_d, al.sdot_prev
        H, g = self._cost(meas.R_B, meas.p_E - task.target, s0)
        v, a = lim.v_max, lim.a_max * dt
        lb = np.tile(-v, N)
        ub = np.tile(v, N)
        lb[:6] = np.maximum(-v, prev - a)
        ub[:6] = np.minimum(v, prev + a)
        # The maximum-braking plan, and the position bounds widened to contain it: the row of
        # stage k is r (bound - s_0) and holds the plan where bound reaches pos + dt vel / r.
        # Braking, each stage's speed drops by a towards 0 and is held within v:
        # |vel_k| = max(0, min(|prev| - k a, v - (k - 1) a)), k = 1..N, in closed form.
        rate = self._rate
        k = np.arange(1, N + 1)[:, None]
        speed = np.maximum(0.0, np.minimum(np.abs(prev) - k * a, v - (k - 1) * a))
        vel = np.sign(prev) * speed
        pos = s0 + dt * np.vstack([np.zeros(6), np.cumsum(vel, axis=0)[:-1]])
        reach = pos + dt * vel / rate
        p_lo = np.minimum(lim.s_min, reach)
        p_hi = np.maximum(lim.s_max, reach)
        relaxed = np.any((p_lo < lim.s_min) | (p_hi > lim.s_max), axis=0)
        l_rows = np.concatenate(
            [(rate * (p_lo - s0)).ravel(), np.full(6 * (N - 1), -1.0) * np.tile(a, N - 1)]
        )
        u_rows = np.concatenate([(rate * (p_hi - s0)).ravel(), np.tile(a, N - 1)])
        self.last_qp = QPProblem(H, g, lb, ub, self.A, l_rows, u_rows)
        return self.last_qp, relaxed

    def step(self, meas: Measurement) -> ControlCommand:
        meas = meas.validated()
        qp, relaxed = self.build_qp(meas)
        x0 = None
        if self._X is not None:
            x0 = np.concatenate([self._X[6:], self._X[-6:]])
        sol: Solution = self.backend.solve(qp, x0=x0)
        if sol.found:
            self._X = sol.x
            sdot = np.clip(sol.x[:6], qp.lb[:6], qp.ub[:6])
            fallback = False
        else:
            self._X = None
            sdot = fallback_command(qp)[:6]
            fallback = True
        prev = self.allocator.sdot_prev[:3].copy()
        st = self.allocator.apply(
            sdot, sol, fallback, relaxed.astype(int), meas.R_B, meas.omega, meas.p_B
        )
        J = self.allocator.robot.jacobian(meas.R_B)
        return command_from_step(st, prev, self.allocator.dt, J @ sdot, {})


__all__ = ["MpcController", "MpcSettings", "mpc_cost_function"]
