"""The plant / simulation stage: flight controller, dynamics, sensors, scenarios, metrics."""

from .flight_controller import FlightControllerGains
from .metrics import RunMetrics, compute_metrics
from .plant import ServoParameters
from .scenario import BUILT_IN, Scenario, load_scenario
from .sensors import SensorNoise, Wind
from .simulator import SimulationDivergedError, SimulationResult, SimulationSettings, Simulator

__all__ = [
    "BUILT_IN",
    "FlightControllerGains",
    "RunMetrics",
    "Scenario",
    "SensorNoise",
    "ServoParameters",
    "SimulationDivergedError",
    "SimulationResult",
    "SimulationSettings",
    "Simulator",
    "Wind",
    "compute_metrics",
    "load_scenario",
]
