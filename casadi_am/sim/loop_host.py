"""What the compiled loop uses of the simulator that runs it."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..controllers.base import Controller, Measurement, Task
from ..model.chain import AerialManipulator
from .dispersion import FlightDraw
from .plant_base import Plant, PlantOutputs
from .recording import Recorder, SimulationResult
from .settings import SimulationSettings


class LoopHost(Protocol):
    """What the compiled loop uses of the simulator that runs it
    (:class:`~casadi_am.sim.simulator.Simulator`): its model, plant and settings, and the
    stages of a run it shares with the Python loop (the seeded draws, the measurement, the
    controller's reset, the result)."""

    robot: AerialManipulator
    plant: Plant
    settings: SimulationSettings

    def prepare(
        self, task: Task, start: np.ndarray, duration: float, seed: int
    ) -> tuple[np.ndarray, int, np.ndarray, np.ndarray, np.ndarray, FlightDraw | None]: ...

    @staticmethod
    def measure(t: float, out: PlantOutputs, d: np.ndarray) -> Measurement: ...

    @staticmethod
    def reset(controller: Controller, task: Task, meas: Measurement) -> list[str]: ...

    def _result(
        self,
        controller: Controller,
        task: Task,
        rec: Recorder,
        seed: int,
        wall: float,
        warnings_seen: list[str],
        final_state: np.ndarray,
        flight: FlightDraw | None = None,
    ) -> SimulationResult: ...


__all__ = ["LoopHost"]
