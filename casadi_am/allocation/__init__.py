"""The allocation stage: limits -> velocity box, QP data, reference allocator."""

from .allocator import AllocationQP, AllocationStep, ReferenceAllocator
from .box import (
    RESOLVED_ACCELERATION,
    RESOLVED_NONE,
    RESOLVED_POSITION,
    velocity_box,
    velocity_box_function,
)
from .limits import Limits
from .qp import allocation_qp_function
from .weights import AllocationWeights

__all__ = [
    "RESOLVED_ACCELERATION",
    "RESOLVED_NONE",
    "RESOLVED_POSITION",
    "AllocationQP",
    "AllocationStep",
    "AllocationWeights",
    "Limits",
    "ReferenceAllocator",
    "allocation_qp_function",
    "velocity_box",
    "velocity_box_function",
]
