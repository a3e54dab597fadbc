"""The project's plant behind :class:`~casadi_am.sim.plant_base.Plant`: the CasADi ODE of
:mod:`casadi_am.sim.plant` (flight controller inside), integrated by fixed-step RK4.

The state and input layout (the ``X_*`` and ``U_*`` slices) is :mod:`casadi_am.sim.plant`'s;
the input vector is filled by :func:`~casadi_am.sim.plant.fill_input`, which the MuJoCo plant
shares.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import casadi as ca
import numpy as np

from ..compiled import compile_library
from ..fastfn import FastFunction
from ..model.chain import AerialManipulator
from ..model.platform import PlatformParameters
from .flight_controller import FlightControllerGains
from .plant import (
    NU,
    X_MH,
    X_P,
    X_T,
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
        self.step_function = _shared(
            plant_step_function(robot, platform, servo, gains, dt, substeps).expand()
        )
        self.outputs_function = plant_outputs_function(robot)
        step, outputs = self.step_function, self.outputs_function
        self._compiled: tuple[ca.Function, ca.Function, Path] | None = None
        if compiled:
            step, outputs, _ = self.compiled_parts()
        self._step = FastFunction(step)
        self._outputs = FastFunction(outputs)
        self._u = np.zeros(NU)

    def compiled_parts(self) -> tuple[ca.Function, ca.Function, Path]:
        """``plant_step`` and ``plant_outputs`` as generated C (built once, cached; needs
        gcc) and their library: the compiled loops call these instead of generating the
        plant again into each loop's own library (most of its source), and link the
        library."""
        if self._compiled is None:  # built and loaded once; a loop asks for them thrice
            # Named after the model (robot, platform, servos, gains): a loop's library links
            # the plant's by name, and two plants of one process (two vehicles) must not
            # resolve to each other's ``plant_step``.
            tag = hashlib.sha256(
                "".join(f.serialize() for f in (self.step_function, self.outputs_function)).encode()
            ).hexdigest()[:12]
            fns = [
                _named(f, f"{f.name()}_{tag}") for f in (self.step_function, self.outputs_function)
            ]
            lib = compile_library(f"cam_plant_{tag}", fns)
            step, outputs = (ca.external(fn.name(), str(lib)) for fn in fns)
            self._compiled = (step, outputs, lib)
        return self._compiled

    def initial_state(
        self,
        p_B: np.ndarray,
        theta: np.ndarray,
        payload: float = 0.0,
        params: np.ndarray | None = None,
        v_B: np.ndarray | None = None,
        R_B: np.ndarray | None = None,
    ) -> np.ndarray:
        return hover_state(self.platform, p_B, theta, payload, self.gains, params, v_B, R_B)

    def step(self, x: np.ndarray, u: PlantInput) -> np.ndarray:
        return self._step(x, fill_input(self._u, u))[0]

    def outputs(self, x: np.ndarray) -> PlantOutputs:
        p_E, _, R_B, q, omega = self._outputs(x)
        return PlantOutputs(p_E, x[X_P].copy(), R_B, q, omega, x[X_T].copy(), float(x[X_MH][0]))


def _named(fn: ca.Function, name: str) -> ca.Function:
    """The SX Function ``fn`` under ``name``: the same expressions (called on symbols of its
    own, SX inlines them), the same numbers."""
    args = [ca.SX.sym(n, fn.sparsity_in(i)) for i, n in enumerate(fn.name_in())]
    return ca.Function(name, args, fn.call(args), fn.name_in(), fn.name_out())


def _shared(fn: ca.Function) -> ca.Function:
    """``fn`` (an SX Function) with its repeated subexpressions computed once (``ca.cse``):
    the RK4 stages repeat the kinematics of the arm, so the plant step has 27 % fewer
    instructions (37 956 against 51 982; 27 334 against 33 184 before the true vehicle's
    parameters became inputs, when it ran 20 % faster in CasADi's virtual machine and
    generated 18 % less C); the same operations on the same values, so the same numbers to the
    last bit (tested)."""
    args = [ca.SX.sym(n, fn.sparsity_in(i)) for i, n in enumerate(fn.name_in())]
    outs = ca.cse(fn.call(args))
    return ca.Function(fn.name(), args, outs, fn.name_in(), fn.name_out())


__all__ = ["CasadiPlant"]
