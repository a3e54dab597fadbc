"""How flights differ: the initial hover, the true vehicle's parameters and the sensors'
biases, drawn per seed.

Without it every run of a scenario starts from the same hover on the nominal vehicle and
only the sensor noise differs, so 21 seeds give a spread of the mean error of hundredths of
a millimetre, where the paper's flights differ by millimetres. A :class:`Dispersion` in the
simulation settings draws, per run and from its own stream (the seed's noise and gusts are
unchanged), what differs between two flights of one vehicle and between two vehicles built
to one drawing. Each spread is one standard deviation, each draw truncated at three; the
values are typical of a 4-5 kg multirotor with a hobby-servo arm, each with its source:

=====================  ==========  =========================================================
field                  spread      source
=====================  ==========  =========================================================
position               5 mm        the position hold before the task on motion capture (the
                                   sensor the paper's 0.01 cm position noise describes):
                                   a few millimetres
attitude               1 deg       roll and pitch of that hover (trim, airframe asymmetry)
velocity               1 cm/s      the hover's residual drift
mass                   2 %         the body with its battery, cables and mounts, against
                                   the value typed in (batteries of one type differ by 2-3 %)
inertia                10 %        each principal moment: a CAD or rule-of-thumb estimate
motor_constant         3 %         thrust per command: propellers of one batch and the
                                   battery's voltage after the flight stack's compensation
motor_time_constant    15 %        the motor and ESC's response, load-dependent
servo_time_constant    15 %        the servos' position loop, with supply voltage and load
arm_mass               5 %         the arm's moving mass, its links weighed or estimated
position_bias          2 mm        per axis, the position sensor's offset (the markers'
                                   placement on the body), shared by every position measured
gyro_bias              0.003 rad/s per axis, a MEMS gyroscope's residual bias (0.17 deg/s)
joint_bias             0.005 rad   per joint, the servos' horn calibration (0.3 deg)
=====================  ==========  =========================================================

The flight controller and the kinematic controllers keep the nominal model: they know none
of it, as they do not know a payload.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from ..exceptions import ConfigurationError
from .plant import PLANT_PARAMETERS, true_parameters

TRUNCATION = 3.0
"""Each draw is clipped at this many standard deviations (no 5-sigma vehicle in 21 runs)."""

STUDY_SCALE = 1.0
"""The dispersion every study flies by default (``Execution.dispersion``, ``--dispersion``):
the default model of this module; ``--nominal`` (0) for runs from one hover on the nominal
vehicle. A single run (``run_scenario``, ``casadi-am simulate``, the demo) is nominal unless
asked.
"""

STREAM = 2
"""The dispersion's stream of a run's seed: ``default_rng([seed, STREAM])`` (the noise and
the gusts draw from ``default_rng(seed)``, so they are the same with and without it)."""


@dataclass(frozen=True)
class FlightDraw:
    """What one flight drew (see :class:`Dispersion`).

    Attributes:
        position: (3,) the base's offset from the nominal hover [m].
        attitude: (3, 3) the hover's attitude, body to inertial (roll and pitch drawn, yaw
            the nominal one).
        velocity: (3,) the base's initial velocity [m/s].
        params: (8,) the true vehicle's parameters, relative deviations from the nominal
            (:data:`~casadi_am.sim.plant.PLANT_PARAMETERS`).
        bias: (7, 3) the sensors' biases, in the rows of the simulator's noise draw
            (controller: effector, base, gyroscope, joints; flight controller: position,
            velocity, gyroscope) [m, rad/s, rad].
    """

    position: np.ndarray
    attitude: np.ndarray
    velocity: np.ndarray
    params: np.ndarray
    bias: np.ndarray

    def flying(self) -> FlightDraw:
        """This flight without its hover (a run that goes on from a flying state: the
        vehicle and its sensors are the same, the start is the previous run's)."""
        return replace(self, position=np.zeros(3), attitude=np.eye(3), velocity=np.zeros(3))

    def record(self) -> dict[str, float]:
        """The draw as flat JSON-ready numbers: each parameter's deviation
        (``mass``, ``inertia_x``, ...), the hover's offset, roll and pitch [deg] and velocity,
        and the biases (position [m], gyroscope [rad/s], joints [rad]) per axis."""
        out = {name: float(v) for name, v in zip(PLANT_PARAMETERS, self.params, strict=True)}
        roll, pitch = _roll_pitch_of(self.attitude)
        out.update(hover_roll_deg=roll, hover_pitch_deg=pitch)
        for key, vec in (
            ("hover_position", self.position),
            ("hover_velocity", self.velocity),
            ("position_bias", self.bias[0]),
            ("gyro_bias", self.bias[2]),
        ):
            out.update({f"{key}_{a}": float(v) for a, v in zip("xyz", vec, strict=True)})
        out.update({f"joint_bias_{i + 1}": float(v) for i, v in enumerate(self.bias[3])})
        return out


@dataclass(frozen=True)
class Dispersion:
    """The spreads (one standard deviation) of what differs between flights (module
    docstring for each one's source); ``Dispersion()`` is the default model, a field set to
    0 draws nothing for it.

    Attributes:
        position: [m] per axis, the initial hover's position.
        attitude: [deg] its roll and pitch.
        velocity: [m/s] per axis, its velocity.
        mass, inertia, motor_constant, motor_time_constant, servo_time_constant, arm_mass:
            relative spreads of the true vehicle's parameters (inertia: each moment alone).
        position_bias: [m] per axis.
        gyro_bias: [rad/s] per axis.
        joint_bias: [rad] per joint.
        seed: draw with this seed instead of the run's (``None``): the legs of one mission
            (:func:`~casadi_am.sim.runner.run_grasp_and_carry`) fly one vehicle.
    """

    position: float = 0.005
    attitude: float = 1.0
    velocity: float = 0.01
    mass: float = 0.02
    inertia: float = 0.10
    motor_constant: float = 0.03
    motor_time_constant: float = 0.15
    servo_time_constant: float = 0.15
    arm_mass: float = 0.05
    position_bias: float = 0.002
    gyro_bias: float = 0.003
    joint_bias: float = 0.005
    seed: int | None = None

    def __post_init__(self) -> None:
        for name, value in self.spreads().items():
            if not (np.isfinite(value) and value >= 0.0):
                raise ConfigurationError(
                    f"dispersion {name} = {value!r}: expected a spread >= 0 (one standard "
                    "deviation; 0 draws nothing)"
                )
        relative = (self.mass, self.inertia, self.motor_constant, self.motor_time_constant)
        if max(*relative, self.servo_time_constant, self.arm_mass) * TRUNCATION >= 1.0:
            raise ConfigurationError(
                "dispersion: a relative spread of 1/3 or more would draw a mass, an inertia or "
                "a time constant of zero or less; expected relative spreads below 0.33"
            )
        if self.seed is not None and (int(self.seed) != self.seed or self.seed < 0):
            raise ConfigurationError(f"dispersion seed = {self.seed!r}: expected a seed >= 0")

    def scaled(self, factor: float) -> Dispersion | None:
        """Every spread times ``factor`` (>= 0; 0: no dispersion, ``None``).

        Raises:
            ConfigurationError: a negative or non-finite factor, or one that makes a relative
                spread 1/3 or more.
        """
        if not (np.isfinite(factor) and factor >= 0.0):
            raise ConfigurationError(f"dispersion factor {factor!r}: expected a number >= 0")
        if factor == 0.0:
            return None
        spreads = {name: value * factor for name, value in self.spreads().items()}
        return Dispersion(**spreads, seed=self.seed)

    def spreads(self) -> dict[str, float]:
        """Every spread by field name (the fields but :attr:`seed`)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "seed"}

    def draw(self, seed: int) -> FlightDraw:
        """The flight of run ``seed`` (or of :attr:`seed`), from its own stream
        (:data:`STREAM`): the same seed, the same flight."""
        rng = np.random.default_rng([self.seed if self.seed is not None else seed, STREAM])

        def normal(scale: float, size: int) -> np.ndarray:
            z = np.clip(rng.standard_normal(size), -TRUNCATION, TRUNCATION)
            return np.asarray(scale * z, dtype=float)

        position = normal(self.position, 3)
        roll, pitch = normal(np.deg2rad(self.attitude), 2)
        velocity = normal(self.velocity, 3)
        # A parameter's spread is the field of its name; each moment of inertia the one.
        spreads = self.spreads() | {f"inertia_{a}": self.inertia for a in "xyz"}
        params = np.array([normal(spreads[name], 1)[0] for name in PLANT_PARAMETERS])
        p_bias, w_bias = normal(self.position_bias, 3), normal(self.gyro_bias, 3)
        bias = np.zeros((7, 3))
        bias[[0, 1, 4]] = p_bias  # one position sensor for every position measured
        bias[[2, 6]] = w_bias  # one gyroscope
        bias[3] = normal(self.joint_bias, 3)
        return FlightDraw(position, _roll_pitch(roll, pitch), velocity, params, bias)


def vehicle_parameters(flight: FlightDraw | None) -> np.ndarray:
    """The true vehicle's parameters (8,) of ``flight`` (zeros, the nominal vehicle, for
    ``None``)."""
    return true_parameters(None if flight is None else flight.params)


def _roll_pitch_of(R: np.ndarray) -> tuple[float, float]:
    """Roll and pitch [deg] of the attitude ``R`` (ZYX Euler angles)."""
    from scipy.spatial.transform import Rotation

    _, pitch, roll = Rotation.from_matrix(R).as_euler("ZYX", degrees=True)
    return float(roll), float(pitch)


def _roll_pitch(roll: float, pitch: float) -> np.ndarray:
    """(3, 3) the attitude of ``roll`` and ``pitch`` [rad] at zero yaw (ZYX Euler angles)."""
    from scipy.spatial.transform import Rotation

    matrix: np.ndarray = Rotation.from_euler("ZYX", [0.0, pitch, roll]).as_matrix()
    return matrix


__all__ = ["STREAM", "TRUNCATION", "Dispersion", "FlightDraw", "vehicle_parameters"]
