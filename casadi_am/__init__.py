"""casadi-am: prespecified-performance kinematic tracking control for aerial manipulators.

The package follows the data flow of the controller::

    model       (casadi_am.model)       kinematics of the Delta arm and the aerial chain
    tracking    (casadi_am.tracking)    envelope, preset trajectory, sliding-mode law -> pdot_E,d
    allocation  (casadi_am.allocation)  limits -> velocity box, QP data, reference allocator
    backends    (casadi_am.backends)    QP solvers by name                            -> sdot*
    controllers (casadi_am.controllers) Controller / Measurement / Task: the methods behind one
                                        interface (preset, CLIK, MPC)
    plant       (casadi_am.sim)         Simulator, scenarios, run_scenario     -> measurements
"""

from ._version import __version__
from .allocation import (
    AllocationQP,
    AllocationStep,
    AllocationWeights,
    Limits,
    ReferenceAllocator,
    allocation_qp_function,
    velocity_box,
)
from .backends import (
    DEFAULT_BACKEND,
    QPProblem,
    Solution,
    SolverSettings,
    available_backends,
    make_backend,
    solve_box_qp,
    solve_qp,
)
from .controllers import (
    AllocatedController,
    ControlCommand,
    Controller,
    Measurement,
    PresetController,
    Task,
    register_controller,
)
from .exceptions import (
    AssemblyError,
    BackendError,
    BackendNotInstalledError,
    CacheWarning,
    CasadiAmError,
    CasadiAmWarning,
    ClusterError,
    CodegenError,
    ConfigurationError,
    EnvelopeError,
    EvaluationError,
    GeometryError,
    InfeasibleTaskError,
    LemmaWarning,
    LimitsError,
    MeasurementError,
    NotResetError,
    OutputNotEmptyError,
    PlantNotInstalledError,
    SimulationDivergedError,
    UnknownBackendError,
    UnknownPlantError,
    UnreachableError,
)
from .model import (
    ARM_ANGLES,
    AerialManipulator,
    DeltaArm,
    DeltaGeometry,
    FourBar,
    PlatformParameters,
    default_robot,
)
from .sim import Simulator, load_scenario
from .sim.runner import run_grasp_and_carry, run_scenario
from .tracking import (
    Certificate,
    DesignReport,
    Envelope,
    PresetTrackingLaw,
    PresetTrajectory,
    TrackingGains,
    TrackingStep,
    design_from_metrics,
    preset_law_function,
)

__all__ = [
    "ARM_ANGLES",
    "DEFAULT_BACKEND",
    "AerialManipulator",
    "AllocatedController",
    "AllocationQP",
    "AllocationStep",
    "AllocationWeights",
    "AssemblyError",
    "BackendError",
    "BackendNotInstalledError",
    "CacheWarning",
    "CasadiAmError",
    "CasadiAmWarning",
    "Certificate",
    "ClusterError",
    "CodegenError",
    "ConfigurationError",
    "ControlCommand",
    "Controller",
    "DeltaArm",
    "DeltaGeometry",
    "DesignReport",
    "Envelope",
    "EnvelopeError",
    "EvaluationError",
    "FourBar",
    "GeometryError",
    "InfeasibleTaskError",
    "LemmaWarning",
    "Limits",
    "LimitsError",
    "Measurement",
    "MeasurementError",
    "NotResetError",
    "OutputNotEmptyError",
    "PlantNotInstalledError",
    "PlatformParameters",
    "PresetController",
    "PresetTrackingLaw",
    "PresetTrajectory",
    "QPProblem",
    "ReferenceAllocator",
    "SimulationDivergedError",
    "Simulator",
    "Solution",
    "SolverSettings",
    "Task",
    "TrackingGains",
    "TrackingStep",
    "UnknownBackendError",
    "UnknownPlantError",
    "UnreachableError",
    "__version__",
    "allocation_qp_function",
    "available_backends",
    "default_robot",
    "design_from_metrics",
    "load_scenario",
    "make_backend",
    "preset_law_function",
    "register_controller",
    "run_grasp_and_carry",
    "run_scenario",
    "solve_box_qp",
    "solve_qp",
    "velocity_box",
]
