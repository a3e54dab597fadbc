"""The plants a simulator can run on, by name (``--plant`` on the command line).

``casadi``: the project's own CasADi ODE (:class:`~casadi_am.sim.casadi_plant.CasadiPlant`,
the arm's moving mass lumped at the effector). ``mujoco``: MuJoCo with the closed-chain Delta
arm and distributed link masses (:class:`~casadi_am.sim.mujoco_plant.MujocoPlant`, the
``mujoco`` extra). Both are built from the same model objects.
"""

from __future__ import annotations

import importlib.util

from ..exceptions import ConfigurationError, PlantNotInstalledError, UnknownPlantError
from ..model.chain import AerialManipulator
from ..model.platform import PlatformParameters
from .flight_controller import FlightControllerGains
from .plant import ServoParameters
from .plant_base import Plant

PLANTS = ("casadi", "mujoco")
"""The registered plant names; ``casadi`` is the default."""

DEFAULT_PLANT = "casadi"


def plant_installed(name: str) -> bool:
    """Whether the plant ``name`` can be built here (its physics engine is importable).

    Raises:
        UnknownPlantError: ``name`` is not registered.
    """
    if name not in PLANTS:
        raise UnknownPlantError(name, PLANTS)
    return name != "mujoco" or importlib.util.find_spec("mujoco") is not None


def require_plant(name: str) -> str:
    """Return ``name`` if that plant can be built here (before a study starts its workers).

    Raises:
        UnknownPlantError: ``name`` is not registered (the message lists the plants).
        PlantNotInstalledError: its engine is not installed (the message says how to).
    """
    if not plant_installed(name):
        raise PlantNotInstalledError(name, "mujoco", "mujoco")
    return name


def make_plant(
    name: str,
    robot: AerialManipulator,
    platform: PlatformParameters,
    servo: ServoParameters,
    gains: FlightControllerGains,
    dt: float,
    substeps: int,
    compiled: bool = False,
) -> Plant:
    """Build the plant ``name`` for a control period ``dt`` [s].

    Args:
        substeps: integration steps per period of the CasADi plant (MuJoCo keeps its own
            step, :class:`~casadi_am.sim.mujoco_model.MujocoSettings`).
        compiled: the CasADi plant as generated C.

    Raises:
        UnknownPlantError: ``name`` is not registered.
        PlantNotInstalledError: the plant's engine is not installed.
        ConfigurationError: ``compiled`` for MuJoCo (its physics is MuJoCo's own C already).
    """
    if require_plant(name) == "mujoco":
        from .mujoco_plant import MujocoPlant

        if compiled:
            raise ConfigurationError(
                "--compiled applies to the casadi plant (MuJoCo's physics is compiled already);"
                " run the mujoco plant without it"
            )
        return MujocoPlant(robot, platform, servo, gains, dt)
    from .casadi_plant import CasadiPlant

    return CasadiPlant(robot, platform, servo, gains, dt, substeps, compiled=compiled)


__all__ = ["DEFAULT_PLANT", "PLANTS", "make_plant", "plant_installed", "require_plant"]
