r"""The allocation QP built symbolically once (paper eq. QP, NOTES.md erratum 1).

``min_sdot 0.5 sdot' H sdot + g' sdot  s.t.  lb <= sdot <= ub`` with
``H = J'J + W (+ centring)``, ``g = -J'(pdot_E,d + [R_B p_E^B]_x omega) (+ centring)``,
``J = [I_3, R_B R_D^B]``, and ``lb, ub`` the resolved velocity box. (The paper writes the cost
as ``sdot'(J'J + W)sdot - 2(...)'J sdot``, twice this one: same minimiser.)
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model._trig import Expr
from ..model.chain import AerialManipulator
from ..model.rotations import skew
from .box import velocity_box_expr
from .limits import Limits
from .weights import AllocationWeights

QP_INPUTS = ["R_B", "omega", "q", "s", "sdot_prev", "pdot_Ed"]
QP_OUTPUTS = ["H", "g", "lb", "ub", "resolved"]


def allocation_qp_expr(
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    dt: float,
    R_B: Expr,
    omega: Expr,
    q: Expr,
    s: Expr,
    sdot_prev: Expr,
    pdot_Ed: Expr,
    rotation_compensation: bool = True,
) -> tuple[Expr, Expr, Expr, Expr, Expr]:
    """Symbolic ``(H, g, lb, ub, resolved)``; shared by the Function and the C generator.

    With ``rotation_compensation=False`` the term ``[R_B p_E^B]_x omega`` is left out of
    ``g`` (see :class:`~casadi_am.allocation.ReferenceAllocator`)."""
    J = robot.jacobian_function(R_B)
    p_E_D = robot.arm.fk_function(q)[0]
    r = ca.mtimes(R_B, robot.arm_in_body_expr(p_E_D))
    target = pdot_Ed + ca.mtimes(skew(r), omega) if rotation_compensation else pdot_Ed
    W = ca.diag(ca.DM(weights.W))
    H = ca.mtimes(J.T, J) + W
    g = -ca.mtimes(J.T, target)
    if weights.center > 0:
        centre = 0.5 * (limits.arm_lower + limits.arm_upper)
        pull = -weights.center_gain * (s[3:] - ca.DM(centre))
        sel = ca.DM(np.hstack([np.zeros((3, 3)), np.eye(3)]))
        H = H + weights.center * ca.mtimes(sel.T, sel)
        g = g - weights.center * ca.mtimes(sel.T, pull)
    lb, ub, code = velocity_box_expr(
        s,
        sdot_prev,
        ca.DM(limits.s_min),
        ca.DM(limits.s_max),
        ca.DM(limits.v_max),
        ca.DM(limits.a_max),
        dt,
    )
    return H, g, lb, ub, code


def allocation_qp_function(
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    dt: float,
    rotation_compensation: bool = True,
) -> ca.Function:
    """``allocation_qp``: QP data of one allocation step, as a named CasADi Function.

    Inputs: ``R_B`` (3x3, body to inertial), ``omega`` (3) [rad/s, inertial frame], ``q`` (3)
    [rad, measured Delta joints], ``s`` (6) [m, the reference state ``[p_B,d; p_E,d^D]``],
    ``sdot_prev`` (6) [m/s, previous command], ``pdot_Ed`` (3) [m/s, desired effector velocity].
    Outputs: ``H`` (6x6), ``g`` (6), ``lb``, ``ub`` (6) [m/s], ``resolved`` (6; 0, 1 or 2, see
    :mod:`casadi_am.allocation.box`). Limits, weights and ``dt`` are constants of the Function.
    """
    R_B = ca.SX.sym("R_B", 3, 3)
    omega, q, pdot_Ed = ca.SX.sym("omega", 3), ca.SX.sym("q", 3), ca.SX.sym("pdot_Ed", 3)
    s, sdot_prev = ca.SX.sym("s", 6), ca.SX.sym("sdot_prev", 6)
    outs = allocation_qp_expr(
        robot, limits, weights, dt, R_B, omega, q, s, sdot_prev, pdot_Ed, rotation_compensation
    )
    return ca.Function(
        "allocation_qp",
        [R_B, omega, q, s, sdot_prev, pdot_Ed],
        [ca.densify(o) for o in outs],
        QP_INPUTS,
        QP_OUTPUTS,
    )


__all__ = ["QP_INPUTS", "QP_OUTPUTS", "allocation_qp_expr", "allocation_qp_function"]
