"""Studies over many closed-loop runs: tuning, comparison, preset-time sweep, grasp and carry,
reproduction, and the designer's closed-loop numbers for a vehicle (calibration)."""

from .calibration import calibrate, calibration_table
from .carry import grasp_and_carry
from .compare import compare, sweep_tp
from .reproduce import reproduce
from .tuning import tune, tune_allocation

__all__ = [
    "calibrate",
    "calibration_table",
    "compare",
    "grasp_and_carry",
    "reproduce",
    "sweep_tp",
    "tune",
    "tune_allocation",
]
