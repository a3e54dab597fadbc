"""The interface between the simulator and a plant: what goes in each control period, what
comes out, and how a run starts.

The simulator draws the noise, runs the controller and records; a plant only integrates.
:class:`~casadi_am.sim.casadi_plant.CasadiPlant` is the project's own (one CasADi ODE with the
flight controller inside); another plant (MuJoCo, say) implements the same three methods.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class PlantInput:
    """What a plant receives for one control period (held over the period).

    Attributes:
        p_B_d: (3,) base position set-point for the flight controller [m], inertial frame.
        v_B_ff: (3,) velocity feed-forward [m/s].
        a_B_ff: (3,) acceleration feed-forward [m/s^2].
        yaw: yaw set-point [rad].
        theta_cmd: (3,) servo crank commands [rad].
        wind: (3,) wind velocity [m/s], inertial frame.
        noise_position: (3,) the flight controller's position-measurement noise [m].
        noise_velocity: (3,) its velocity-estimate noise [m/s].
        noise_gyro: (3,) its gyroscope noise [rad/s].
        payload: unmodelled mass at the effector [kg] (the controllers do not know it).
        params: (8,) the true vehicle's parameters, relative deviations from the nominal
            ones (:data:`~casadi_am.sim.plant.PLANT_PARAMETERS`; zeros: nominal).
    """

    p_B_d: np.ndarray
    v_B_ff: np.ndarray
    a_B_ff: np.ndarray
    yaw: float
    theta_cmd: np.ndarray
    wind: np.ndarray
    noise_position: np.ndarray
    noise_velocity: np.ndarray
    noise_gyro: np.ndarray
    payload: float = 0.0
    params: np.ndarray = field(default_factory=lambda: np.zeros(8))


@dataclass(frozen=True)
class PlantOutputs:
    """The true quantities a plant exposes at an instant (the simulator adds sensor noise).

    Attributes:
        p_E: (3,) end-effector position [m], inertial frame.
        p_B: (3,) base position [m].
        R_B: (3, 3) attitude, body to inertial.
        q: (3,) Delta joint angles [rad].
        omega: (3,) base angular velocity [rad/s], inertial frame.
        thrust: (4,) the rotors' thrusts [N] (behind the flight controller's motor commands
            by the motors' lag); NaN for a plant that does not model them.
        mass_estimate: the flight controller's hover-thrust estimate of the mass [kg] (the
            nominal mass when its estimator is off); NaN for a plant without one.
    """

    p_E: np.ndarray
    p_B: np.ndarray
    R_B: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    thrust: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    mass_estimate: float = float("nan")


class Plant(ABC):
    """A simulated aerial manipulator advanced one control period at a time."""

    dt: float
    """The control period it advances by [s]."""

    name: str = "plant"
    """Its name in results and reports (``casadi``, ``mujoco``, ...)."""

    @abstractmethod
    def initial_state(
        self,
        p_B: np.ndarray,
        theta: np.ndarray,
        payload: float = 0.0,
        params: np.ndarray | None = None,
        v_B: np.ndarray | None = None,
        R_B: np.ndarray | None = None,
    ) -> np.ndarray:
        """The state hovering at ``p_B`` (3,) [m], level, servos at ``theta`` (3,) [rad],
        carrying ``payload`` [kg] at the effector, on the true vehicle of ``params``
        (:data:`~casadi_am.sim.plant.PLANT_PARAMETERS`; nominal when ``None``), the flight
        controller's integrator already holding what its nominal thrust does not
        (:func:`~casadi_am.sim.plant.hover_integrator`); moving at ``v_B`` (3,) [m/s] and
        tilted to ``R_B`` (3, 3) where given (a hover's residual motion: the simulator asks
        for them, and for ``params``, only with a dispersion, so a plant of the three first
        arguments still runs every nominal study)."""

    @abstractmethod
    def step(self, x: np.ndarray, u: PlantInput) -> np.ndarray:
        """The state one control period after ``x`` under ``u``."""

    @abstractmethod
    def outputs(self, x: np.ndarray) -> PlantOutputs:
        """The true outputs at state ``x``."""


__all__ = ["Plant", "PlantInput", "PlantOutputs"]
