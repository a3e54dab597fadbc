"""Running a scenario with a method: the one place that wires model, controller and plant."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from ..allocation.allocator import ReferenceAllocator
from ..backends.registry import DEFAULT_BACKEND, backend_class
from ..backends.settings import SolverSettings
from ..controllers.mpc_generated import compiled_backend
from ..controllers.registry import make_controller
from ..exceptions import ConfigurationError
from ..model.chain import default_robot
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
) -> SimulationResult:
    """Simulate ``method`` on ``scenario``.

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

    Raises:
        UnknownBackendError, UnknownPlantError, ConfigurationError, UnreachableError: bad
            inputs, before the run.
    """
    if isinstance(scenario, str | Path):
        scenario = load_scenario(scenario)
    elif not isinstance(scenario, Scenario):
        raise ConfigurationError(
            f"scenario = {scenario!r}: expected a Scenario, a built-in name "
            f"({', '.join(BUILT_IN)}) or the path of a TOML file"
        )
    backend_class(backend)  # fail on a bad name before building anything
    solver = deadline_settings(deadline, compiled)
    sim = simulator or Simulator(
        **scenario.vehicle.simulator_parts(), settings=settings, plant=plant, compiled=compiled
    )
    comp = (
        scenario.rotation_compensation if rotation_compensation is None else rotation_compensation
    )
    limits = sim.limits
    if scenario.arm_approach_time is not None:
        limits = replace(limits, arm_approach_time=scenario.arm_approach_time)
    allocator = ReferenceAllocator(
        sim.robot,
        limits,
        dt=sim.settings.dt,
        backend=backend,
        rotation_compensation=comp,
        centric=scenario.centric,
        compiled=compiled,
        settings=solver,
    )
    options = scenario.methods.get(method)
    if compiled and method == "mpc":  # its generated step, where it has one (daqp)
        options = {**(options or {})}
        options["backend"] = compiled_backend(options.get("backend", backend))
    controller = make_controller(method, allocator, scenario.gains, options)
    task = scenario.task(use_paper_c=use_paper_c, t_p=t_p)
    duration = scenario.duration_for(t_p)
    run = sim.run_compiled if compiled and supports_compiled_loop(controller) else sim.run
    return run(controller, task, scenario.start, duration, seed=seed, progress=progress)


def with_t_p(scenario: Scenario, t_p: float) -> Scenario:
    """A copy of ``scenario`` with another preset time (and room for the terminal window)."""
    return replace(scenario, t_p=t_p, duration=scenario.duration_for(t_p))


__all__ = ["deadline_settings", "default_robot", "run_scenario", "with_t_p"]
