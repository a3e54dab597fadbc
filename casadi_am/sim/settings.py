"""How the plant is simulated: rates, noise, wind, payload, latency and dispersion."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..exceptions import ConfigurationError
from ..model.platform import CONTROL_PERIOD, check_payload
from .dispersion import Dispersion
from .sensors import SensorNoise, Wind

MAX_DURATION = 3600.0
"""The longest run [s]: an hour, longer than a multirotor flies on one battery (20-40 min);
a run's record is preallocated, so a longer one would ask for memory it cannot use."""


@dataclass(frozen=True)
class SimulationSettings:
    """How the plant is simulated.

    Attributes:
        dt: control period [s] (100 Hz).
        plant_rate: integration rate of the CasADi plant [Hz] (500 to 1000); MuJoCo keeps its
            own step (:class:`~casadi_am.sim.mujoco_model.MujocoSettings`).
        noise: sensor noise.
        wind: wind model.
        yaw: yaw set-point [rad].
        payload: an unmodelled mass at the effector [kg]: the plant carries it, the flight
            controller and the kinematic controllers keep the nominal model (0: none).
        latency: control periods between a measurement and the controller's use of it
            (the controller knows the current time; the data is ``latency`` periods old;
            0: none).
        dispersion: how flights differ (:class:`~casadi_am.sim.dispersion.Dispersion`: the
            initial hover, the true vehicle's parameters, the sensors' biases, drawn per
            seed); ``None``: every run starts from the same hover on the nominal vehicle.
    """

    dt: float = CONTROL_PERIOD
    plant_rate: float = 500.0
    noise: SensorNoise = field(default_factory=SensorNoise)
    wind: Wind = field(default_factory=Wind)
    yaw: float = 0.0
    payload: float = 0.0
    latency: int = 0
    dispersion: Dispersion | None = None

    def __post_init__(self) -> None:
        check_payload(self.payload)
        if int(self.latency) != self.latency or self.latency < 0:
            raise ConfigurationError(
                f"latency = {self.latency!r}: expected a whole number of control periods >= 0"
            )

    @property
    def substeps(self) -> int:
        """Integration steps per control period."""
        return max(1, round(self.plant_rate * self.dt))


__all__ = ["MAX_DURATION", "SimulationSettings"]
