r"""The MuJoCo model (MJCF) of the aerial manipulator, generated from the project's model.

Every number comes from the objects the CasADi model is built from: the Delta geometry
(:class:`~casadi_am.model.delta.DeltaGeometry`), the mount (``p_C^B``, ``R_D^B``), the
platform's masses, inertia and rotor layout
(:class:`~casadi_am.model.platform.PlatformParameters`,
:func:`~casadi_am.sim.flight_controller.motor_geometry`), and the servo's time constants.
Nothing is kept in a second copy.

The tree (frames z down, as the project's; gravity is ``0 0 +g``)::

    base (free joint; quadcopter + Delta base, at the body origin)
     |- rotor sites 1..4 (thrust along -z, yaw torque by the rotor's torque ratio)
     |- upper_arm_i (hinge: the Delta joint q_i)      i = 1, 2, 3
     |   `- forearm_i (two hinges: a universal joint at the elbow)
     |       `- site tip_i  --connect-->  site effector_i
     `- effector (three slide joints along the Delta axes)

The parallelogram forearm of a Delta keeps the effector level; here each forearm is one rod
on a universal joint and the effector is given translation only (three slides relative to
the base), which is the parallelogram's effect. 3 x (1 + 2) + 3 joints less 3 x 3 closure
constraints leave the three Delta joints.

What the MJCF does not hold: the four-bar linkages between the servos and the shoulders are
kinematic (their links weigh grams; their mass is counted in the upper arms). Each
shoulder is driven by a stiff position servo (a PD actuator) towards the joint angle the
servo model gives through the linkage.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError
from ..model.chain import AerialManipulator
from ..model.delta import ARM_ANGLES
from ..model.platform import PlatformParameters
from .flight_controller import motor_geometry, rotor_positions


@dataclass(frozen=True)
class ArmMassSplit:
    """How the Delta arm's moving mass (``PlatformParameters.arm_moving_mass``, 0.44 kg in
    the paper) is shared between its links: fractions of it, summing to 1.

    The paper gives only the total. The default is a representative split of a small aerial
    Delta with carbon links: the three upper arms (servo horn, carbon tube, bearings) 35 %,
    the three forearm pairs (rods and ball joints) 25 %, the effector platform with its tool
    40 %. Each link is a uniform rod (or, for the effector, a disc), so its inertia follows
    from its mass and size.

    Attributes:
        upper_arms: fraction in the three upper arms together.
        forearms: fraction in the three forearms together.
        effector: fraction in the effector platform.
    """

    upper_arms: float = 0.35
    forearms: float = 0.25
    effector: float = 0.40

    def __post_init__(self) -> None:
        parts = (self.upper_arms, self.forearms, self.effector)
        if any(not np.isfinite(p) or p <= 0.0 for p in parts) or abs(sum(parts) - 1.0) > 1e-9:
            raise ConfigurationError(
                f"arm mass split {parts}: expected three positive fractions summing to 1"
            )


@dataclass(frozen=True)
class MujocoSettings:
    """MuJoCo's numerical settings and the servo's stiffness.

    Attributes:
        timestep: MuJoCo's step [s]; the control period must be a whole number of them.
            1 ms keeps the closure of the arm's loops under 0.2 mm in the fastest servo
            steps of the shipped experiments (measured by the tests and ``bench-plant``).
        servo_stiffness: the position servo's stiffness at the shoulder [N m/rad].
        servo_damping: its damping [N m s/rad].
        mass_split: the arm's mass distribution.
        link_radius: radius of the arm's rods [m] (their inertia; collisions are off).
        closure_solref: MuJoCo ``solref`` (time constant [s], damping ratio) of the loop
            closures.
    """

    timestep: float = 0.001
    servo_stiffness: float = 60.0
    servo_damping: float = 0.6
    mass_split: ArmMassSplit = ArmMassSplit()
    link_radius: float = 0.006
    closure_solref: tuple[float, float] = (0.002, 1.0)


@dataclass(frozen=True)
class DeltaPose:
    """The arm's geometry at a joint vector, in the body frame [m].

    Attributes:
        q: (3,) Delta joints [rad].
        shoulders, elbows, tips: (3, 3) per leg, rows = legs.
        effector: (3,) effector centre.
        axes: (3, 3) shoulder hinge axes (unit), rows = legs.
    """

    q: np.ndarray
    shoulders: np.ndarray
    elbows: np.ndarray
    tips: np.ndarray
    effector: np.ndarray
    axes: np.ndarray


def delta_pose(robot: AerialManipulator, q: np.ndarray) -> DeltaPose:
    """The legs' points at joints ``q`` (3,) [rad], body frame, through ``DeltaArm.fk``."""
    g = robot.arm.geometry
    R, c = robot.R_D_B, robot.p_C_B
    p = robot.arm.fk(q)
    z = np.array([0.0, 0.0, 1.0])
    sh, el, tp, ax = [], [], [], []
    for i, phi in enumerate(ARM_ANGLES):
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        s = g.base_radius * u
        sh.append(c + R @ s)
        el.append(c + R @ (s + g.upper_arm * (np.cos(q[i]) * u + np.sin(q[i]) * z)))
        tp.append(c + R @ (p + g.effector_radius * u))
        # Rotating u towards z (q > 0 swings the arm down) is a rotation about u x z.
        ax.append(R @ np.cross(u, z))
    return DeltaPose(
        np.asarray(q, dtype=float),
        np.array(sh),
        np.array(el),
        np.array(tp),
        c + R @ p,
        np.array(ax),
    )


def _vec(v: np.ndarray) -> str:
    return " ".join(f"{float(x):.12g}" for x in v)


def _sub(parent: ET.Element, tag: str, **attrs: str) -> ET.Element:
    return ET.SubElement(parent, tag, {k.rstrip("_"): v for k, v in attrs.items()})


def build_mjcf(
    robot: AerialManipulator,
    platform: PlatformParameters,
    settings: MujocoSettings,
    home: np.ndarray,
) -> str:
    """The MJCF text of the aerial manipulator, defined at Delta joints ``home`` (3,) [rad]
    (the joints' ``ref``, so that ``qpos`` reads the true joint angles).

    Raises:
        ConfigurationError: the home pose puts a forearm along its elbow's first hinge axis
            (the universal joint would be singular there).
    """
    pose = delta_pose(robot, home)
    root = ET.Element("mujoco", model="casadi_am_aerial_manipulator")
    _sub(root, "compiler", angle="radian", autolimits="true")
    opt = _sub(
        root,
        "option",
        timestep=f"{settings.timestep:.12g}",
        gravity=_vec(np.array([0.0, 0.0, platform.gravity])),
        integrator="implicitfast",
    )
    _sub(opt, "flag", contact="disable")
    world = _sub(root, "worldbody")
    # For rendering only (no effect on the physics): a camera that follows the vehicle from
    # the side with the image's up along -z (MuJoCo's free camera takes +z as up), and light.
    _sub(
        world,
        "camera",
        name="chase",
        mode="trackcom",
        pos="0 1.6 -0.5",  # on the line of sight through the vehicle: centred
        xyaxes="1 0 0 0 -0.3 -1",
    )
    _sub(world, "light", name="sun", mode="trackcom", pos="0 0 -3", dir="0 0 1", directional="true")
    base = _base(world, platform)
    for i in range(3):
        _leg(base, i, pose, home, settings, platform.arm_moving_mass)
    _effector(base, robot, pose, settings, platform.arm_moving_mass)
    eq = _sub(root, "equality")
    solref = _vec(np.asarray(settings.closure_solref))
    for i in range(3):
        _sub(eq, "connect", site1=f"tip{i + 1}", site2=f"effector{i + 1}", solref=solref)
    _actuators(_sub(root, "actuator"), platform, settings)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _base(world: ET.Element, platform: PlatformParameters) -> ET.Element:
    """The base: a free body with the frame's mass and inertia, four rotor sites (where the
    motors act) and massless frame arms and rotor discs (for rendering)."""
    base = _sub(world, "body", name="base", pos="0 0 0")
    _sub(base, "freejoint", name="base")
    _sub(
        base,
        "inertial",
        pos="0 0 0",
        mass=f"{platform.quad_mass + platform.arm_base_mass:.12g}",
        diaginertia=_vec(np.asarray(platform.inertia_diag)),
    )
    for i, pos in enumerate(rotor_positions(platform)):
        _sub(base, "site", name=f"rotor{i + 1}", pos=_vec(pos), size="0.02")
        # The frame's arm and rotor disc, massless (the inertial above holds the mass).
        _sub(
            base,
            "geom",
            type="capsule",
            fromto=_vec(np.r_[np.zeros(3), pos]),
            size="0.012",
            mass="0",
            rgba="0.2 0.2 0.25 1",
        )
        _sub(
            base,
            "geom",
            type="cylinder",
            pos=_vec(pos + np.array([0.0, 0.0, -0.03])),
            size="0.19 0.003",
            mass="0",
            rgba="0.3 0.5 0.9 0.35",
        )
    return base


def _leg(
    base: ET.Element,
    i: int,
    pose: DeltaPose,
    home: np.ndarray,
    settings: MujocoSettings,
    m_a: float,
) -> None:
    """Leg ``i``: the upper arm on its servo hinge ``q<i+1>``, the forearm on a universal
    joint (two hinges) at the elbow, and the site its loop closes on.

    Raises:
        ConfigurationError: the forearm lies along the shoulder axis at ``home``.
    """
    split, rad = settings.mass_split, settings.link_radius
    sh, el, tip, axis = pose.shoulders[i], pose.elbows[i], pose.tips[i], pose.axes[i]
    upper = _sub(base, "body", name=f"upper_arm{i + 1}", pos=_vec(sh))
    _sub(upper, "joint", name=f"q{i + 1}", type="hinge", axis=_vec(axis), ref=f"{home[i]:.12g}")
    _sub(
        upper,
        "geom",
        type="capsule",
        fromto=_vec(np.r_[np.zeros(3), el - sh]),
        size=f"{rad:.6g}",
        mass=f"{split.upper_arms * m_a / 3.0:.12g}",
        rgba="0.85 0.85 0.85 1",
    )
    fore = _sub(upper, "body", name=f"forearm{i + 1}", pos=_vec(el - sh))
    d = tip - el
    cross = np.cross(d, axis)
    if np.linalg.norm(cross) < 1e-6 * np.linalg.norm(d):
        raise ConfigurationError(
            f"leg {i + 1}: the forearm lies along the shoulder axis at the home pose "
            f"q = {home.tolist()} rad; choose another home pose"
        )
    _sub(fore, "joint", name=f"elbow{i + 1}a", type="hinge", axis=_vec(axis))
    _sub(
        fore,
        "joint",
        name=f"elbow{i + 1}b",
        type="hinge",
        axis=_vec(cross / np.linalg.norm(cross)),
    )
    _sub(
        fore,
        "geom",
        type="capsule",
        fromto=_vec(np.r_[np.zeros(3), d]),
        size=f"{rad:.6g}",
        mass=f"{split.forearms * m_a / 3.0:.12g}",
        rgba="0.7 0.7 0.75 1",
    )
    _sub(fore, "site", name=f"tip{i + 1}", pos=_vec(d), size="0.005")


def _effector(
    base: ET.Element,
    robot: AerialManipulator,
    pose: DeltaPose,
    settings: MujocoSettings,
    m_a: float,
) -> None:
    """The effector plate on three slides along the Delta frame's axes, with the three sites
    the legs close on."""
    eff = _sub(base, "body", name="effector", pos=_vec(pose.effector))
    for k, name in enumerate("xyz"):
        _sub(eff, "joint", name=f"effector_{name}", type="slide", axis=_vec(robot.R_D_B[:, k]))
    g = robot.arm.geometry
    _sub(
        eff,
        "geom",
        type="cylinder",
        size=f"{g.effector_radius:.6g} 0.005",
        mass=f"{settings.mass_split.effector * m_a:.12g}",
        rgba="0.9 0.4 0.1 1",
    )
    for i in range(3):
        _sub(eff, "site", name=f"effector{i + 1}", pos=_vec(pose.tips[i] - pose.effector))


def _actuators(act: ET.Element, platform: PlatformParameters, settings: MujocoSettings) -> None:
    """Four motors (first-order thrust lag, thrust and yaw torque at their rotor sites) and
    three servos (position loops on ``q1..q3``)."""
    geom = motor_geometry(platform)
    for i in range(4):
        _sub(
            act,
            "general",
            name=f"motor{i + 1}",
            site=f"rotor{i + 1}",
            gear=_vec(np.array([0.0, 0.0, -1.0, 0.0, 0.0, geom[3, i]])),
            dyntype="filter",
            dynprm=f"{platform.motor_time_constant:.12g}",
            ctrlrange=f"0 {platform.max_thrust_per_motor:.12g}",
        )
    kp, kv = settings.servo_stiffness, settings.servo_damping
    for i in range(3):
        # force = ctrl - kp q - kv qdot, with ctrl = kp q_ref + kv qdot_ref.
        _sub(
            act,
            "general",
            name=f"servo{i + 1}",
            joint=f"q{i + 1}",
            gainprm="1",
            biastype="affine",
            biasprm=f"0 {-kp:.12g} {-kv:.12g}",
        )


__all__ = ["ArmMassSplit", "DeltaPose", "MujocoSettings", "build_mjcf", "delta_pose"]
