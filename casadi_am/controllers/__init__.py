"""Kinematic controllers behind one interface: the paper's method and its baselines."""

from .allocated import AllocatedController
from .base import ControlCommand, Controller, Measurement, Task
from .preset import PresetController
from .registry import available_methods, register_controller

__all__ = [
    "AllocatedController",
    "ControlCommand",
    "Controller",
    "Measurement",
    "PresetController",
    "Task",
    "available_methods",
    "register_controller",
]
