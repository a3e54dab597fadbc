"""Studies over many closed-loop runs: tuning, comparison, preset-time sweep, grasp and carry,
reproduction."""

from .carry import grasp_and_carry
from .compare import compare, sweep_tp
from .reproduce import reproduce
from .tuning import tune, tune_allocation

__all__ = ["compare", "grasp_and_carry", "reproduce", "sweep_tp", "tune", "tune_allocation"]
