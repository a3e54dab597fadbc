r"""The aerial kinematic chain: quadcopter base plus Delta arm (paper Section II-B, IV).

``p_E = p_B + R_B p_E^B`` and ``p_E^B = R_D^B p_E^D + p_C^B``, with ``p_E^D = fk(q)``. For the
allocation state ``s = [p_B; p_E^D]`` (6,), the Jacobian is ``J = dp_E/ds = [I_3, R_B R_D^B]``
(computed here by :func:`casadi.jacobian` from the chain, not typed in), and
``pdot_E = J sdot - [R_B p_E^B]_x omega`` with ``omega`` the base angular velocity expressed
in the *inertial* frame (``omega = R_B omega_body``; the gyroscope measures ``omega_body``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from ..exceptions import GeometryError, check_finite, check_rotation
from ..fastfn import FastFunction
from ._cache import ParametersPickle
from ._trig import Expr
from .delta import DeltaArm
from .fourbar import FourBar
from .rotations import skew


def _default_mount() -> np.ndarray:
    return np.array([0.0, 0.0, 0.06])


@dataclass
class AerialManipulator(ParametersPickle):
    """A quadcopter base carrying a Delta arm.

    Args:
        arm: the Delta arm; the default arm when ``None``.
        p_C_B: (3,) position of the Delta base centre in the body frame [m]. The default
            mounts it 0.06 m below the centre of gravity (body z points down).
        R_D_B: (3, 3) rotation from the Delta frame to the body frame; identity by default
            (Delta z along body z, down).
    """

    arm: DeltaArm = field(default_factory=DeltaArm)
    p_C_B: np.ndarray = field(default_factory=_default_mount)
    R_D_B: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        if self.arm is None:
            self.arm = DeltaArm()
        self.p_C_B = check_finite("p_C_B", self.p_C_B, (3,))
        self.R_D_B = check_finite("R_D_B", self.R_D_B, (3, 3))
        if not np.allclose(self.R_D_B @ self.R_D_B.T, np.eye(3), atol=1e-9):
            raise GeometryError(f"R_D_B = {self.R_D_B.tolist()} is not a rotation matrix")

    # ---------------------------------------------------------------- symbolic chain
    def end_effector_expr(self, p_B: Expr, R_B: Expr, p_E_D: Expr) -> Expr:
        """``p_E = p_B + R_B (R_D^B p_E^D + p_C^B)``, symbolic."""
        return p_B + ca.mtimes(R_B, self.arm_in_body_expr(p_E_D))

    def arm_in_body_expr(self, p_E_D: Expr) -> Expr:
        """``p_E^B = R_D^B p_E^D + p_C^B``, symbolic."""
        return ca.mtimes(ca.DM(self.R_D_B), p_E_D) + ca.DM(self.p_C_B)

    @cached_property
    def end_effector_function(self) -> ca.Function:
        """``aerial_fk(p_B[3] m, R_B[3x3], q[3] rad) -> p_E[3] m``: end-effector, inertial."""
        p_B = ca.SX.sym("p_B", 3)
        R_B = ca.SX.sym("R_B", 3, 3)
        q = ca.SX.sym("q", 3)
        p_E_D = self.arm.fk_function(q)[0]
        p_E = self.end_effector_expr(p_B, R_B, p_E_D)
        return ca.Function("aerial_fk", [p_B, R_B, q], [p_E], ["p_B", "R_B", "q"], ["p_E"])

    @cached_property
    def jacobian_function(self) -> ca.Function:
        """``allocation_jacobian(R_B[3x3]) -> J[3x6]``: dp_E/ds for ``s = [p_B; p_E^D]``."""
        s = ca.SX.sym("s", 6)
        R_B = ca.SX.sym("R_B", 3, 3)
        p_E = self.end_effector_expr(s[:3], R_B, s[3:])
        J = ca.jacobian(p_E, s)
        return ca.Function("allocation_jacobian", [R_B], [ca.densify(J)], ["R_B"], ["J"])

    @cached_property
    def velocity_function(self) -> ca.Function:
        """``ee_velocity(R_B, p_E_D[3] m, sdot[6] m/s, omega[3] rad/s) -> pdot_E[3] m/s``.

        ``pdot_E = J sdot - [R_B p_E^B]_x omega``, ``omega`` in the inertial frame.
        """
        R_B = ca.SX.sym("R_B", 3, 3)
        p_E_D = ca.SX.sym("p_E_D", 3)
        sdot = ca.SX.sym("sdot", 6)
        omega = ca.SX.sym("omega", 3)
        J = self.jacobian_function(R_B)
        r = ca.mtimes(R_B, self.arm_in_body_expr(p_E_D))
        v = ca.mtimes(J, sdot) - ca.mtimes(skew(r), omega)
        return ca.Function(
            "ee_velocity",
            [R_B, p_E_D, sdot, omega],
            [v],
            ["R_B", "p_E_D", "sdot", "omega"],
            ["pdot_E"],
        )

    # ---------------------------------------------------------------- numeric wrappers
    def end_effector(self, p_B: np.ndarray, R_B: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(3,) end-effector position [m], inertial frame, from base position ``p_B`` (3,) [m],
        attitude ``R_B`` (3, 3) (body to inertial) and Delta joints ``q`` (3,) [rad]."""
        p_B = check_finite("p_B", p_B, (3,))
        R_B = check_rotation("R_B", R_B)
        q = check_finite("q", q, (3,))
        return np.asarray(self.end_effector_function(p_B, R_B, q), dtype=float).ravel()

    def end_effector_from_state(self, s: np.ndarray, R_B: np.ndarray) -> np.ndarray:
        """(3,) end-effector position [m] from the allocation state ``s = [p_B; p_E^D]`` (6,)."""
        s = check_finite("s", s, (6,))
        p_E: np.ndarray = s[:3] + R_B @ (self.R_D_B @ s[3:] + self.p_C_B)
        return p_E

    def jacobian(self, R_B: np.ndarray) -> np.ndarray:
        """(3, 6) allocation Jacobian ``[I_3, R_B R_D^B]`` for attitude ``R_B`` (3, 3)."""
        return self._fast_jacobian(check_finite("R_B", R_B, (3, 3)))[0]

    @cached_property
    def _fast_jacobian(self) -> FastFunction:
        """``allocation_jacobian`` on buffers (called every period by the baselines)."""
        return FastFunction(self.jacobian_function)

    def end_effector_velocity(
        self, R_B: np.ndarray, p_E_D: np.ndarray, sdot: np.ndarray, omega: np.ndarray
    ) -> np.ndarray:
        """(3,) end-effector velocity [m/s]: ``J sdot - [R_B p_E^B]_x omega``.

        Args:
            R_B: (3, 3) attitude, body to inertial.
            p_E_D: (3,) effector position in the Delta frame [m].
            sdot: (6,) rate of the allocation state ``[pdot_B; pdot_E^D]`` [m/s].
            omega: (3,) angular velocity of the base in the inertial frame [rad/s].
        """
        args = (
            check_finite("R_B", R_B, (3, 3)),
            check_finite("p_E_D", p_E_D, (3,)),
            check_finite("sdot", sdot, (6,)),
            check_finite("omega", omega, (3,)),
        )
        return np.asarray(self.velocity_function(*args), dtype=float).ravel()


def default_robot() -> AerialManipulator:
    """The simulated platform: the default Delta arm driven through four-bar linkages (the
    robot of the shipped experiments, the simulator and the C generator)."""
    return AerialManipulator(arm=DeltaArm(linkage=FourBar()))


__all__ = ["AerialManipulator", "default_robot"]
