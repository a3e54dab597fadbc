"""The tracking-law stage: envelope, preset trajectory, design, sliding-mode law (and the
optional observer of ``Delta`` it may compensate)."""

from .design import DesignReport, design_from_metrics
from .envelope import Envelope
from .gains import TrackingGains
from .law import PresetTrackingLaw, TrackingStep, anchor_unwind_function, preset_law_function
from .observer import observer_gains, observer_update_expr
from .preset import Certificate, PresetTrajectory, alpha_terms

__all__ = [
    "Certificate",
    "DesignReport",
    "Envelope",
    "PresetTrackingLaw",
    "PresetTrajectory",
    "TrackingGains",
    "TrackingStep",
    "alpha_terms",
    "anchor_unwind_function",
    "design_from_metrics",
    "observer_gains",
    "observer_update_expr",
    "preset_law_function",
]
