"""casadi-am: prespecified-performance kinematic tracking control for aerial manipulators.

The package follows the data flow of the controller::

    model       (casadi_am.model)       kinematics of the Delta arm and the aerial chain
    tracking    (casadi_am.tracking)    envelope, preset trajectory, sliding-mode law -> pdot_E,d
"""

from .exceptions import (
    AssemblyError,
    BackendError,
    BackendNotInstalledError,
    CasadiAmError,
    CasadiAmWarning,
    ConfigurationError,
    EnvelopeError,
    GeometryError,
    LemmaWarning,
    LimitsError,
    MeasurementError,
    UnknownBackendError,
    UnreachableError,
)
from .model import (
    ARM_ANGLES,
    AerialManipulator,
    DeltaArm,
    DeltaGeometry,
    FourBar,
    PlatformParameters,
)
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

__version__ = "0.1.0"

__all__ = [
    "ARM_ANGLES",
    "AerialManipulator",
    "AssemblyError",
    "BackendError",
    "BackendNotInstalledError",
    "CasadiAmError",
    "CasadiAmWarning",
    "Certificate",
    "ConfigurationError",
    "DeltaArm",
    "DeltaGeometry",
    "DesignReport",
    "Envelope",
    "EnvelopeError",
    "FourBar",
    "GeometryError",
    "LemmaWarning",
    "LimitsError",
    "MeasurementError",
    "PlatformParameters",
    "PresetTrackingLaw",
    "PresetTrajectory",
    "TrackingGains",
    "TrackingStep",
    "UnknownBackendError",
    "UnreachableError",
    "__version__",
    "design_from_metrics",
    "preset_law_function",
]
