"""Running a scenario with a method: the one place that wires model, controller and plant."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..allocation.allocator import ReferenceAllocator
from ..backends.registry import DEFAULT_BACKEND, backend_class
from ..backends.settings import SolverSettings
from ..controllers.mpc_generated import compiled_backend
from ..controllers.registry import make_controller
from ..exceptions import ConfigurationError
from ..model.chain import default_robot
from .carry import Carry, CarryResult, carry_seed
from .compiled_loop import supports_compiled_loop
from .plants import DEFAULT_PLANT
from .scenario import BUILT_IN, Scenario, load_scenario
from .simulator import SimulationResult, SimulationSettings, Simulator


def deadline_settings(deadline: float | None, compiled: bool) -> SolverSettings:
    """The QP solver settings of a run with this deadline [s] (``None``: none, the default).

    Raises:
        ConfigurationError: a deadline that is not positive, or a deadline with the compiled
            path (it runs the period in C without a clock).
    """
    if deadline is not None and compiled:
        raise ConfigurationError(
            "a QP deadline needs the Python loop, which times each solve: the compiled path "
            "runs the period in C without a clock; drop --compiled or the deadline "
            "(--deadline-ms)"
        )
    return SolverSettings(deadline=deadline)


def run_scenario(
    scenario: Scenario | str | Path,
    method: str = "preset",
    seed: int = 0,
    *,
    t_p: float | None = None,
    backend: str = DEFAULT_BACKEND,
    use_paper_c: bool = False,
    rotation_compensation: bool | None = None,
    simulator: Simulator | None = None,
    settings: SimulationSettings | None = None,
    plant: str = DEFAULT_PLANT,
    compiled: bool = False,
    deadline: float | None = None,
    progress: Callable[[float], None] | None = None,
    start: np.ndarray | None = None,
) -> SimulationResult:
    """Simulate ``method`` on ``scenario`` (its task alone: a ``[carry]`` after it is
    :func:`run_grasp_and_carry`'s).

    Args:
        scenario: the experiment, or a built-in name or TOML file
            (:func:`~casadi_am.sim.scenario.load_scenario`).
        method: ``preset`` (and the baselines, once registered).
        seed: seed of the noise.
        t_p: preset time [s], overriding the scenario's.
        backend: QP backend of the allocator.
        use_paper_c: use the paper's ``c`` instead of Lemma 1's (warns when it breaks it).
        rotation_compensation: the allocation's rotation term; the scenario's by default.
        simulator: a simulator to reuse (building one costs about 0.1 s); its vehicle is
            flown. Without one, the scenario's vehicle (:attr:`Scenario.vehicle`).
        settings: simulation settings when no simulator is given.
        plant: the plant to build when no simulator is given (:data:`~casadi_am.sim.plants.PLANTS`).
        compiled: the generated-C path (:meth:`Simulator.run_compiled`): the preset
            method's and CLIK's whole period in C; the MPC on DAQP as its generated C step
            (:func:`~casadi_am.controllers.mpc_generated.compiled_backend`: ``c-daqp``), on
            another backend compiled around its Python QP solve; other methods in Python on
            the compiled plant. A simulator built here is built
            compiled.
        progress: called with the simulated time as the run goes.
        start: where the run starts: a hover at the scenario's ``start`` (``None``), or a
            plant state to go on from (a previous run's
            :attr:`~casadi_am.sim.recording.SimulationResult.final_state`).

    Raises:
        UnknownBackendError, UnknownPlantError, ConfigurationError, UnreachableError: bad
            inputs, before the run.
    """
    scenario = _scenario(scenario)
    backend_class(backend)  # fail on a bad name before building anything
    solver = deadline_settings(deadline, compiled)
    sim = simulator or _simulator(scenario, settings, plant, compiled)
    comp = (
        scenario.rotation_compensation if rotation_compensation is None else rotation_compensation
    )
    limits = sim.limits
    if scenario.arm_approach_time is not None:
        limits = replace(limits, arm_approach_time=scenario.arm_approach_time)
    allocator = ReferenceAllocator(
        sim.robot,
        limits,
        scenario.weights,
        dt=sim.settings.dt,
        backend=backend,
        rotation_compensation=comp,
        centric=scenario.centric,
        compiled=compiled,
        settings=solver,
    )
    controller = make_controller(
        method, allocator, scenario.gains, _options(scenario, method, backend, compiled)
    )
    task = scenario.task(use_paper_c=use_paper_c, t_p=t_p)
    duration = scenario.duration_for(t_p)
    run = sim.run_compiled if compiled and supports_compiled_loop(controller) else sim.run
    where = scenario.start if start is None else start
    return run(controller, task, where, duration, seed=seed, progress=progress)


def _scenario(scenario: Scenario | str | Path) -> Scenario:
    """``scenario``, loaded where it is a built-in name or a file.

    Raises:
        ConfigurationError: neither a Scenario, a built-in name nor a readable file.
    """
    if isinstance(scenario, str | Path):
        return load_scenario(scenario)
    if not isinstance(scenario, Scenario):
        raise ConfigurationError(
            f"scenario = {scenario!r}: expected a Scenario, a built-in name "
            f"({', '.join(BUILT_IN)}) or the path of a TOML file"
        )
    return scenario


def _simulator(
    scenario: Scenario, settings: SimulationSettings | None, plant: str, compiled: bool
) -> Simulator:
    """A simulator of the scenario's vehicle on ``plant`` (built compiled with ``compiled``)."""
    return Simulator(
        **scenario.vehicle.simulator_parts(), settings=settings, plant=plant, compiled=compiled
    )


def _options(
    scenario: Scenario, method: str, backend: str, compiled: bool
) -> dict[str, Any] | None:
    """The scenario's options for ``method``; on the compiled path the MPC's backend is its
    generated step's, where it has one (:func:`compiled_backend`: daqp)."""
    options = scenario.methods.get(method)
    if compiled and method == "mpc":
        options = {**(options or {})}
        options["backend"] = compiled_backend(options.get("backend", backend))
    return options


def run_grasp_and_carry(
    scenario: Scenario | str | Path,
    method: str = "preset",
    seed: int = 0,
    *,
    backend: str = DEFAULT_BACKEND,
    simulator: Simulator | None = None,
    settings: SimulationSettings | None = None,
    plant: str = DEFAULT_PLANT,
    compiled: bool = False,
    deadline: float | None = None,
) -> CarryResult:
    """Simulate ``method`` on a grasp-and-carry mission (:mod:`casadi_am.sim.carry`): the
    scenario's task, then its ``[carry]`` flown on from the grasp's final state with the
    object's mass on the effector, the controller reset with the carry's task at the switch.

    Args:
        scenario: a scenario with a ``[carry]`` table (the shipped ``aerial-grasping``), or
            its name or file; another payload, say, is
            ``replace(scenario, carry=replace(scenario.carry, payload=0.5))``.
        seed: the mission's seed: the grasp leg's draws are the scenario's run of ``seed``,
            the carry's its own stream (:func:`~casadi_am.sim.carry.carry_seed`).
        backend: as :func:`run_scenario`.
        simulator: as :func:`run_scenario`; an unmodelled payload in its settings stays on
            through both legs (the object adds to it), a dispersion draws one vehicle for
            both.
        settings: as :func:`run_scenario`.
        plant: as :func:`run_scenario`.
        compiled: as :func:`run_scenario`.
        deadline: as :func:`run_scenario`, for both legs.

    Raises:
        ConfigurationError: a scenario without ``[carry]``; and what :func:`run_scenario`
            raises.
    """
    scenario = _scenario(scenario)
    leg = scenario.carry_leg()  # raises without [carry]
    mass = cast(Carry, scenario.carry).payload
    sim = simulator or _simulator(scenario, settings, plant, compiled)
    grasp = run_scenario(
        replace(scenario, carry=None),
        method,
        seed,
        backend=backend,
        simulator=sim,
        compiled=compiled,
        deadline=deadline,
    )
    # The carry flies the grasp's vehicle: a dispersion draws its flight with the mission's
    # seed on both legs (the carry's own seed gives its noise).
    disp = sim.settings.dispersion
    if disp is not None and disp.seed is None:
        disp = replace(disp, seed=seed)
    carrying = sim.with_settings(
        replace(sim.settings, payload=sim.settings.payload + mass, dispersion=disp)
    )
    carried = run_scenario(
        leg,
        method,
        carry_seed(seed),
        backend=backend,
        simulator=carrying,
        compiled=compiled,
        deadline=deadline,
        start=grasp.final_state,
    )
    return CarryResult(grasp, carried, mass)


def with_t_p(scenario: Scenario, t_p: float) -> Scenario:
    """A copy of ``scenario`` with another preset time (and room for the terminal window)."""
    return replace(scenario, t_p=t_p, duration=scenario.duration_for(t_p))


__all__ = [
    "deadline_settings",
    "default_robot",
    "run_grasp_and_carry",
    "run_scenario",
    "with_t_p",
]
