r"""The planar four-bar linkage between a servo crank and a Delta joint (Shigley, Sec. 3.6).

Ground pivots ``O2 = (0, 0)`` (servo shaft) and ``O4 = (ground, 0)`` (Delta shoulder); the
crank of length ``crank`` turns by ``theta2`` about O2, the rocker (the Delta upper arm's
lever) of length ``rocker`` turns by ``theta4`` about O4, and the coupler of length
``coupler`` joins their ends::

          A  o-------- coupler --------o  B
            /                            \
     crank / theta2              theta4   \ rocker
          o---------------------------------o
         O2            ground               O4

The loop closure ``|B - A| = coupler`` is Freudenstein's equation
``K1 cos theta4 - K2 cos theta2 + K3 = cos(theta2 - theta4)`` with ``K1 = d/a``,
``K2 = d/c``, ``K3 = (a^2 - b^2 + c^2 + d^2) / (2ac)``; for a given input angle it is solved
in the form ``A cos x + B sin x = K`` (two solutions, the *open* and the *crossed* assembly
branch). Where two crank angles give the same joint angle on one branch, the inverse takes
the one nearer the servo's zero. The servo angle and the Delta joint angle are the linkage
angles less their offsets: ``theta2 = crank_angle + crank_offset`` and
``theta4 = joint_angle + joint_offset``.

Branch: ``"open"`` is the assembly in which crank and rocker lie on the same side of the
ground link and turn the same way (a near-parallelogram); ``"crossed"`` is the other one.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..exceptions import AssemblyError, GeometryError
from ._cache import ParametersPickle
from ._trig import solve_cos_sin

_BRANCH_SIGN = {"open": 1, "crossed": -1}


@dataclass(frozen=True)
class FourBar(ParametersPickle):
    """A planar four-bar linkage.

    Attributes:
        crank: crank length a, servo side [m].
        coupler: coupler length b [m].
        rocker: rocker length c, Delta joint side [m].
        ground: distance d between the two fixed pivots [m].
        crank_offset: linkage angle of the crank when the servo reads zero [rad].
        joint_offset: linkage angle of the rocker when the Delta joint reads zero [rad].
        branch: assembly branch, ``"open"`` or ``"crossed"``.

    The defaults are a near-parallelogram (servo and joint turn almost one to one), the
    usual way a Delta arm's servo is set off from its shoulder on an aerial manipulator; on
    the open branch they cover the default Delta arm's whole joint range (-0.6 to 1.5 rad)
    monotonically, with servo angles from -0.74 to 1.50 rad (checked by the tests).
    """

    crank: float = 0.030
    coupler: float = 0.058
    rocker: float = 0.032
    ground: float = 0.060
    crank_offset: float = np.pi / 2
    joint_offset: float = np.pi / 2
    branch: str = "open"

    def __post_init__(self) -> None:
        lengths = (self.crank, self.coupler, self.rocker, self.ground)
        if not all(np.isfinite(v) and v > 0 for v in lengths):
            raise GeometryError(f"four-bar lengths {lengths} m: every length must be positive")
        if max(lengths) >= sum(lengths) - max(lengths):
            raise GeometryError(
                f"four-bar lengths {lengths} m cannot close a loop: the longest link must be "
                "shorter than the sum of the other three"
            )
        if self.branch not in _BRANCH_SIGN:
            raise GeometryError(f"branch {self.branch!r}: expected one of {sorted(_BRANCH_SIGN)}")

    def _rocker_angle(self, theta2: ca.SX) -> tuple[ca.SX, ca.SX]:
        a, b, c, d = self.crank, self.coupler, self.rocker, self.ground
        # A - O4, then |c u(theta4) - (A - O4)| = b.
        px = a * ca.cos(theta2) - d
        py = a * ca.sin(theta2)
        k = (c**2 + px**2 + py**2 - b**2) / (2.0 * c)
        return solve_cos_sin(px, py, k, -_BRANCH_SIGN[self.branch])

    def _crank_angle(self, theta4: ca.SX) -> tuple[ca.SX, ca.SX]:
        a, b, c, d = self.crank, self.coupler, self.rocker, self.ground
        # B - O2, then |a u(theta2) - (B - O2)| = b: two candidate cranks. Keep the one
        # whose assembly on this branch gives back theta4, so the inverse is exact on
        # either branch whatever the link lengths.
        px = d + c * ca.cos(theta4)
        py = c * ca.sin(theta4)
        k = (a**2 + px**2 + py**2 - b**2) / (2.0 * a)
        cand_p, ratio = solve_cos_sin(px, py, k, 1)
        cand_m, _ = solve_cos_sin(px, py, k, -1)
        err_p = ca.fabs(_wrap(self._rocker_angle(cand_p)[0] - theta4))
        err_m = ca.fabs(_wrap(self._rocker_angle(cand_m)[0] - theta4))
        # Where both cranks assemble on this branch, the servo works near its zero.
        both = ca.logic_and(err_p < 1e-9, err_m < 1e-9)
        nearer_p = ca.fabs(_wrap(cand_p - self.crank_offset)) <= ca.fabs(
            _wrap(cand_m - self.crank_offset)
        )
        pick_p = ca.if_else(both, nearer_p, err_p <= err_m)
        return ca.if_else(pick_p, cand_p, cand_m), ratio

    @cached_property
    def joint_function(self) -> ca.Function:
        """``fourbar_joint(crank[rad]) -> (joint[rad], ratio)``; real when ``|ratio| <= 1``."""
        th = ca.SX.sym("crank")
        t4, ratio = self._rocker_angle(th + self.crank_offset)
        q = _wrap(t4 - self.joint_offset)
        return ca.Function("fourbar_joint", [th], [q, ratio], ["crank"], ["joint", "ratio"])

    @cached_property
    def crank_function(self) -> ca.Function:
        """``fourbar_crank(joint[rad]) -> (crank[rad], ratio)``; real when ``|ratio| <= 1``."""
        q = ca.SX.sym("joint")
        t2, ratio = self._crank_angle(q + self.joint_offset)
        th = _wrap(t2 - self.crank_offset)
        return ca.Function("fourbar_crank", [q], [th, ratio], ["joint"], ["crank", "ratio"])

    def joint_from_crank(self, crank_angle: float) -> float:
        """Delta joint angle [rad] for a servo crank angle [rad].

        Raises:
            AssemblyError: the linkage cannot be assembled at this crank angle.
        """
        q, ratio = self.joint_function(float(crank_angle))
        if abs(float(ratio)) > 1.0:
            raise AssemblyError(f"four-bar cannot be assembled at crank angle {crank_angle} rad")
        return float(q)

    def crank_from_joint(self, joint_angle: float) -> float:
        """Servo crank angle [rad] that puts the Delta joint at ``joint_angle`` [rad].

        Raises:
            AssemblyError: the linkage cannot reach this joint angle.
        """
        th, ratio = self.crank_function(float(joint_angle))
        if abs(float(ratio)) > 1.0:
            raise AssemblyError(f"four-bar cannot reach joint angle {joint_angle} rad")
        return float(th)


def _wrap(angle: ca.SX) -> ca.SX:
    """Wrap an angle to (-pi, pi]."""
    return ca.atan2(ca.sin(angle), ca.cos(angle))


__all__ = ["FourBar"]
