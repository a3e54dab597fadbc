"""The model stage: Delta arm, four-bar linkage, aerial chain, platform parameters."""

from .chain import AerialManipulator
from .delta import ARM_ANGLES, DeltaArm, DeltaGeometry
from .fourbar import FourBar
from .platform import PlatformParameters
from .rotations import quat_to_rotation, skew

__all__ = [
    "ARM_ANGLES",
    "AerialManipulator",
    "DeltaArm",
    "DeltaGeometry",
    "FourBar",
    "PlatformParameters",
    "quat_to_rotation",
    "skew",
]
