"""Small symbolic rotation helpers (numeric rotations use :mod:`scipy.spatial.transform`)."""

from __future__ import annotations

import casadi as ca

from ._trig import Expr


def skew(v: Expr) -> Expr:
    """The cross-product matrix ``[v]_x`` of a (3,) expression, so ``[v]_x w = v x w``."""
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


def quat_to_rotation(quat: Expr) -> Expr:
    """Rotation matrix (body to inertial) of a unit quaternion ``[w, x, y, z]``."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y**2 + z**2), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x**2 + z**2), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x**2 + y**2)),
    )


__all__ = ["quat_to_rotation", "skew"]
