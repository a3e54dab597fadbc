"""The project's plant behind :class:`~casadi_am.sim.plant_base.Plant`: the CasADi ODE of
:mod:`casadi_am.sim.plant` (flight controller inside), integrated by fixed-step RK4.

The state and input layout (the ``X_*`` and ``U_*`` slices) is :mod:`casadi_am.sim.plant`'s;
the input vector is filled by :func:`~casadi_am.sim.plant.fill_input`, which the MuJoCo plant
shares.
"""

from __future__ import annotations

import numpy as np

from ..compiled import compile_functions
from ..fastfn import FastFunction
from ..model.chain import AerialManipulator
from ..model.platform import PlatformParameters
from .flight_controller import FlightControllerGains
from .plant import (
    NU,
    X_P,
    ServoParameters,
    fill_input,
    hover_state,
    plant_outputs_function,
    plant_step_function,
)
from .plant_base import Plant, PlantInput, PlantOutputs


class CasadiPlant(Plant):
    """The CasADi plant: ``plant_step`` (one control period, built once and expanded to
    one SX graph, 30 % faster than the MX integrator graph) and ``plant_outputs``.

    Args:
        robot, platform, servo, gains: the model.
        dt: control period [s].
        substeps: RK4 steps per period.
        compiled: evaluate ``plant_step`` and ``plant_outputs`` as generated C
            (:mod:`casadi_am.compiled`; built once and cached, needs gcc), the same
            expressions about eight times faster than CasADi's virtual machine.
    """

    name = "casadi"

    def __init__(
        self,
        robot: AerialManipulator,
        platform: PlatformParameters,
        servo: ServoParameters,
        gains: FlightControllerGains,
        dt: float,
        substeps: int,
        compiled: bool = False,
    ) -> None:
        self.dt = dt
        self.platform, self.gains = platform, gains
        self.compiled = compiled
        self.step_function = plant_step_function(
            robot, platform, servo, gains, dt, substeps
        ).expand()
        self.outputs_function = plant_outputs_function(robot)
        step, outputs = self.step_function, self.outputs_function
        if compiled:
            built = compile_functions("cam_plant", [step, outputs])
            step, outputs = built[step.name()], built[outputs.name()]
        self._step = FastFunction(step)
        self._outputs = FastFunction(outputs)
        self._u = np.zeros(NU)

    def initial_state(self, p_B: np.ndarray, theta: np.ndarray, payload: float = 0.0) -> np.ndarray:
        return hover_state(self.platform, p_B, theta, payload, self.gains)

    def step(self, x: np.ndarray, u: PlantInput) -> np.ndarray:
        return self._step(x, fill_input(self._u, u))[0]

    def outputs(self, x: np.ndarray) -> PlantOutputs:
        p_E, _, R_B, q, omega = self._outputs(x)
        return PlantOutputs(p_E, x[X_P].copy(), R_B, q, omega)


__all__ = ["CasadiPlant"]
