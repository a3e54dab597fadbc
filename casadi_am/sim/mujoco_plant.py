r"""A second plant whose physics the project did not write: MuJoCo, with the closed-chain
Delta arm (:mod:`casadi_am.sim.mujoco_model`), behind :class:`~casadi_am.sim.plant_base.Plant`.

What is shared with :class:`~casadi_am.sim.casadi_plant.CasadiPlant` (one definition each):
the flight-controller cascade (:func:`~casadi_am.sim.flight_controller.flight_controller_expr`),
the servo model (:func:`~casadi_am.sim.plant.servo_acceleration`) and the four-bar linkage,
evaluated once per MuJoCo step by one CasADi Function, ``mujoco_actuation``, on buffers; the
translational drag against the wind; and the motor lag (MuJoCo's first-order actuator filter
with the platform's time constant). What MuJoCo computes: the rigid-body dynamics of the base
and of every arm link (distributed masses and inertias, the reaction of the arm on the base
through the closed kinematic chain, gravity on each link), and the loop closures.

The flight controller's integrators and the servo's crank angle and speed advance with the
MuJoCo step by explicit (semi-implicit for the servo) Euler; the CasADi plant integrates the
same equations by RK4. Frames and outputs are those of the CasADi plant.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..exceptions import ConfigurationError
from ..fastfn import FastFunction
from ..model.chain import AerialManipulator
from ..model.platform import PlatformParameters
from ..model.rotations import quat_to_rotation
from .flight_controller import FlightControllerGains, flight_controller_expr
from .mujoco_model import MujocoSettings, build_mjcf, delta_pose
from .plant import (
    K_ARM,
    K_INERTIA,
    K_MASS,
    K_MOTOR,
    K_MOTOR_TAU,
    K_SERVO_TAU,
    NU,
    U_AFF,
    U_NP,
    U_NV,
    U_NW,
    U_PAR,
    U_PD,
    U_TH,
    U_VFF,
    U_WIND,
    U_YAW,
    ServoParameters,
    fill_input,
    hover_estimate,
    hover_integrator,
    servo_acceleration,
    true_mass,
    true_parameters,
)
from .plant_base import Plant, PlantInput, PlantOutputs

# The controllers' state carried beside MuJoCo's: velocity and rate integrators, servo
# crank angles and speeds, the hover-thrust estimate of the mass [kg] and the accelerometer's
# last vertical reading [m/s^2] (the base's acceleration of the last MuJoCo step).
_C_IV, _C_IW, _C_TH, _C_THD = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
_C_MH, _C_AZ = 12, 13
_NC = 14


def import_mujoco() -> Any:
    """``import mujoco`` (the ``mujoco`` extra), with its offscreen OpenGL back end defaulting
    to EGL (headless; MuJoCo reads ``MUJOCO_GL`` once, at its first import, so it is set
    here, before any import of MuJoCo by this package, unless the user set it)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco


def actuation_function(
    robot: AerialManipulator,
    platform: PlatformParameters,
    servo: ServoParameters,
    gains: FlightControllerGains,
    settings: MujocoSettings,
) -> ca.Function:
    """``mujoco_actuation(sensors[13], c[14], u[NU]) -> (ctrl[7], c_next[14], force[3])``:
    one MuJoCo step of the flight controller and the servos.

    ``sensors`` = base position [m], velocity [m/s] (inertial), quaternion ``[w, x, y, z]``,
    body rates [rad/s]; ``c`` = velocity integrator, rate integrator, crank angles [rad],
    crank speeds [rad/s], the hover-thrust estimate [kg], the last vertical acceleration
    [m/s^2] (passed through: the step writes MuJoCo's after it); ``u`` the CasADi plant's
    input layout. ``ctrl`` = the four motor
    thrust commands [N] (clipped to the motors' range) and the three shoulder servo inputs
    ``k_p q_ref + k_d qdot_ref`` [N m]; ``force`` the drag on the base [N], inertial frame.
    """
    h = settings.timestep
    sens = ca.SX.sym("sensors", 13)
    c = ca.SX.sym("c", _NC)
    u = ca.SX.sym("u", NU)
    p, v, quat, w = sens[0:3], sens[3:6], sens[6:10], sens[10:13]
    R = quat_to_rotation(quat / ca.norm_2(quat))
    motors, di_v, di_w, dm_hat = flight_controller_expr(
        gains,
        platform,
        p + u[U_NP],
        v + u[U_NV],
        R,
        w + u[U_NW],
        c[_C_IV],
        c[_C_IW],
        u[U_PD],
        u[U_VFF],
        u[U_AFF],
        u[U_YAW],
        c[_C_MH],
        c[_C_AZ],
    )
    motors = ca.fmin(ca.fmax(motors, 0.0), platform.max_thrust_per_motor)
    theta, theta_dot = c[_C_TH], c[_C_THD]
    servo_factor = 1.0 + u[U_PAR.start + K_SERVO_TAU]
    theta_dot_next = theta_dot + h * servo_acceleration(
        servo, theta, theta_dot, u[U_TH], servo_factor
    )
    theta_next = theta + h * theta_dot_next
    th = ca.SX.sym("theta", 3)
    q_th = robot.arm.servo_functions[0](th)[0]
    linkage = ca.Function("linkage", [th], [q_th, ca.jacobian(q_th, th)])
    q_ref, dq_dth = linkage(theta_next)
    qdot_ref = ca.mtimes(dq_dth, theta_dot_next)
    servo_in = settings.servo_stiffness * q_ref + settings.servo_damping * qdot_ref
    c_next = ca.vertcat(
        c[_C_IV] + h * di_v,
        c[_C_IW] + h * di_w,
        theta_next,
        theta_dot_next,
        c[_C_MH] + h * dm_hat,
        c[_C_AZ],
    )
    force = -platform.drag_coefficient * (v - u[U_WIND])
    return ca.Function(
        "mujoco_actuation",
        [sens, c, u],
        [ca.vertcat(motors, servo_in), c_next, force],
        ["sensors", "c", "u"],
        ["ctrl", "c_next", "force"],
    )


@dataclass(frozen=True)
class _Layout:
    """Where MuJoCo's quantities sit in the plant state ``x`` and in ``qpos``/``qvel``."""

    nq: int
    nv: int
    na: int
    q_adr: np.ndarray  # qpos addresses of the three Delta joints
    elbow_adr: np.ndarray  # (3, 2) qpos addresses of the elbow hinges
    slide_adr: np.ndarray  # qpos addresses of the effector slides

    @property
    def size(self) -> int:
        return self.nq + 2 * self.nv + self.na + _NC

    def split(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(qpos, qvel, act, qacc_warmstart, c)`` views of ``x``."""
        i = np.cumsum([0, self.nq, self.nv, self.na, self.nv, _NC])
        return tuple(x[i[k] : i[k + 1]] for k in range(5))


class MujocoPlant(Plant):
    """The aerial manipulator in MuJoCo.

    The state ``x`` holds MuJoCo's ``qpos``, ``qvel``, ``act`` and the constraint solver's
    warm start (so that a step depends on ``x`` alone), then the flight controller's
    integrators and the servos' crank angles and speeds.

    Args:
        robot: the kinematic model (the same objects as the CasADi plant's, as the next three).
        platform: mass properties and rotors.
        servo: the arm's servos.
        gains: the flight controller's.
        dt: control period [s]; a whole number of MuJoCo steps.
        settings: MuJoCo's step, the servo stiffness and the arm's mass split.

    Raises:
        ConfigurationError: ``dt`` is not a whole number of MuJoCo steps.
    """

    name = "mujoco"

    def __init__(
        self,
        robot: AerialManipulator,
        platform: PlatformParameters,
        servo: ServoParameters,
        gains: FlightControllerGains,
        dt: float,
        settings: MujocoSettings | None = None,
    ) -> None:
        mujoco = import_mujoco()
        self._mj = mujoco
        self.settings = settings or MujocoSettings()
        n = round(dt / self.settings.timestep)
        if n < 1 or abs(n * self.settings.timestep - dt) > 1e-12:
            raise ConfigurationError(
                f"control period {dt} s is not a whole number of MuJoCo steps of "
                f"{self.settings.timestep} s"
            )
        self.dt, self.substeps = dt, n
        self.robot, self.platform, self.gains = robot, platform, gains
        # Defined at mid joint range (the symmetric pose of DeltaArm.centre).
        lo, hi = robot.arm.joint_limits
        self.home = 0.5 * (lo + hi)
        self.mjcf = build_mjcf(robot, platform, self.settings, self.home)
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(self.model)
        m = self.model

        def adr(name: str) -> int:
            return int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)])

        self.layout = _Layout(
            m.nq,
            m.nv,
            m.na,
            np.array([adr(f"q{i + 1}") for i in range(3)]),
            np.array([[adr(f"elbow{i + 1}a"), adr(f"elbow{i + 1}b")] for i in range(3)]),
            np.array([adr(f"effector_{a}") for a in "xyz"]),
        )
        self._base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base")
        self._effector = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "effector")
        self._tips = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{s}{i + 1}")
            for s in ("tip", "effector")
            for i in range(3)
        ]
        self._axes_b = np.array(
            [
                m.jnt_axis[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"elbow{i + 1}b")]
                for i in range(3)
            ]
        )
        self._home_pose = delta_pose(robot, self.home)
        self._effector_mass = float(m.body_mass[self._effector])
        body = mujoco.mjtObj.mjOBJ_BODY
        self._arm = [
            mujoco.mj_name2id(m, body, f"{part}{i + 1}")
            for part in ("upper_arm", "forearm")
            for i in range(3)
        ]
        self._nominal = (
            m.body_mass.copy(),
            m.body_inertia.copy(),
            m.actuator_gainprm[:4, 0].copy(),
            m.actuator_dynprm[:4, 0].copy(),
        )
        self._applied: tuple[float, ...] = (0.0, *true_parameters(None))
        self._actuation = FastFunction(
            actuation_function(robot, platform, servo, gains, self.settings)
        )
        self._u = np.zeros(NU)
        self._sens = np.zeros(13)

    # ------------------------------------------------------------------ state
    def _load(self, x: np.ndarray) -> None:
        d = self.data
        qpos, qvel, act, warm, _ = self.layout.split(x)
        d.qpos[:], d.qvel[:], d.act[:], d.qacc_warmstart[:] = qpos, qvel, act, warm

    def _store(self, c: np.ndarray) -> np.ndarray:
        d = self.data
        return np.concatenate([d.qpos, d.qvel, d.act, d.qacc_warmstart, c])

    def initial_state(
        self,
        p_B: np.ndarray,
        theta: np.ndarray,
        payload: float = 0.0,
        params: np.ndarray | None = None,
        v_B: np.ndarray | None = None,
        R_B: np.ndarray | None = None,
    ) -> np.ndarray:
        """Hovering at ``p_B``, level (or at ``R_B``), servos at ``theta``, the arm's loops
        closed exactly, ``payload`` [kg] on the effector, on the true vehicle of ``params``
        (nominal when ``None``): the motors' filters at the command that holds its weight;
        the base moving at ``v_B`` [m/s] where given."""
        q = self.robot.arm.joints_from_servos(np.asarray(theta, dtype=float))
        x = np.zeros(self.layout.size)
        qpos, qvel, act, _, c = self.layout.split(x)
        qpos[0:3], qpos[3:7] = p_B, [1.0, 0.0, 0.0, 0.0]
        if R_B is not None:
            self._mj.mju_mat2Quat(qpos[3:7], np.ascontiguousarray(R_B, dtype=float).ravel())
        if v_B is not None:
            qvel[0:3] = v_B  # the free joint's linear velocity, world frame
        self._assemble(qpos, q)
        k = true_parameters(params)
        weight = true_mass(self.platform, payload, k) * self.platform.gravity
        act[:] = weight / (4.0 * (1.0 + k[K_MOTOR]))
        c[_C_IV] = hover_integrator(self.platform, self.gains, payload, params)
        c[_C_MH] = hover_estimate(self.platform, self.gains, payload, params)
        c[_C_TH] = theta
        return x

    def qpos_at(self, p_B: np.ndarray, R_B: np.ndarray, q: np.ndarray) -> np.ndarray:
        """MuJoCo's ``qpos`` of the pose: base at ``p_B`` [m] with attitude ``R_B``, Delta
        joints ``q`` [rad], the loops closed (to show a recorded run, for instance)."""
        qpos = np.zeros(self.model.nq)
        qpos[0:3] = p_B
        self._mj.mju_mat2Quat(qpos[3:7], np.ascontiguousarray(R_B, dtype=float).ravel())
        self._assemble(qpos, np.asarray(q, dtype=float))
        return qpos

    def _assemble(self, qpos: np.ndarray, q: np.ndarray) -> None:
        """Write into ``qpos`` the arm's joints that close its loops at Delta joints ``q``."""
        home, pose = self._home_pose, delta_pose(self.robot, q)
        L = self.layout
        qpos[L.q_adr] = q
        qpos[L.slide_adr] = self.robot.R_D_B.T @ (pose.effector - home.effector)
        for i in range(3):
            w, a2 = home.axes[i], self._axes_b[i]
            d0 = home.tips[i] - home.elbows[i]
            d0 /= np.linalg.norm(d0)
            dn = pose.tips[i] - pose.elbows[i]
            dn /= np.linalg.norm(dn)
            # The forearm turns about a2 (its second hinge) by h2, then about w by phi:
            # match the component along w, then the angle about w.
            perp = np.cross(a2, d0)
            A, B, K = w @ d0, w @ perp, w @ dn
            r = np.hypot(A, B)
            base = np.arctan2(B, A)
            off = np.arccos(np.clip(K / r, -1.0, 1.0))
            h2 = min(base + off, base - off, key=lambda h: abs(np.arctan2(np.sin(h), np.cos(h))))
            v = np.cos(h2) * d0 + np.sin(h2) * perp
            v_p, d_p = v - (w @ v) * w, dn - (w @ dn) * w
            phi = np.arctan2(w @ np.cross(v_p, d_p), v_p @ d_p)
            qpos[L.elbow_adr[i, 0]] = phi - (q[i] - self.home[i])
            qpos[L.elbow_adr[i, 1]] = h2

    # ------------------------------------------------------------------ the Plant
    def step(self, x: np.ndarray, u: PlantInput) -> np.ndarray:
        mj, m, d = self._mj, self.model, self.data
        self._load(x)
        c = x[-_NC:].copy()
        v = fill_input(self._u, u)
        self._apply(u.payload, u.params)
        sens, xfrc = self._sens, d.xfrc_applied[self._base]
        for _ in range(self.substeps):
            sens[0:3], sens[3:6] = d.qpos[0:3], d.qvel[0:3]
            sens[6:10], sens[10:13] = d.qpos[3:7], d.qvel[3:6]
            ctrl, c, force = self._actuation(sens, c, v)
            d.ctrl[:] = ctrl
            xfrc[0:3] = force
            mj.mj_step(m, d)
            c[_C_AZ] = d.qacc[2]  # the free joint's: the base's vertical acceleration
        return self._store(c)

    def _apply(self, payload: float, params: np.ndarray) -> None:
        """The true vehicle in MuJoCo's model: the body's mass and inertia, the arm's links,
        the effector with ``payload`` [kg], the motors' gain and time constant, scaled by
        ``params`` (:data:`~casadi_am.sim.plant.PLANT_PARAMETERS`); only when they change."""
        key = (float(payload), *(float(p) for p in params))
        if key == self._applied:
            return
        self._applied = key
        m, k = self.model, 1.0 + np.asarray(params, dtype=float)
        mass, inertia, gain, tau = self._nominal
        m.body_mass[self._base] = mass[self._base] * k[K_MASS]
        m.body_inertia[self._base] = inertia[self._base] * k[K_INERTIA]
        for b in self._arm:
            m.body_mass[b], m.body_inertia[b] = mass[b] * k[K_ARM], inertia[b] * k[K_ARM]
        m.body_mass[self._effector] = self._effector_mass * k[K_ARM] + payload
        m.actuator_gainprm[:4, 0] = gain * k[K_MOTOR]
        m.actuator_dynprm[:4, 0] = tau * k[K_MOTOR_TAU]

    def outputs(self, x: np.ndarray) -> PlantOutputs:
        self._load(x)
        self._mj.mj_kinematics(self.model, self.data)
        d = self.data
        R_B = d.xmat[self._base].reshape(3, 3).copy()
        parts = self.layout.split(x)
        qvel = parts[1]
        return PlantOutputs(
            d.xpos[self._effector].copy(),
            d.xpos[self._base].copy(),
            R_B,
            x[self.layout.q_adr].copy(),
            R_B @ qvel[3:6],
            # The rotors' thrusts: the motors' filtered commands (their act) times the gain.
            parts[2] * self.model.actuator_gainprm[:4, 0],
            float(parts[4][_C_MH]),
        )

    def closure_error(self, x: np.ndarray) -> float:
        """The largest gap between a forearm tip and its effector joint at ``x`` [m]."""
        self._load(x)
        self._mj.mj_kinematics(self.model, self.data)
        sx = self.data.site_xpos
        return float(
            max(np.linalg.norm(sx[self._tips[i]] - sx[self._tips[3 + i]]) for i in range(3))
        )


__all__ = ["MujocoPlant", "actuation_function"]
