r"""An extended-state observer of Theorem 1's ``Delta``, for the tracking law to compensate.

Not in the paper (its Theorem 1 assumes ``||Delta|| <= delta_E`` and estimates nothing). The
model is the paper's, per axis: ``edot = u - pdot_O + Delta`` with ``e = p_E - p_O`` the
measured error and ``u`` the effector velocity the law commands. With ``Delta`` taken as a
slowly varying extra state, the observer of ``(e, Delta)`` advanced once per control period
``dt`` by forward Euler is

.. math::

    r_k = e_k - \hat e_k, \quad
    \hat e_{k+1} = \hat e_k + dt\,(u_k - \dot p_{O,k} + \hat\Delta_k + l_1 r_k), \quad
    \hat\Delta_{k+1} = \hat\Delta_k + dt\, l_2 r_k,

with ``l_1 = 2 omega_o`` and ``l_2 = omega_o^2``: both poles of the continuous observer at
``-omega_o`` (``omega_o``: :attr:`TrackingGains.observer_bandwidth
<casadi_am.tracking.gains.TrackingGains.observer_bandwidth>` [rad/s]); the discrete one has a
double pole at ``1 - omega_o dt``, stable and not oscillating for ``omega_o dt < 1``
(:func:`observer_gains` refuses more). It starts at ``hat e_0 = e_0`` (the task's initial
error, known exactly at reset: ``alpha(0) = e(0)``) and ``hat Delta_0 = 0``.

The law then commands ``u = pdot_E,d - hat Delta`` (:mod:`casadi_am.tracking.law`), so the
closed loop reads ``zdot = -Lambda z - K sigma + (Delta - hat Delta)``: Theorem 1 holds with
``delta_E`` a bound on the estimation error ``||Delta - hat Delta||`` instead of on
``||Delta||``, which every run records beside ``||Delta||`` (``delta_hat`` in the record,
``max_delta_error_norm`` in the metrics). At ``omega_o = 0`` the gains are zero, ``hat
Delta`` stays 0 and the law is the paper's to the last bit. ``docs/estimation.md`` gives the
tuning protocol and what was measured.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..exceptions import ConfigurationError
from ..model._trig import Expr

N_OBSERVER = 6
"""Size of the observer's state ``[hat e (3) [m]; hat Delta (3) [m/s]]``."""


def observer_gains(bandwidth: float, dt: float) -> np.ndarray:
    """``[l_1, l_2]`` (2,) [1/s, 1/s^2] of the observer at ``bandwidth`` [rad/s], period ``dt``.

    Raises:
        ConfigurationError: ``bandwidth dt >= 1`` (the discrete observer would oscillate or
            diverge), naming the largest bandwidth accepted at this period.
    """
    if bandwidth * dt >= 1.0:
        raise ConfigurationError(
            f"observer_bandwidth = {bandwidth} rad/s at a control period of {dt} s: the "
            f"discrete observer needs bandwidth * dt < 1, that is below {1.0 / dt:g} rad/s"
        )
    return np.array([2.0 * bandwidth, bandwidth**2])


def observer_initial(e0: np.ndarray) -> np.ndarray:
    """The observer's state (6,) at the task's start: ``hat e = e0`` [m], ``hat Delta = 0``."""
    return np.concatenate([np.asarray(e0, dtype=float), np.zeros(3)])


def observer_update_expr(
    state: Expr, gains: Expr, e: Expr, u: Expr, pdot_O: Expr, dt: Expr
) -> tuple[Expr, Expr]:
    """One period of the observer (module docstring), symbolic.

    Args:
        state: (6,) ``[hat e; hat Delta]`` at step ``k``.
        gains: (2,) ``[l_1, l_2]`` (:func:`observer_gains`).
        e: (3,) measured error ``p_E - p_O`` [m] at step ``k``.
        u: (3,) commanded effector velocity over the period [m/s].
        pdot_O: (3,) target velocity [m/s].
        dt: control period [s].

    Returns:
        The state at ``k + 1`` (6,) and ``hat Delta_k`` (3,) [m/s], the estimate in force over
        the period (the one the law compensated).
    """
    e_hat, delta_hat = state[0:3], state[3:6]
    r = e - e_hat
    e_next = e_hat + dt * (u - pdot_O + delta_hat + gains[0] * r)
    delta_next = delta_hat + dt * gains[1] * r
    return ca.vertcat(e_next, delta_next), delta_hat


__all__ = ["N_OBSERVER", "observer_gains", "observer_initial", "observer_update_expr"]
