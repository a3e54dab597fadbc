r"""Kinematics of the Delta parallel arm (paper Section II-B, after Lopez et al. 2006).

Convention (the Delta frame :math:`\Sigma_D`, origin at the centre of the fixed base, z
pointing *down*, away from the quadcopter, like the body and inertial frames)::

            top view (looking down +z)            side view of arm i (its own x-z plane)

                    arm 2 (240 deg)                 base     shoulder  q_i > 0 swings the
                        \                          centre     B_i      upper arm down
                         \                           o---------o-------- q_i = 0 (horizontal)
                          o---------- arm 1 (0 deg)  |          \  upper arm (L)
                         /        -> x               |           o elbow
                        /                            v z          \  forearm (l, a parallelogram)
                    arm 3 (120 deg)                                o effector joint P_i
                                                                   |
                                                           effector centre p (radius r_e)

The shoulders sit at angles 0, 120 and 240 degrees about the z-axis, at ``base_radius`` from
the centre; the forearm joints sit at ``effector_radius`` from the effector centre, at the
same angles. ``q_i = 0`` is the upper arm horizontal; positive ``q_i`` swings it down, away
from the base. ``p = fk(q)`` is the effector centre in the Delta frame [m].

Default dimensions: a representative small aerial Delta arm of the kind mounted under
quadcopters of the paper's class (0.44 kg moving mass, 0.56 kg base). The paper gives no
dimensions; we take a 0.09 m base radius (shoulders on a 0.18 m circle), 0.03 m effector
radius, 0.12 m upper arms, 0.26 m forearms and joint limits of -0.6 to 1.5 rad (servo travel).
The workspace then holds the box |x|, |y| <= 0.09 m, 0.19 <= z <= 0.29 m (a lateral reach of
+-0.09 m over a 0.10 m vertical stroke; the tests check it), in the range of the Delta arms
used in aerial manipulation research (e.g. Fumagalli et al. 2014; Cao et al. 2023).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from ..exceptions import AssemblyError, GeometryError, UnreachableError, check_finite
from ..fastfn import FastFunction
from ._cache import ParametersPickle
from ._trig import Expr, solve_cos_sin
from .fourbar import FourBar

ARM_ANGLES = (0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0)
"""Angles of the three arms about the Delta z-axis [rad]."""

# The elbow-out solution of the per-arm equation: the other branch folds the elbow inwards.
_IK_BRANCH = 1


@dataclass(frozen=True)
class DeltaGeometry:
    """Dimensions and joint limits of a Delta arm.

    Attributes:
        base_radius: distance from the base centre to each shoulder joint [m].
        effector_radius: distance from the effector centre to each forearm joint [m].
        upper_arm: length of each upper (driven) arm [m].
        forearm: length of each forearm parallelogram [m].
        q_min: lower joint limit, the same for every arm [rad].
        q_max: upper joint limit, the same for every arm [rad].
    """

    base_radius: float = 0.09
    effector_radius: float = 0.03
    upper_arm: float = 0.12
    forearm: float = 0.26
    q_min: float = -0.6
    q_max: float = 1.5

    def __post_init__(self) -> None:
        for name in ("base_radius", "effector_radius", "upper_arm", "forearm"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise GeometryError(f"{name} = {value!r} m: must be a positive length")
        if not self.q_min < self.q_max:
            raise GeometryError(
                f"joint limits q_min = {self.q_min} rad, q_max = {self.q_max} rad: "
                "q_min must be below q_max"
            )
        if self.forearm <= self.upper_arm * 0.5:
            raise GeometryError(
                f"forearm = {self.forearm} m is too short for upper_arm = {self.upper_arm} m; "
                "use forearm > upper_arm / 2"
            )


@dataclass
class DeltaArm(ParametersPickle):
    """A Delta arm: symbolic kinematics as named CasADi Functions, with numeric wrappers.

    Args:
        geometry: dimensions and joint limits; the documented defaults when ``None``.
        linkage: the four-bar linkage between each servo crank and its Delta joint, or
            ``None`` when the servos drive the joints directly.
    """

    geometry: DeltaGeometry = field(default_factory=DeltaGeometry)
    linkage: FourBar | None = None

    def __post_init__(self) -> None:
        if self.geometry is None:
            self.geometry = DeltaGeometry()

    # ---------------------------------------------------------------- symbolic model
    def _elbow_centres(self, q: Expr) -> list[Expr]:
        """Sphere centres for forward kinematics: elbow minus effector offset, per arm."""
        g = self.geometry
        centres = []
        for i, phi in enumerate(ARM_ANGLES):
            r = g.base_radius - g.effector_radius + g.upper_arm * ca.cos(q[i])
            centres.append(ca.vertcat(r * np.cos(phi), r * np.sin(phi), g.upper_arm * ca.sin(q[i])))
        return centres

    def _fk_expr(self, q: Expr) -> tuple[Expr, Expr]:
        """Effector position and the assembly discriminant (>= 0 when assemblable)."""
        c1, c2, c3 = self._elbow_centres(q)
        l2 = self.geometry.forearm**2
        # Trilateration of three spheres of equal radius l around c1, c2, c3.
        d12 = c2 - c1
        d = ca.norm_2(d12)
        ex = d12 / d
        d13 = c3 - c1
        i = ca.dot(ex, d13)
        ey_raw = d13 - i * ex
        j = ca.norm_2(ey_raw)
        ey = ey_raw / j
        ez = ca.cross(ex, ey)
        x = d / 2.0
        y = (i**2 + j**2) / (2.0 * j) - i * x / j
        disc = l2 - x**2 - y**2
        # The effector hangs below the shoulders: take the intersection with the larger z.
        zz = ca.sqrt(ca.fmax(disc, 0.0)) * ca.sign(ez[2])
        p = c1 + x * ex + y * ey + zz * ez
        return p, disc

    def _ik_expr(self, p: Expr) -> tuple[Expr, Expr]:
        """Joint angles and the per-arm solvability ratios (|ratio| <= 1 when solvable)."""
        g = self.geometry
        qs, ratios = [], []
        for phi in ARM_ANGLES:
            c, s = np.cos(phi), np.sin(phi)
            # The target expressed in the arm's own plane (rotated by -phi about z).
            x = c * p[0] + s * p[1]
            y = -s * p[0] + c * p[1]
            z = p[2]
            a = g.base_radius - g.effector_radius - x
            # |E - P|^2 = l^2 with E = (a + L cos q, -y, L sin q - z) relative to P.
            A = 2.0 * a * g.upper_arm
            B = -2.0 * z * g.upper_arm
            K = g.forearm**2 - g.upper_arm**2 - a**2 - y**2 - z**2
            qi, ratio = solve_cos_sin(A, B, K, _IK_BRANCH)
            qs.append(ca.atan2(ca.sin(qi), ca.cos(qi)))
            ratios.append(ratio)
        return ca.vertcat(*qs), ca.vertcat(*ratios)

    @cached_property
    def fk_function(self) -> ca.Function:
        """``delta_fk(q[3] rad) -> (p[3] m, disc)``: forward kinematics, Delta frame."""
        q = ca.SX.sym("q", 3)
        p, disc = self._fk_expr(q)
        return ca.Function("delta_fk", [q], [p, disc], ["q"], ["p", "disc"])

    @cached_property
    def ik_function(self) -> ca.Function:
        """``delta_ik(p[3] m) -> (q[3] rad, ratio[3])``: elbow-out inverse kinematics."""
        p = ca.SX.sym("p", 3)
        q, ratio = self._ik_expr(p)
        return ca.Function("delta_ik", [p], [q, ratio], ["p"], ["q", "ratio"])

    @cached_property
    def jacobian_function(self) -> ca.Function:
        """``delta_fk_jac(q[3] rad) -> J[3x3] m/rad``: dp/dq, from ``casadi.jacobian``."""
        q = ca.SX.sym("q", 3)
        p, _ = self._fk_expr(q)
        return ca.Function("delta_fk_jac", [q], [ca.jacobian(p, q)], ["q"], ["J"])

    # ---------------------------------------------------------------- numeric wrappers
    @cached_property
    def _fast(self) -> dict[str, FastFunction]:
        return {
            "fk": FastFunction(self.fk_function),
            "ik": FastFunction(self.ik_function),
            "jac": FastFunction(self.jacobian_function),
        }

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)``: (3,) joint limits [rad]."""
        g = self.geometry
        return np.full(3, g.q_min), np.full(3, g.q_max)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics.

        Args:
            q: (3,) joint angles [rad].

        Returns:
            (3,) effector centre in the Delta frame [m].

        Raises:
            AssemblyError: the arms cannot be assembled at these angles.
            MeasurementError: ``q`` is not a finite (3,) array.
        """
        q = check_finite("q", q, (3,))
        p, disc = self._fast["fk"](q)
        if float(disc[0]) < 0.0:
            raise AssemblyError(
                f"joint angles q = {q} rad cannot be assembled: the forearms "
                f"({self.geometry.forearm} m) do not reach a common point"
            )
        return p

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(3, 3) Jacobian dp/dq [m/rad] at joint angles ``q`` (3,) [rad]."""
        q = check_finite("q", q, (3,))
        return self._fast["jac"](q)[0]

    def _ik_raw(self, p: np.ndarray) -> tuple[np.ndarray, bool]:
        q, ratio = self._fast["ik"](p)
        lo, hi = self.joint_limits
        ok = bool(np.all(np.abs(ratio) <= 1.0) and np.all(q >= lo) and np.all(q <= hi))
        if ok:
            # The forward map takes the intersection below the elbows; a point above them
            # solves each arm's equation but is not a pose of this arm.
            p_back, disc = self._fast["fk"](q)
            ok = float(disc[0]) >= 0.0 and float(np.max(np.abs(p_back - p))) < 1e-9
        return q, ok

    def contains(self, p: np.ndarray) -> bool:
        """Whether the point ``p`` (3,) [m, Delta frame] is reachable within the joint limits."""
        p = check_finite("p", p, (3,))
        return self._ik_raw(p)[1]

    def ik(self, p: np.ndarray) -> np.ndarray:
        """Inverse kinematics (elbow-out branch).

        Args:
            p: (3,) effector centre in the Delta frame [m].

        Returns:
            (3,) joint angles [rad], within the joint limits.

        Raises:
            UnreachableError: ``p`` is outside the workspace; the error names the nearest
                reachable depth at the same lateral position.
            MeasurementError: ``p`` is not a finite (3,) array.
        """
        p = check_finite("p", p, (3,))
        q, ok = self._ik_raw(p)
        if not ok:
            raise UnreachableError(p, self.nearest_depth(p[:2], p[2]))
        return q

    def depth_range(self, xy: np.ndarray, samples: int = 400) -> tuple[float, float] | None:
        """The reachable depth interval ``(z_min, z_max)`` [m] above the lateral point ``xy``.

        Scans a depth grid and refines both ends by bisection; ``None`` when nothing is
        reachable at that lateral position.
        """
        xy = check_finite("xy", xy, (2,))
        g = self.geometry
        top = -g.upper_arm
        bottom = g.upper_arm + g.forearm
        zs = np.linspace(top, bottom, samples)
        inside = np.array([self._ik_raw(np.array([xy[0], xy[1], z]))[1] for z in zs])
        if not inside.any():
            return None
        idx = np.flatnonzero(inside)

        def refine(z_in: float, z_out: float) -> float:
            for _ in range(40):
                mid = 0.5 * (z_in + z_out)
                if self._ik_raw(np.array([xy[0], xy[1], mid]))[1]:
                    z_in = mid
                else:
                    z_out = mid
            return z_in

        lo_i, hi_i = idx[0], idx[-1]
        z_lo = zs[lo_i] if lo_i == 0 else refine(zs[lo_i], zs[lo_i - 1])
        z_hi = zs[hi_i] if hi_i == samples - 1 else refine(zs[hi_i], zs[hi_i + 1])
        return float(z_lo), float(z_hi)

    def nearest_depth(self, xy: np.ndarray, z: float) -> float | None:
        """The reachable depth nearest to ``z`` at lateral position ``xy`` [m], or ``None``."""
        rng = self.depth_range(xy)
        if rng is None:
            return None
        return float(np.clip(z, rng[0], rng[1]))

    # ---------------------------------------------------------------- servos
    @cached_property
    def servo_functions(self) -> tuple[ca.Function, ca.Function]:
        """``(joints_from_servos, servos_from_joints)``: the linkage applied to all three arms,
        each ``(angles[3] rad) -> (angles[3] rad, ratio[3])`` (real when ``|ratio| <= 1``)."""
        a = ca.SX.sym("a", 3)
        fns = []
        for name, arg, res, fn in (
            (
                "joints_from_servos",
                "theta",
                "q",
                None if self.linkage is None else self.linkage.joint_function,
            ),
            (
                "servos_from_joints",
                "q",
                "theta",
                None if self.linkage is None else self.linkage.crank_function,
            ),
        ):
            out: Expr
            ratio: Expr
            if fn is None:
                out, ratio = a, ca.DM.zeros(3)
            else:
                pairs = [fn(a[i]) for i in range(3)]
                out = ca.vertcat(*(p[0] for p in pairs))
                ratio = ca.vertcat(*(p[1] for p in pairs))
            fns.append(ca.Function(name, [a], [out, ca.densify(ratio)], [arg], [res, "ratio"]))
        return fns[0], fns[1]

    @cached_property
    def _fast_servo(self) -> tuple[FastFunction, FastFunction]:
        to_joints, to_servos = self.servo_functions
        return FastFunction(to_joints), FastFunction(to_servos)

    def _convert(self, which: int, name: str, angles: np.ndarray) -> np.ndarray:
        angles = check_finite(name, angles, (3,))
        out, ratio = self._fast_servo[which](angles)
        if np.any(np.abs(ratio) > 1.0):
            raise AssemblyError(
                f"the four-bar linkage cannot be assembled at {name} = {angles} rad"
            )
        return out

    def joints_from_servos(self, theta: np.ndarray) -> np.ndarray:
        """Delta joint angles (3,) [rad] from servo crank angles ``theta`` (3,) [rad].

        Raises:
            AssemblyError: the linkage cannot be assembled there.
        """
        return self._convert(0, "theta", theta)

    def servos_from_joints(self, q: np.ndarray) -> np.ndarray:
        """Servo crank angles (3,) [rad] that put the Delta joints at ``q`` (3,) [rad].

        Raises:
            AssemblyError: the linkage cannot reach these joint angles.
        """
        return self._convert(1, "q", q)

    def workspace_samples(self, n: int = 25) -> np.ndarray:
        """(m, 3) points of the workspace: fk over a joint grid within the limits [m]."""
        lo, hi = self.joint_limits
        grid = np.linspace(lo[0], hi[0], n)
        qs = np.array(np.meshgrid(grid, grid, grid)).reshape(3, -1)
        fk_map = self.fk_function.map(qs.shape[1])
        p, disc = fk_map(qs)
        p = np.asarray(p, dtype=float)
        ok = np.asarray(disc, dtype=float).ravel() >= 0
        return p[:, ok].T

    def centre(self) -> np.ndarray:
        """(3,) the symmetric pose at mid joint range, a natural home position [m]."""
        lo, hi = self.joint_limits
        return self.fk(0.5 * (lo + hi))


__all__ = ["ARM_ANGLES", "DeltaArm", "DeltaGeometry"]
