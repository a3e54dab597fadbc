r"""The control steps as CasADi Functions that the C generator takes.

``<prefix>_allocator``: one allocation period. Inputs (in order, all dense, column-major):

==========  ======  ======================================================================
R_B         3x3     attitude, body to inertial
omega       3       base angular velocity [rad/s], inertial frame (used only with rotation
                    compensation; kept for a stable interface)
q           3       measured Delta joint angles [rad]
pdot_Ed     3       desired end-effector velocity [m/s]
s           6       reference state ``[p_B,d; p_E,d^D]`` [m]           (state)
sdot_prev   6       previous command [m/s]                             (state)
==========  ======  ======================================================================

Outputs: ``p_B_d`` (3) [m], ``p_E_D_d`` (3) [m], ``q_d`` (3) [rad], ``sdot`` (6) [m/s],
``s_next`` (6) [m] (next state), ``status`` (1).

``<prefix>_controller``: the whole control step: the preset-performance law with its integral
state, the allocation, integration and Delta inverse kinematics. Inputs: ``t`` [s], ``p_E``,
``p_O``, ``pdot_O`` (3 each) [m, m/s], ``R_B`` (3x3), ``omega``, ``q`` (3), the states
``z_int`` (3), ``s`` (6), ``sdot_prev`` (6), and the task parameters ``e0``, ``b``, ``c`` (3
each) and ``decay`` (1) (as ``casadi-am envelope --json`` prints them). Outputs: ``pdot_Ed``
(3), ``p_B_d`` (3), ``v_B_ff`` (3), ``q_d`` (3), ``z_int_next`` (3), ``s_next`` (6),
``sdot`` (6), ``status`` (1). Gains, limits, weights and ``dt`` are constants.

Status (the C counterpart of the Python errors and fallbacks): 0 success; 1 a non-finite
input: the references are held (``sdot = 0``, ``s_next = s``) where Python raises
:class:`~casadi_am.exceptions.MeasurementError`; 2 the QP solution failed its check (not
finite, or outside its bounds by more than 1e-6): the allocator's fallback
``clip(-H^{-1} g, lb, ub)`` is used, as in Python. Conflicting limits never reach the solver
(the velocity box is resolved inside, see :mod:`casadi_am.allocation.box`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..allocation.limits import Limits
from ..allocation.qp import allocation_qp_expr
from ..allocation.weights import AllocationWeights
from ..backends.settings import SolverSettings, solver_options
from ..model._trig import Expr
from ..model.chain import AerialManipulator
from ..tracking.gains import TrackingGains
from ..tracking.law import preset_law_function

SOLVERS = ("qrqp", "osqp", "daqp")
STATUS_OK, STATUS_BAD_INPUT, STATUS_FALLBACK = 0, 1, 2
SOLUTION_TOLERANCE = 1e-6

ALLOCATOR_INPUTS = ["R_B", "omega", "q", "pdot_Ed", "s", "sdot_prev"]
ALLOCATOR_OUTPUTS = ["p_B_d", "p_E_D_d", "q_d", "sdot", "s_next", "status"]
CONTROLLER_INPUTS = [
    "t",
    "p_E",
    "p_O",
    "pdot_O",
    "R_B",
    "omega",
    "q",
    "z_int",
    "s",
    "sdot_prev",
    "e0",
    "b",
    "c",
    "decay",
]
CONTROLLER_OUTPUTS = [
    "pdot_Ed",
    "p_B_d",
    "v_B_ff",
    "q_d",
    "z_int_next",
    "s_next",
    "sdot",
    "status",
]


def conic_solver(solver: str, n: int = 6, tolerance: float = 1e-10) -> ca.Function:
    """The box-QP solver ``solver`` as a CasADi ``conic`` Function that CasADi can generate."""
    if solver not in SOLVERS:
        from ..exceptions import ConfigurationError

        raise ConfigurationError(f"solver {solver!r}: expected one of {', '.join(SOLVERS)}")
    opts = solver_options(f"casadi-{solver}", SolverSettings(tolerance=tolerance))
    opts.pop("print_time", None)
    sp = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity(0, n)}
    return ca.conic(f"qp_{solver}", solver, sp, opts)


def _finite(x: Expr) -> Expr:
    """Elementwise 1 where ``x`` is finite. (``|x| < inf`` is false for NaN and infinity;
    CasADi simplifies ``x != x`` to 0, so that test would never fire.)"""
    return ca.fabs(x) < np.inf


def _any_nonfinite(*xs: Expr) -> Expr:
    return sum(ca.mmin(_finite(ca.vec(x))) for x in xs) < len(xs)


def _allocation_core(
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    dt: float,
    solver: str,
    rotation_compensation: bool,
    R_B: Expr,
    omega: Expr,
    q: Expr,
    pdot_Ed: Expr,
    s: Expr,
    sdot_prev: Expr,
) -> tuple[Expr, ...]:
    """Shared by both targets: ``(p_B_d, p_E_D_d, q_d, sdot, s_next, status)``."""
    bad = _any_nonfinite(R_B, omega, q, pdot_Ed, s, sdot_prev)
    centre = 0.5 * (limits.arm_lower + limits.arm_upper)
    home = np.concatenate([np.zeros(3), centre])
    q_home = robot.arm.ik(centre)
    # A solver never sees a non-finite number: bad inputs are replaced by a safe pose.
    R_c = ca.if_else(bad, ca.DM.eye(3), R_B)
    w_c = ca.if_else(bad, ca.DM.zeros(3), omega)
    q_c = ca.if_else(bad, ca.DM(q_home), q)
    v_c = ca.if_else(bad, ca.DM.zeros(3), pdot_Ed)
    s_c = ca.if_else(bad, ca.DM(home), s)
    p_c = ca.if_else(bad, ca.DM.zeros(6), sdot_prev)
    H, g, lb, ub, _ = allocation_qp_expr(
        robot, limits, weights, dt, R_c, w_c, q_c, s_c, p_c, v_c, rotation_compensation
    )
    x = conic_solver(solver)(h=H, g=g, lbx=lb, ubx=ub)["x"]
    viol = ca.fmax(ca.mmax(lb - x), ca.mmax(x - ub))
    sol_bad = ca.logic_or(viol > SOLUTION_TOLERANCE, _any_nonfinite(x))
    fallback = ca.fmin(ca.fmax(ca.solve(H, -g), lb), ub)
    x_ok = ca.if_else(_finite(x), x, 0.0)
    sdot_good = ca.if_else(sol_bad, fallback, ca.fmin(ca.fmax(x_ok, lb), ub))
    sdot = ca.if_else(bad, ca.DM.zeros(6), sdot_good)
    s_hold = ca.if_else(_any_nonfinite(s), ca.DM(home), s)
    s_next = ca.if_else(bad, s_hold, s_c + dt * sdot)
    arm_ref = ca.fmin(ca.fmax(s_next[3:], ca.DM(limits.arm_lower)), ca.DM(limits.arm_upper))
    q_d = robot.arm.ik_function(arm_ref)[0]
    status = ca.if_else(bad, STATUS_BAD_INPUT, ca.if_else(sol_bad, STATUS_FALLBACK, STATUS_OK))
    return s_next[:3], arm_ref, q_d, sdot, s_next, status


def allocator_step_function(
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    dt: float,
    solver: str = "qrqp",
    prefix: str = "cam",
    rotation_compensation: bool = False,
) -> ca.Function:
    """``<prefix>_allocator``: see the module docstring."""
    R_B = ca.MX.sym("R_B", 3, 3)
    omega, q, pdot_Ed = (ca.MX.sym(n, 3) for n in ("omega", "q", "pdot_Ed"))
    s, sdot_prev = ca.MX.sym("s", 6), ca.MX.sym("sdot_prev", 6)
    outs = _allocation_core(
        robot,
        limits,
        weights,
        dt,
        solver,
        rotation_compensation,
        R_B,
        omega,
        q,
        pdot_Ed,
        s,
        sdot_prev,
    )
    return ca.Function(
        f"{prefix}_allocator",
        [R_B, omega, q, pdot_Ed, s, sdot_prev],
        list(outs),
        ALLOCATOR_INPUTS,
        ALLOCATOR_OUTPUTS,
    )


def controller_step_function(
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    gains: TrackingGains,
    dt: float,
    solver: str = "qrqp",
    prefix: str = "cam",
    rotation_compensation: bool = False,
) -> ca.Function:
    """``<prefix>_controller``: see the module docstring."""
    t = ca.MX.sym("t")
    p_E, p_O, pdot_O = (ca.MX.sym(n, 3) for n in ("p_E", "p_O", "pdot_O"))
    R_B = ca.MX.sym("R_B", 3, 3)
    omega, q, z_int = (ca.MX.sym(n, 3) for n in ("omega", "q", "z_int"))
    s, sdot_prev = ca.MX.sym("s", 6), ca.MX.sym("sdot_prev", 6)
    e0, b, c = (ca.MX.sym(n, 3) for n in ("e0", "b", "c"))
    decay = ca.MX.sym("decay")
    law_in = [t, p_E, p_O, pdot_O, z_int, e0, b, c, decay]
    bad_law = _any_nonfinite(*law_in)
    safe = [ca.if_else(bad_law, ca.DM.zeros(v.shape) if v is not decay else 1.0, v) for v in law_in]
    pdot_Ed, z_next, _, _, _ = preset_law_function()(
        *safe[:5], *safe[5:], ca.DM(gains.Lambda), ca.DM(gains.K), dt
    )
    p_B_d, _, q_d, sdot, s_next, status = _allocation_core(
        robot,
        limits,
        weights,
        dt,
        solver,
        rotation_compensation,
        R_B,
        omega,
        q,
        ca.if_else(bad_law, ca.DM.zeros(3), pdot_Ed),
        s,
        sdot_prev,
    )
    status = ca.if_else(bad_law, STATUS_BAD_INPUT, status)
    z_next = ca.if_else(bad_law, ca.if_else(_any_nonfinite(z_int), ca.DM.zeros(3), z_int), z_next)
    sdot = ca.if_else(bad_law, ca.DM.zeros(6), sdot)
    return ca.Function(
        f"{prefix}_controller",
        [t, p_E, p_O, pdot_O, R_B, omega, q, z_int, s, sdot_prev, e0, b, c, decay],
        [pdot_Ed, p_B_d, sdot[:3], q_d, z_next, s_next, sdot, status],
        CONTROLLER_INPUTS,
        CONTROLLER_OUTPUTS,
    )


__all__ = [
    "ALLOCATOR_INPUTS",
    "ALLOCATOR_OUTPUTS",
    "CONTROLLER_INPUTS",
    "CONTROLLER_OUTPUTS",
    "SOLVERS",
    "STATUS_BAD_INPUT",
    "STATUS_FALLBACK",
    "STATUS_OK",
    "allocator_step_function",
    "conic_solver",
    "controller_step_function",
]
