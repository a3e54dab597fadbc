r"""A PX4-style cascaded flight controller, symbolic, evaluated inside the plant ODE.

position (P, with velocity feed-forward) -> velocity (PI, with acceleration feed-forward, as
PX4's trajectory set-points carry position, velocity and acceleration) -> thrust vector and attitude
set-point (tilt limited) -> attitude (P on the geometric error) -> body rates (P with
gyroscopic feed-forward) -> mixer (quad X). The gains are PX4's defaults for the outer loops
(``MPC_XY_P`` 0.95, ``MPC_Z_P`` 1.0, ``MPC_XY_VEL_P_ACC`` 1.8, ``MPC_XY_VEL_I_ACC`` 0.4,
``MPC_Z_VEL_P_ACC`` 4.0, ``MPC_Z_VEL_I_ACC`` 2.0, ``MC_ROLL_P``/``MC_PITCH_P`` 6.5,
``MC_YAW_P`` 2.8, tilt 35 deg) and, for the rate loop, a gain sized to the motor lag (a
damping ratio of 0.7 with the 30 ms motor time constant), as one tunes a 650-class frame,
with PX4's ratio of integral to proportional rate gain (``MC_ROLLRATE_I / MC_ROLLRATE_P``
= 0.2 / 0.15), which removes the standing tilt a shifted centre of mass would leave.
None of them is tuned to a result of this project.

**Hover-thrust estimator** (``hover_thrust_gain``, off by default), as PX4's multicopter
position control runs one (``mc_hover_thrust_estimator``): the flight controller maps the
commanded acceleration to thrust with an estimated mass ``m_hat`` instead of the nominal one.
From the measured vertical acceleration ``a_z`` (z down) and the commanded collective thrust
``T``, the innovation ``nu = a_z - (g - T R_33 / m_hat)`` is what the mass estimate does not
explain, and ``m_hat`` follows it, ``m_hat_dot = k m_hat nu / g``: near hover a first-order
convergence at rate ``k`` [1/s] (``d nu / d m_hat = -g / m_hat``). PX4 runs a one-state Kalman
filter on the hover thrust; this is its deterministic gradient form, one gain instead of two
noise densities. As PX4 does when its estimate changes, the vertical velocity integrator
hands over what the estimate takes up, ``i_v,z_dot -= m_hat_dot (a_sp,z - g) / (m_hat
k_i,z)``, so that the thrust is continuous and the integrator is left for the transients
(``hover_thrust_handover``, on by default). Measured on the CasADi plant hovering when 0.3 kg
is attached (``k`` = 1 / s): with the hand-over the base sags as far as without an estimator
(9.2 against 9.3 cm, back within 1.5 mm after 10.8 s in both: the thrust then rises at the
integrator's rate, the estimate only taking over its content); without it the estimate acts
as a second integrator on the acceleration (5.2 cm, 1.7 cm of overshoot; 2.8 cm at ``k`` =
3 / s). Off (``k = 0``), ``m_hat`` is unused and the thrust scaling is the nominal mass's.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..exceptions import ConfigurationError, is_real
from ..model._trig import Expr
from ..model.platform import FLIGHT_CONTROLLER_TILT, PlatformParameters


@dataclass(frozen=True)
class FlightControllerGains:
    """Gains and limits of the cascaded flight controller.

    Attributes:
        pos_p: (x/y, z) position gain [1/s].
        vel_p: (x/y, z) velocity proportional gain [1/s].
        vel_i: (x/y, z) velocity integral gain [1/s^2].
        vel_i_max: bound on the velocity integrator [m/s * s].
        vel_max: (x/y, z) velocity set-point limit [m/s].
        tilt_max: largest tilt of the thrust vector [rad].
        att_p: (roll, pitch, yaw) attitude gain [1/s].
        rate_p: (roll, pitch, yaw) rate gain [1/s].
        rate_i: (roll, pitch, yaw) rate integral gain [1/s^2].
        rate_i_max: bound on the rate integrator [rad].
        rate_max: (roll/pitch, yaw) body-rate set-point limit [rad/s].
        hover_thrust_gain: rate ``k`` [1/s] of the hover-thrust (mass) estimator (module
            docstring); 0, the default: no estimator, the nominal mass.
        hover_thrust_handover: the velocity integrator hands over what the estimate takes
            up (PX4's; module docstring); false: the estimate adds to it.
    """

    pos_p: tuple[float, float] = (0.95, 1.0)
    vel_p: tuple[float, float] = (1.8, 4.0)
    vel_i: tuple[float, float] = (0.4, 2.0)
    vel_i_max: float = 2.0
    vel_max: tuple[float, float] = (3.0, 1.5)
    tilt_max: float = FLIGHT_CONTROLLER_TILT
    att_p: tuple[float, float, float] = (6.5, 6.5, 2.8)
    rate_p: tuple[float, float, float] = (17.0, 17.0, 8.0)
    rate_i: tuple[float, float, float] = (22.7, 22.7, 10.7)
    rate_i_max: float = 0.3
    rate_max: tuple[float, float] = (np.deg2rad(220.0), np.deg2rad(200.0))
    hover_thrust_gain: float = 0.0
    hover_thrust_handover: bool = True

    def __post_init__(self) -> None:
        k = self.hover_thrust_gain
        if not (is_real(k) and k >= 0):
            raise ConfigurationError(
                f"hover_thrust_gain = {k!r}: expected a non-negative number [1/s] (0: off)"
            )
        if not isinstance(self.hover_thrust_handover, bool):
            raise ConfigurationError(
                f"hover_thrust_handover = {self.hover_thrust_handover!r}: expected true or false"
            )


def rotor_positions(platform: PlatformParameters) -> np.ndarray:
    """(4, 3) the rotors' positions in the FRD body frame [m], a quad X in PX4's order:
    motor 1 front-right, 2 rear-left, 3 front-left, 4 rear-right, in the centre's plane."""
    a = platform.arm_length / np.sqrt(2.0)
    return np.array([[a, a, 0.0], [-a, -a, 0.0], [a, -a, 0.0], [-a, a, 0.0]])


def motor_geometry(platform: PlatformParameters) -> np.ndarray:
    """(4, 4) map from motor thrusts [N] to ``[total thrust N; roll, pitch, yaw torque N m]``.

    The rotors at :func:`rotor_positions`; 1 and 2 spin one way, 3 and 4 the other. A thrust
    ``T`` at ``(x, y)`` acts along ``-z``, so it gives roll torque ``-y T`` and pitch torque
    ``x T``.
    """
    xy = rotor_positions(platform)[:, :2]
    spin = np.array([1.0, 1.0, -1.0, -1.0])
    k_yaw = 0.016  # rotor torque-to-thrust ratio [m], typical of 15-inch propellers
    return np.vstack([np.ones(4), -xy[:, 1], xy[:, 0], k_yaw * spin])


def vee(M: Expr) -> Expr:
    """The vector of a skew-symmetric (3, 3) expression."""
    return ca.vertcat(M[2, 1], M[0, 2], M[1, 0])


def _saturate_norm(v: Expr, limit: float) -> Expr:
    norm = ca.sqrt(ca.sumsqr(v) + 1e-12)
    return v * ca.fmin(1.0, limit / norm)


def flight_controller_expr(
    gains: FlightControllerGains,
    platform: PlatformParameters,
    p: Expr,
    v: Expr,
    R: Expr,
    omega_b: Expr,
    i_v: Expr,
    i_w: Expr,
    p_d: Expr,
    v_ff: Expr,
    a_ff: Expr,
    yaw_d: Expr,
    m_hat: Expr,
    a_z: Expr,
) -> tuple[Expr, Expr, Expr, Expr]:
    """Motor thrust commands (4) [N], the rates of the velocity and body-rate integrators
    (3 each) and of the hover-thrust estimator's mass (1) [kg/s] (zero when it is off).

    Args:
        p, v: measured position [m] and velocity [m/s], inertial frame (z down).
        R: attitude, body to inertial.
        omega_b: measured body rates [rad/s].
        i_v: velocity-error integrator state.
        i_w: body-rate-error integrator state.
        p_d, v_ff, a_ff: position set-point [m], velocity [m/s] and acceleration
            [m/s^2] feed-forward.
        yaw_d: yaw set-point [rad].
        m_hat: the hover-thrust estimator's mass [kg] (used only when it is on).
        a_z: measured vertical acceleration [m/s^2], inertial frame (z down).
    """
    estimating = gains.hover_thrust_gain > 0
    m = m_hat if estimating else platform.total_mass
    g = platform.gravity
    kp = ca.DM([gains.pos_p[0], gains.pos_p[0], gains.pos_p[1]])
    kv = ca.DM([gains.vel_p[0], gains.vel_p[0], gains.vel_p[1]])
    ki = ca.DM([gains.vel_i[0], gains.vel_i[0], gains.vel_i[1]])
    v_sp = v_ff + kp * (p_d - p)
    v_sp = ca.vertcat(
        _saturate_norm(v_sp[:2], gains.vel_max[0]),
        ca.fmin(ca.fmax(v_sp[2], -gains.vel_max[1]), gains.vel_max[1]),
    )
    e_v = v_sp - v
    # Anti-windup: the integrator stops growing at its bound.
    di_v = _anti_windup(i_v, e_v, gains.vel_i_max)
    a_sp = a_ff + kv * e_v + ki * i_v
    f_des = m * (a_sp - ca.DM([0.0, 0.0, g]))
    # Tilt limit: the horizontal part of the thrust vector is at most tan(tilt) of the vertical.
    f_z = ca.fmin(f_des[2], -0.1 * m * g)
    f_xy = _saturate_norm(f_des[:2], float(np.tan(gains.tilt_max)) * -f_z)
    f_des = ca.vertcat(f_xy, f_z)
    b3_d = -f_des / ca.norm_2(f_des)
    thrust = -ca.dot(f_des, R[:, 2])
    b1_c = ca.vertcat(ca.cos(yaw_d), ca.sin(yaw_d), 0.0)
    b2_d = ca.cross(b3_d, b1_c)
    b2_d = b2_d / ca.norm_2(b2_d)
    b1_d = ca.cross(b2_d, b3_d)
    R_d = ca.horzcat(b1_d, b2_d, b3_d)
    e_R = 0.5 * vee(ca.mtimes(R_d.T, R) - ca.mtimes(R.T, R_d))
    w_sp = -ca.DM(gains.att_p) * e_R
    w_sp = ca.vertcat(
        _saturate_norm(w_sp[:2], gains.rate_max[0]),
        ca.fmin(ca.fmax(w_sp[2], -gains.rate_max[1]), gains.rate_max[1]),
    )
    J = ca.DM(platform.inertia)
    e_w = w_sp - omega_b
    di_w = _anti_windup(i_w, e_w, gains.rate_i_max)
    tau = ca.mtimes(J, ca.DM(gains.rate_p) * e_w + ca.DM(gains.rate_i) * i_w) + ca.cross(
        omega_b, ca.mtimes(J, omega_b)
    )
    mix = ca.DM(np.linalg.inv(motor_geometry(platform)))
    motors = ca.mtimes(mix, ca.vertcat(thrust, tau))
    dm_hat: Expr = ca.DM.zeros(1)
    if estimating:
        nu = a_z - (g - thrust * R[2, 2] / m_hat)
        dm_hat = gains.hover_thrust_gain * m_hat * nu / g
        if gains.hover_thrust_handover:  # what the estimate takes up (PX4's bumpless update)
            handover = -dm_hat * (a_sp[2] - g) / (m_hat * gains.vel_i[1])
            di_v = ca.vertcat(di_v[:2], di_v[2] + handover)
    return motors, di_v, di_w, dm_hat


def _anti_windup(state: Expr, error: Expr, bound: float) -> Expr:
    """Integrator rate that stops growing at ``|state| = bound``."""
    at_bound = ca.fabs(state) >= bound
    return ca.if_else(at_bound * (ca.sign(error) == ca.sign(state)), 0.0, error)


__all__ = [
    "FlightControllerGains",
    "flight_controller_expr",
    "motor_geometry",
    "rotor_positions",
    "vee",
]
