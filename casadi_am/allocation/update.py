r"""The reference update after the QP: integrate, anchor the base, correct the arm, clip, IK.

The paper integrates the QP's velocity, ``s_d <- s_d + dt sdot*``, and sends ``p_B,d`` to the
flight controller and ``p_E,d^D`` to the arm. That reference runs free: nothing looks at
where the base is. In a closed loop with a real flight controller the base lags and
overshoots its reference by tens of centimetres, and the effector error that follows is the
paper's ``Delta`` (measured in this project: 10 cm of the sliding error on static-point came
from the base's tracking, 5 cm from its tilt). The update here is **end-effector-centric**
(:class:`EffectorCentric`):

1. **Anchored base.** After integration the base reference is kept within ``base_band`` of
   the measured base, per axis (then inside the flight volume: position safety first). The
   reference leads the base by at most the band, so it never runs ahead into a stale
   position the flight controller must come back from.
2. **The arm absorbs what the base costs the effector, at position level.** The plan is the
   QP's state ``s = [p_B,d; p_E,d^D]`` with the body level (yaw only, ``R_psi``):
   ``p_E,plan = p_B,d + R_psi r(p_E,d^D)``, ``r(a) = R_D^B a + p_C^B``. The arm command that
   puts the effector there from the measured base ``(p_B, R_B)`` is
   ``a = p_E,d^D + R_D^B' [k_b R_B' (p_B,d - p_B) + k_t (R_B' R_psi - I) r(p_E,d^D)]``
   with ``k_b = k_t = 1``; ``k_b`` (base error) and ``k_t`` (tilt) are gains. The tilt is
   taken ``tilt_lead`` seconds ahead, ``R_B + tilt_lead [omega]_x R_B`` (first order in the
   measured rate), so that the arm, which lags its reference by its servo time constant,
   moves with the tilt rather than after it. The QP's own arm state stays the plan: the
   correction is not fed back into ``s``.
3. **Clip and report.** The corrected arm reference is clipped into the arm box; a clip is
   reported (``clamped``), never hidden. Joint references by Delta inverse kinematics.

Why position level: a velocity-level correction acts one period late, and feeding measured
errors back into the QP's state lets the centring term push base errors back into the base
(both measured, both worse). Why the lead: at full tilt gain without it the compensation
arrives late and rings near 2 Hz (static point, seed 0: mean ``||Delta||`` over ``0..t_p``
0.30 m/s without the lead, 0.13 m/s with 50 ms). The defaults of :class:`EffectorCentric`
come from the allocation's tuning protocol (:func:`casadi_am.studies.tuning.tune_allocation`,
``casadi-am tune --allocation``: the smallest measured mean ``||Delta||``).

With ``EffectorCentric(enabled=False)`` the update is the paper's: free-running integration
and the plan sent as it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..exceptions import ConfigurationError
from ..model._trig import Expr
from ..model.chain import AerialManipulator
from ..model.rotations import skew
from .limits import Limits

UPDATE_INPUTS = ["s", "sdot", "p_B", "R_B", "omega"]
UPDATE_OUTPUTS = ["s_next", "p_B_d", "p_E_D_plan", "p_E_D_unclipped", "p_E_D_d", "q_d"]


def _positive3(name: str, value: Any) -> tuple[float, float, float]:
    """``value`` as three positive floats (a tuple, so the settings compare and hash)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ConfigurationError(f"{name} = {value!r}: expected a positive number or 3") from err
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigurationError(f"{name} = {value!r}: expected a positive number or 3 [m]")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class EffectorCentric:
    """Settings of the end-effector-centric reference update (module docstring).

    Attributes:
        enabled: anchor the base and correct the arm; ``False`` is the paper's free-running
            integration.
        base_band: (3,) largest distance of the base reference from the measured base, per
            axis [m], inertial frame (x, y, z; one number: every axis). The default, 3 cm
            on every axis, is the allocation protocol's choice
            (:func:`casadi_am.studies.tuning.tune_allocation`, its tie decided on the
            promise's edge; 2 cm horizontally on the plant before its two-body coupling,
            ``docs/plants.md``).
        base_gain: ``k_b``, the share of the base's position error the arm absorbs [-].
        tilt_gain: ``k_t``, the share of the tilt's effect on the effector the arm absorbs
            [-]. The default, 0.75, is the allocation protocol's choice too; at 1.25 the
            loop it closes (the arm moving the mass at the effector, whose reaction tilts
            the base) drives a limit cycle with 0.4 kg at the effector (at 1 on the plant
            before its two-body coupling; ``docs/robustness.md``).
    """

    enabled: bool = True
    base_band: Any = (0.03, 0.03, 0.03)
    base_gain: float = 1.0
    tilt_gain: float = 0.75
    tilt_lead: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "base_band", _positive3("base_band", self.base_band))
        if not (isinstance(self.tilt_lead, int | float) and 0 <= self.tilt_lead <= 0.5):
            raise ConfigurationError(f"tilt_lead = {self.tilt_lead!r}: expected 0 to 0.5 s")
        for name in ("base_gain", "tilt_gain"):
            val = getattr(self, name)
            if not (isinstance(val, int | float) and np.isfinite(val) and 0 <= val <= 1.5):
                raise ConfigurationError(f"{name} = {val!r}: expected a number in [0, 1.5]")
        if not isinstance(self.enabled, bool):
            raise ConfigurationError(f"enabled = {self.enabled!r}: expected true or false")


def level_rotation_expr(R_B: Expr) -> Expr:
    """``R_psi``: the yaw of ``R_B`` without its tilt (3x3), symbolic."""
    c, s = R_B[0, 0], R_B[1, 0]
    n = ca.sqrt(c**2 + s**2 + 1e-18)
    c, s = c / n, s / n
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def reference_update_expr(
    robot: AerialManipulator,
    limits: Limits,
    centric: EffectorCentric,
    dt: float,
    s: Expr,
    sdot: Expr,
    p_B: Expr,
    R_B: Expr,
    omega: Expr,
) -> tuple[Expr, ...]:
    """Symbolic ``(s_next, p_B_d, p_E_D_plan, p_E_D_unclipped, p_E_D_d, q_d)``; shared by
    :func:`reference_update_function` and the C generator.

    Args:
        s: (6,) reference state before the period [m]; ``sdot``: (6,) the command [m/s].
        p_B: (3,) measured base position [m], inertial frame; ``R_B``: (3, 3) attitude.
    """
    x = s + dt * sdot
    plan = x[3:]
    if centric.enabled:
        band = ca.DM(centric.base_band)
        base = ca.fmin(ca.fmax(x[:3], p_B - band), p_B + band)
        base = ca.fmin(ca.fmax(base, ca.DM(limits.base_lower)), ca.DM(limits.base_upper))
        r_plan = robot.arm_in_body_expr(plan)
        # The attitude a lead time ahead, from the measured rate (first order).
        R_ahead = R_B + ca.DM(centric.tilt_lead) * ca.mtimes(skew(omega), R_B)
        tilt = ca.mtimes(R_ahead.T, ca.mtimes(level_rotation_expr(R_B), r_plan)) - r_plan
        body = centric.base_gain * ca.mtimes(R_B.T, base - p_B) + centric.tilt_gain * tilt
        unclipped = plan + ca.mtimes(ca.DM(robot.R_D_B).T, body)
    else:
        base = x[:3]
        unclipped = plan
    arm = ca.fmin(ca.fmax(unclipped, ca.DM(limits.arm_lower)), ca.DM(limits.arm_upper))
    q_d = robot.arm.ik_function(arm)[0]
    return ca.vertcat(base, plan), base, plan, unclipped, arm, q_d


def reference_update_function(
    robot: AerialManipulator, limits: Limits, centric: EffectorCentric, dt: float
) -> ca.Function:
    """``reference_update``: the update of one period as a named CasADi Function.

    Inputs: ``s`` (6) [m], ``sdot`` (6) [m/s], ``p_B`` (3) [m, measured], ``R_B`` (3x3,
    measured). Outputs: ``s_next`` (6) [m], ``p_B_d`` (3) [m], ``p_E_D_plan``,
    ``p_E_D_unclipped``, ``p_E_D_d`` (3 each) [m, Delta frame], ``q_d`` (3) [rad].
    """
    s, sdot = ca.SX.sym("s", 6), ca.SX.sym("sdot", 6)
    p_B, R_B, omega = ca.SX.sym("p_B", 3), ca.SX.sym("R_B", 3, 3), ca.SX.sym("omega", 3)
    outs = reference_update_expr(robot, limits, centric, dt, s, sdot, p_B, R_B, omega)
    return ca.Function(
        "reference_update",
        [s, sdot, p_B, R_B, omega],
        [ca.densify(o) for o in outs],
        UPDATE_INPUTS,
        UPDATE_OUTPUTS,
    )


__all__ = [
    "UPDATE_INPUTS",
    "UPDATE_OUTPUTS",
    "EffectorCentric",
    "level_rotation_expr",
    "reference_update_expr",
    "reference_update_function",
]
