"""The plant / simulation stage: flight controller, dynamics, sensors, scenarios and their
vehicles, the grasp-and-carry mission, metrics."""

from .carry import Carry, CarryResult
from .flight_controller import FlightControllerGains
from .metrics import RunMetrics, compute_metrics
from .mujoco_model import ArmMassSplit, MujocoSettings
from .mujoco_plant import MujocoPlant
from .plant import ServoParameters
from .plants import DEFAULT_PLANT, PLANTS
from .scenario import BUILT_IN, Scenario, load_scenario
from .sensors import SensorNoise, Wind
from .simulator import SimulationDivergedError, SimulationResult, SimulationSettings, Simulator
from .vehicle import Vehicle, parse_vehicle

__all__ = [
    "BUILT_IN",
    "DEFAULT_PLANT",
    "PLANTS",
    "ArmMassSplit",
    "Carry",
    "CarryResult",
    "FlightControllerGains",
    "MujocoPlant",
    "MujocoSettings",
    "RunMetrics",
    "Scenario",
    "SensorNoise",
    "ServoParameters",
    "SimulationDivergedError",
    "SimulationResult",
    "SimulationSettings",
    "Simulator",
    "Vehicle",
    "Wind",
    "compute_metrics",
    "load_scenario",
    "parse_vehicle",
]
