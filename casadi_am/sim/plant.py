r"""The simulated aerial manipulator: rigid body, motors, flight controller, servos, arm.

State ``x`` (30), in this order (constants ``X_*`` give the slices):

========  ====  =====================================================================
p         3     base position [m], inertial frame (z down)
v         3     base velocity [m/s]
quat      4     attitude quaternion ``[w, x, y, z]``, body to inertial
omega     3     body rates [rad/s], body frame
thrust    4     motor thrusts [N] (first-order lag behind the flight controller)
theta     3     servo crank angles [rad]
theta_dot 3     servo crank rates [rad/s]
i_v       3     the flight controller's velocity integrator
i_w       3     the flight controller's body-rate integrator
m_hat     1     the flight controller's hover-thrust estimate of the mass [kg] (constant
                when the estimator is off, ``FlightControllerGains.hover_thrust_gain`` 0)
========  ====  =====================================================================

Input ``u`` (34): ``p_B,d`` (3), velocity feed-forward (3), acceleration feed-forward (3)
[m/s^2], yaw set-point (1), servo crank
commands (3), wind velocity (3) [m/s], the flight controller's sensor noise held over
the period: position (3) [m], velocity (3) [m/s], gyroscope (3) [rad/s], an unmodelled
payload at the effector (1) [kg]: mass the plant carries and the flight controller does not
know about (it adds to the lumped moving mass; the controllers keep the nominal model), and
the true vehicle's parameters (8) as relative deviations from the nominal ones that the
flight controller and the kinematic controllers use (0: nominal; :data:`PLANT_PARAMETERS`,
drawn per flight by :mod:`casadi_am.sim.dispersion`).

Effects that make the base lag its reference (the paper's ``Delta``): the cascade itself,
first-order motor lag with saturation, translational drag against the wind, servo lag and
rate limits, and the arm's reaction on the base. The arm's moving mass and the payload,
``m_a``, are lumped at the effector, at ``r = p_C^B + R_D^B fk(q(theta))`` from the body
origin (the frame's centre of mass, inertia ``J_b``); with the rest of the vehicle they are
two bodies, exactly. With ``F`` the thrust and drag, ``m`` the whole mass, ``mu = m_a (m -
m_a) / m`` the reduced mass, ``P(r) = |r|^2 I - r r'`` and ``c = r_ddot + 2 omega x r_dot +
omega x (omega x r)``:

``(J_b + mu P(r)) omega_dot = tau - omega x J_b omega - (m_a / m) r x R'F - mu r x c``

``m a_B = F + m g e3 - m_a R (c + omega_dot x r)``

the rotation about the pair's common centre of mass (the weight exerts no torque about it)
and the base pushed back by the arm's whole acceleration relative to it. Both conserve the
pair's momentum and angular momentum when no force acts (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..exceptions import ConfigurationError
from ..model._trig import Expr
from ..model.chain import AerialManipulator
from ..model.platform import PlatformParameters
from ..model.rotations import quat_to_rotation
from .flight_controller import FlightControllerGains, flight_controller_expr, motor_geometry
from .plant_base import PlantInput

NX = 30
NU = 34
X_P, X_V, X_Q, X_W = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13)
X_T, X_TH, X_THD = slice(13, 17), slice(17, 20), slice(20, 23)
X_IV, X_IW, X_MH = slice(23, 26), slice(26, 29), slice(29, 30)
U_PD, U_VFF, U_AFF, U_YAW = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 10)
U_TH, U_WIND, U_NP, U_NV, U_NW = (slice(i, i + 3) for i in (10, 13, 16, 19, 22))
U_MP = slice(25, 26)
U_PAR = slice(26, 34)

PLANT_PARAMETERS = (
    "mass",
    "inertia_x",
    "inertia_y",
    "inertia_z",
    "motor_constant",
    "motor_time_constant",
    "servo_time_constant",
    "arm_mass",
)
"""The true vehicle's parameters in the input ``u[U_PAR]``, each a relative deviation from the
nominal value (``true = nominal (1 + d)``): the body's mass (quadcopter and arm base), its
three principal moments of inertia, the motors' thrust per command (the motor constant),
their time constant, the servos' position-loop time constant, and the arm's moving mass."""
K_MASS, K_INERTIA, K_MOTOR, K_MOTOR_TAU, K_SERVO_TAU, K_ARM = 0, slice(1, 4), 4, 5, 6, 7
"""Where each of :data:`PLANT_PARAMETERS` sits in the parameter vector."""


@dataclass(frozen=True)
class ServoParameters:
    """Position-controlled servos (hobby-class digital servos): a first-order position loop
    with a rate limit, ``rate_des = clip((theta_cmd - theta) / time_constant, +-rate_limit)``,
    whose speed follows ``rate_des`` with a short lag. The lag keeps the arm's acceleration,
    and so its reaction on the base, finite: with the speed jumping at a command step the
    acceleration impulse would be lost and only the deceleration after it felt by the base.

    Attributes:
        time_constant: position-loop time constant [s].
        rate_limit: largest crank speed [rad/s] (0.2 s per 60 deg).
        speed_lag: time constant of the servo's speed response [s].
    """

    time_constant: float = 0.05
    rate_limit: float = 5.2
    speed_lag: float = 0.01

    def __post_init__(self) -> None:
        for name in ("time_constant", "rate_limit", "speed_lag"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigurationError(f"servo {name} = {value!r}: expected a positive number")


def arm_offset_expr(robot: AerialManipulator, theta: Expr) -> Expr:
    """Effector position from the body origin, body frame, ``r(theta)`` [m]."""
    q = robot.arm.servo_functions[0](theta)[0]
    return robot.arm_in_body_expr(robot.arm.fk_function(q)[0])


def arm_offset_rates(
    robot: AerialManipulator, theta: Expr, theta_dot: Expr, theta_ddot: Expr | None = None
) -> tuple[Expr, Expr, Expr | None]:
    """``(r, r_dot, r_ddot)``: :func:`arm_offset_expr` and its first and (given
    ``theta_ddot``, else ``None``) second time derivatives, body frame [m, m/s, m/s^2], through
    the four-bar and the Delta kinematics by directional derivatives (much cheaper than full
    second-order Jacobians)."""
    r = arm_offset_expr(robot, theta)
    r_dot = ca.jtimes(r, theta, theta_dot)
    if theta_ddot is None:
        return r, r_dot, None
    return r, r_dot, ca.jtimes(r, theta, theta_ddot) + ca.jtimes(r_dot, theta, theta_dot)


def plant_ode(
    robot: AerialManipulator,
    platform: PlatformParameters,
    servo: ServoParameters,
    gains: FlightControllerGains,
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Symbolic ``(x, u, xdot)`` of the closed-loop plant (flight controller inside)."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    p, v, quat, w = x[X_P], x[X_V], x[X_Q], x[X_W]
    thrust, theta, theta_dot = x[X_T], x[X_TH], x[X_THD]
    i_v, i_w = x[X_IV], x[X_IW]
    R = quat_to_rotation(quat)
    payload = u[U_MP.start]
    k = 1.0 + u[U_PAR]  # the true parameters over the nominal ones
    m_arm = platform.arm_moving_mass * k[K_ARM]
    m = (platform.quad_mass + platform.arm_base_mass) * k[K_MASS] + m_arm + payload
    m_a = m_arm + payload
    g_vec = ca.DM([0.0, 0.0, platform.gravity])

    theta_ddot = servo_acceleration(servo, theta, theta_dot, u[U_TH], k[K_SERVO_TAU])

    r, r_dot, r_ddot = arm_offset_rates(robot, theta, theta_dot, theta_ddot)
    assert r_ddot is not None
    # The effector's acceleration relative to the base, but for omega_dot x r (body frame).
    c_acc = r_ddot + 2.0 * ca.cross(w, r_dot) + ca.cross(w, ca.cross(w, r))

    geom = ca.DM(motor_geometry(platform))
    wrench = ca.mtimes(geom, thrust)
    f_thrust = -wrench[0] * R[:, 2]
    f_drag = -platform.drag_coefficient * (v - u[U_WIND])
    J_b = ca.diag(ca.DM(platform.inertia_diag) * k[K_INERTIA])
    a_B, w_dot = two_body_accelerations(
        m, m_a, J_b, R, w, r, c_acc, f_thrust + f_drag, wrench[1:], g_vec
    )

    # Flight controller on noisy measurements (its accelerometer: the base's true a_z).
    motors_cmd, di_v, di_w, dm_hat = flight_controller_expr(
        gains,
        platform,
        p + u[U_NP],
        v + u[U_NV],
        R,
        w + u[U_NW],
        i_v,
        i_w,
        u[U_PD],
        u[U_VFF],
        u[U_AFF],
        u[U_YAW],
        x[X_MH.start],
        a_B[2],
    )
    motors_cmd = ca.fmin(ca.fmax(motors_cmd, 0.0), platform.max_thrust_per_motor)
    motor_tau = platform.motor_time_constant * k[K_MOTOR_TAU]
    thrust_dot = (k[K_MOTOR] * motors_cmd - thrust) / motor_tau

    omega_quat = ca.vertcat(
        ca.horzcat(0, -w[0], -w[1], -w[2]),
        ca.horzcat(w[0], 0, w[2], -w[1]),
        ca.horzcat(w[1], -w[2], 0, w[0]),
        ca.horzcat(w[2], w[1], -w[0], 0),
    )
    # The last term holds |quat| at 1 against integration drift.
    quat_dot = 0.5 * ca.mtimes(omega_quat, quat) + 2.0 * (1.0 - ca.sumsqr(quat)) * quat
    xdot = ca.vertcat(
        v, a_B, quat_dot, w_dot, thrust_dot, theta_dot, theta_ddot, di_v, di_w, dm_hat
    )
    return x, u, xdot


def two_body_accelerations(
    m: Expr,
    m_a: Expr,
    J_b: Expr,
    R: Expr,
    w: Expr,
    r: Expr,
    c: Expr,
    force: Expr,
    torque: Expr,
    g_vec: Expr,
) -> tuple[Expr, Expr]:
    """``(a_B, omega_dot)``: the base's acceleration (inertial, (3,) [m/s^2]) and its angular
    acceleration (body, (3,) [rad/s^2]) of the frame (inertia ``J_b`` (3, 3) [kg m^2] about
    the body origin, its centre of mass) and a point mass ``m_a`` [kg] at ``r`` (body, [m]),
    ``m`` [kg] the pair's mass, ``c`` (body, [m/s^2]) the point's acceleration relative to
    the frame but for ``omega_dot x r``, ``force`` the thrust and drag (inertial, [N]),
    ``torque`` the rotors' (body, [N m]); the module's equations."""
    mu = m_a * (m - m_a) / m  # the reduced mass
    P_r = ca.sumsqr(r) * ca.SX.eye(3) - ca.mtimes(r, r.T)
    rhs = (
        torque
        - (m_a / m) * ca.cross(r, ca.mtimes(R.T, force))
        - mu * ca.cross(r, c)
        - ca.cross(w, ca.mtimes(J_b, w))
    )
    w_dot = ca.solve(J_b + mu * P_r, rhs)
    a_B = (force + m * g_vec - m_a * ca.mtimes(R, c + ca.cross(w_dot, r))) / m
    return a_B, w_dot


def servo_acceleration(
    servo: ServoParameters,
    theta: Expr,
    theta_dot: Expr,
    theta_cmd: Expr,
    time_constant_factor: Expr | float = 1.0,
) -> Expr:
    """``theta_ddot`` of the servo (see :class:`ServoParameters`), its position loop's time
    constant ``time_constant_factor`` times the nominal one."""
    tau = servo.time_constant * time_constant_factor
    rate_des = ca.fmin(ca.fmax((theta_cmd - theta) / tau, -servo.rate_limit), servo.rate_limit)
    return (rate_des - theta_dot) / servo.speed_lag


def plant_outputs_function(robot: AerialManipulator) -> ca.Function:
    """``plant_outputs(x) -> (p_E, pdot_E, R_B, q, omega)``: true end-effector position and
    velocity [m, m/s], attitude, Delta joints [rad], inertial angular velocity [rad/s]."""
    x = ca.SX.sym("x", NX)
    R = quat_to_rotation(x[X_Q] / ca.norm_2(x[X_Q]))
    r, r_dot, _ = arm_offset_rates(robot, x[X_TH], x[X_THD])
    w_inertial = ca.mtimes(R, x[X_W])
    p_E = x[X_P] + ca.mtimes(R, r)
    pdot_E = x[X_V] + ca.cross(w_inertial, ca.mtimes(R, r)) + ca.mtimes(R, r_dot)
    q = robot.arm.servo_functions[0](x[X_TH])[0]
    return ca.Function(
        "plant_outputs",
        [x],
        [p_E, pdot_E, R, q, w_inertial],
        ["x"],
        ["p_E", "pdot_E", "R_B", "q", "omega"],
    )


def plant_step_function(
    robot: AerialManipulator,
    platform: PlatformParameters,
    servo: ServoParameters,
    gains: FlightControllerGains,
    dt: float,
    substeps: int,
) -> ca.Function:
    """``plant_step(x0, u) -> xf``: one control period, fixed-step RK4 (CasADi ``rk``)."""
    x, u, xdot = plant_ode(robot, platform, servo, gains)
    integ = ca.integrator(
        "plant_rk4",
        "rk",
        {"x": x, "p": u, "ode": xdot},
        0.0,
        dt,
        {"number_of_finite_elements": substeps, "simplify": True},
    )
    x0, uu = ca.MX.sym("x0", NX), ca.MX.sym("u", NU)
    xf = integ(x0=x0, p=uu)["xf"]
    return ca.Function("plant_step", [x0, uu], [xf], ["x0", "u"], ["xf"])


def fill_input(v: np.ndarray, u: PlantInput) -> np.ndarray:
    """Write ``u`` into the input vector ``v`` (``NU``,) in the layout above; returns ``v``."""
    v[U_PD], v[U_VFF], v[U_AFF], v[U_YAW] = u.p_B_d, u.v_B_ff, u.a_B_ff, u.yaw
    v[U_TH], v[U_WIND] = u.theta_cmd, u.wind
    v[U_NP], v[U_NV], v[U_NW] = u.noise_position, u.noise_velocity, u.noise_gyro
    v[U_MP] = u.payload
    v[U_PAR] = u.params
    return v


def true_parameters(params: np.ndarray | None) -> np.ndarray:
    """The true vehicle's parameter deviations (8,) (:data:`PLANT_PARAMETERS`): ``params``,
    or zeros, the nominal vehicle, for ``None``."""
    return np.zeros(len(PLANT_PARAMETERS)) if params is None else np.asarray(params, dtype=float)


def true_mass(platform: PlatformParameters, payload: float, params: np.ndarray) -> float:
    """The true vehicle's mass [kg] with ``payload`` [kg] and the parameter deviations
    ``params`` (:data:`PLANT_PARAMETERS`)."""
    k = 1.0 + np.asarray(params, dtype=float)
    body = (platform.quad_mass + platform.arm_base_mass) * k[K_MASS]
    return float(body + platform.arm_moving_mass * k[K_ARM] + payload)


def hover_state(
    platform: PlatformParameters,
    p_B: np.ndarray,
    theta: np.ndarray,
    payload: float = 0.0,
    gains: FlightControllerGains | None = None,
    params: np.ndarray | None = None,
    v_B: np.ndarray | None = None,
    R_B: np.ndarray | None = None,
) -> np.ndarray:
    """(30,) state hovering at ``p_B`` [m], level, servos at ``theta`` [rad], at rest, with
    ``payload`` [kg] at the effector, on the true vehicle of ``params`` (nominal by default;
    see :func:`hover_integrator`, and :func:`hover_estimate` for the flight controller's
    mass); moving at ``v_B`` [m/s] and tilted to ``R_B`` where given."""
    k = true_parameters(params)
    x = np.zeros(NX)
    x[X_P] = p_B
    x[X_Q] = [1.0, 0.0, 0.0, 0.0] if R_B is None else np.roll(_quat_xyzw(R_B), 1)
    if v_B is not None:
        x[X_V] = v_B
    x[X_T] = true_mass(platform, payload, k) * platform.gravity / 4.0
    x[X_TH] = theta
    gains = gains or FlightControllerGains()
    x[X_IV] = hover_integrator(platform, gains, payload, params)
    x[X_MH] = hover_estimate(platform, gains, payload, params)
    return x


def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    """The unit quaternion ``[x, y, z, w]`` of the rotation matrix ``R`` (SciPy's order)."""
    from scipy.spatial.transform import Rotation

    quat: np.ndarray = Rotation.from_matrix(R).as_quat()
    return quat


def hover_integrator(
    platform: PlatformParameters,
    gains: FlightControllerGains,
    payload: float,
    params: np.ndarray | None = None,
) -> np.ndarray:
    """(3,) the flight controller's velocity integrator after hovering long with an unmodelled
    ``payload`` [kg] on the true vehicle of ``params`` (:data:`PLANT_PARAMETERS`; nominal by
    default): it holds what the nominal thrust does not, ``m a_z = -(m_true / k_T - m) g``
    with the true mass ``m_true`` and motor constant ``k_T`` (the vehicle hovered before the
    task starts; the integrator is within its bound for an excess up to
    ``vel_i_max vel_i_z m / g``, 4.6 kg with the defaults). With the hover-thrust estimator
    on, the estimate holds it (:func:`hover_estimate`) and the integrator is zero."""
    m = platform.total_mass
    i_v = np.zeros(3)
    if gains.hover_thrust_gain > 0:  # the estimator holds it (hover_estimate)
        return i_v
    # Nominal: the payload alone (the same arithmetic as always).
    excess = payload if params is None else hover_mass(platform, payload, params) - m
    i_v[2] = -excess * platform.gravity / (m * gains.vel_i[1])
    return np.clip(i_v, -gains.vel_i_max, gains.vel_i_max)


def hover_estimate(
    platform: PlatformParameters,
    gains: FlightControllerGains,
    payload: float,
    params: np.ndarray | None = None,
) -> float:
    """The flight controller's mass [kg] after hovering long: with the hover-thrust estimator
    on, what the thrust per command needs, ``m_true / k_T`` (its steady state, the innovation
    zero at hover); off, the nominal mass (the state is then unused)."""
    if gains.hover_thrust_gain <= 0:
        return platform.total_mass
    return hover_mass(platform, payload, true_parameters(params))


def hover_mass(platform: PlatformParameters, payload: float, params: np.ndarray) -> float:
    """``m_true / k_T`` [kg]: the mass the nominal thrust per command must be scaled by to
    hover the true vehicle of ``params`` (:data:`PLANT_PARAMETERS`) with ``payload`` [kg]."""
    return true_mass(platform, payload, params) / (1.0 + float(params[K_MOTOR]))


__all__ = [
    "K_ARM",
    "K_INERTIA",
    "K_MASS",
    "K_MOTOR",
    "K_MOTOR_TAU",
    "K_SERVO_TAU",
    "NU",
    "NX",
    "PLANT_PARAMETERS",
    "U_AFF",
    "U_MP",
    "U_NP",
    "U_NV",
    "U_NW",
    "U_PAR",
    "U_PD",
    "U_TH",
    "U_VFF",
    "U_WIND",
    "U_YAW",
    "X_IV",
    "X_IW",
    "X_MH",
    "X_P",
    "X_Q",
    "X_T",
    "X_TH",
    "X_THD",
    "X_V",
    "X_W",
    "ServoParameters",
    "arm_offset_expr",
    "arm_offset_rates",
    "fill_input",
    "hover_estimate",
    "hover_integrator",
    "hover_mass",
    "hover_state",
    "plant_ode",
    "plant_outputs_function",
    "plant_step_function",
    "servo_acceleration",
    "true_mass",
    "true_parameters",
]
