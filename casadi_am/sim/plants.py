"""The plants a simulator can run on, by name (``--plant`` on the command line).

``casadi``: the project's own CasADi ODE (:class:`~casadi_am.sim.casadi_plant.CasadiPlant`,
the arm's moving mass lumped at the effector). ``mujoco``: MuJoCo with the closed-chain Delta
arm and distributed link masses (:class:`~casadi_am.sim.mujoco_plant.MujocoPlant`, the
``mujoco`` extra). Both are built from the same model objects.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass

from ..allocation.limits import Limits, capacity
from ..exceptions import ConfigurationError, PlantNotInstalledError, UnknownPlantError
from ..model.chain import AerialManipulator
from ..model.platform import FLIGHT_CONTROLLER_TILT, PlatformParameters
from ..tracking.feasibility import STEADY_ERROR, TILT_COUPLING, Capacity
from .casadi_plant import CasadiPlant
from .flight_controller import FlightControllerGains
from .mujoco_plant import MujocoPlant
from .plant import ServoParameters
from .plant_base import Plant

PlantBuilder = Callable[
    [
        AerialManipulator,
        PlatformParameters,
        ServoParameters,
        FlightControllerGains,
        float,
        int,
        bool,
    ],
    Plant,
]
"""``build(robot, platform, servo, gains, dt, substeps, compiled)`` -> the plant."""


@dataclass(frozen=True)
class PlantSpec:
    """A plant a simulator can be built on by name.

    Attributes:
        name: the name (``--plant``).
        build: builds it for a control period ``dt`` [s] (``substeps``: integration steps per
            period where the plant integrates itself; ``compiled``: as generated C).
        engine: the Python package its physics needs (``None``: none beyond the core), and
        extra: the casadi-am extra that installs it.
        compiles: whether ``compiled=True`` applies (a plant whose physics is C already says
            why not in ``no_compile``).
        description: one sentence for reports (``reproduce``'s cross-plant section).
        steady_error: (3,) [m] the closed loop's error holding a point on this plant, and
        tilt_coupling: [s^2] its base's altitude error after a hard diagonal start, both
            measured, what the designer's verdict keeps room for on this plant
            (:class:`~casadi_am.tracking.feasibility.Capacity`; ``docs/feasibility.md``).
    """

    name: str
    build: PlantBuilder
    description: str
    engine: str | None = None
    extra: str | None = None
    compiles: bool = True
    no_compile: str = ""
    steady_error: tuple[float, ...] = tuple(float(v) for v in STEADY_ERROR)
    tilt_coupling: float = TILT_COUPLING


def _casadi(
    robot: AerialManipulator,
    platform: PlatformParameters,
    servo: ServoParameters,
    gains: FlightControllerGains,
    dt: float,
    substeps: int,
    compiled: bool,
) -> Plant:
    return CasadiPlant(robot, platform, servo, gains, dt, substeps, compiled=compiled)


def _mujoco(
    robot: AerialManipulator,
    platform: PlatformParameters,
    servo: ServoParameters,
    gains: FlightControllerGains,
    dt: float,
    _substeps: int,
    _compiled: bool,
) -> Plant:
    return MujocoPlant(robot, platform, servo, gains, dt)


PLANTS: dict[str, PlantSpec] = {}
"""The registered plants by name, in registration order; ``casadi`` is the default."""


def register_plant(spec: PlantSpec) -> PlantSpec:
    """Make ``spec`` available by its name (``Simulator(plant=name)``, ``--plant name``)."""
    PLANTS[spec.name] = spec
    return spec


register_plant(
    PlantSpec(
        "casadi",
        _casadi,
        "the project's own CasADi ODE (rigid base, the arm's moving mass lumped at the "
        "effector, its reaction from the arm's kinematics).",
    )
)
register_plant(
    PlantSpec(
        "mujoco",
        _mujoco,
        "MuJoCo (the closed-chain Delta arm with distributed link masses, its "
        "reaction computed by the physics engine).",
        engine="mujoco",
        extra="mujoco",
        compiles=False,
        no_compile="MuJoCo's physics is compiled already",
        # Measured as the CasADi plant's (casadi-am calibrate --plant mujoco, docs/feasibility.md):
        # holding a point in drawn flights, the worst |e + b| of the tuning seeds 1000-1019
        # (1.01, 1.10, 0.33 mm at the allocation's fifth pass; 1.27 on x at its fourth) plus the
        # largest position-sensor bias a flight draws (6 mm); the diagonal-start family keeps
        # every accepted envelope with no reserve.
        steady_error=(7.01e-3, 7.10e-3, 6.33e-3),
        tilt_coupling=0.0,
    )
)

DEFAULT_PLANT = "casadi"


def plant_capacity(
    plant: str = "casadi",
    limits: Limits | None = None,
    platform: PlatformParameters | None = None,
    tilt: float = FLIGHT_CONTROLLER_TILT,
) -> Capacity:
    """What the vehicle with the allocation's ``limits``, the ``platform``'s gravity and the
    flight controller's ``tilt`` limit [rad] delivers, with the closed-loop errors measured
    on ``plant`` with the default vehicle (:func:`~casadi_am.allocation.limits.capacity`).

    Raises:
        UnknownPlantError: ``plant`` is not registered.
    """
    if plant not in PLANTS:
        raise UnknownPlantError(plant, list(PLANTS))
    spec = PLANTS[plant]
    return capacity(
        limits, platform, tilt, steady_error=spec.steady_error, tilt_coupling=spec.tilt_coupling
    )


def plant_installed(name: str) -> bool:
    """Whether the plant ``name`` can be built here (its physics engine is importable).

    Raises:
        UnknownPlantError: ``name`` is not registered.
    """
    if name not in PLANTS:
        raise UnknownPlantError(name, list(PLANTS))
    engine = PLANTS[name].engine
    return engine is None or importlib.util.find_spec(engine) is not None


def require_plant(name: str) -> str:
    """Return ``name`` if that plant can be built here (before a study starts its workers).

    Raises:
        UnknownPlantError: ``name`` is not registered (the message lists the plants).
        PlantNotInstalledError: its engine is not installed (the message says how to).
    """
    if not plant_installed(name):
        spec = PLANTS[name]
        raise PlantNotInstalledError(name, str(spec.engine), str(spec.extra))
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
        compiled: the plant as generated C (where it :attr:`~PlantSpec.compiles`).

    Raises:
        UnknownPlantError: ``name`` is not registered.
        PlantNotInstalledError: the plant's engine is not installed.
        ConfigurationError: ``compiled`` for a plant that does not compile (MuJoCo).
    """
    spec = PLANTS[require_plant(name)]
    if compiled and not spec.compiles:
        raise ConfigurationError(
            f"--compiled applies to the casadi plant ({spec.no_compile}); run the {name} plant "
            "without it"
        )
    return spec.build(robot, platform, servo, gains, dt, substeps, compiled)


__all__ = [
    "DEFAULT_PLANT",
    "PLANTS",
    "PlantSpec",
    "make_plant",
    "plant_capacity",
    "plant_installed",
    "register_plant",
    "require_plant",
]
