"""A scenario file's ``[allocation]`` table: the keys it may hold, and what they set.

The keys set what every method that ends in the allocator shares: the paper's rotation term,
the effector-centric reference update (:class:`~casadi_am.allocation.update.EffectorCentric`),
the arm box's approach time (:class:`~casadi_am.allocation.Limits`) and the QP's pull of the
arm towards the centre of its box (:class:`~casadi_am.allocation.AllocationWeights`'s
``center`` and ``center_gain``). A key the table does not hold keeps the library default.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from ..allocation.update import EffectorCentric
from ..allocation.weights import AllocationWeights
from ..exceptions import ConfigurationError, is_number, is_real

ALLOCATION_KEYS = {
    "rotation_compensation": "true or false",
    "effector_centric": "true or false",
    "base_band": "a positive number or 3 of them [m]",
    "base_gain": "a number in [0, 1.5]",
    "tilt_gain": "a number in [0, 1.5]",
    "tilt_lead": "a number of seconds in [0, 0.5]",
    "arm_approach_time": "a number of seconds >= 0",
    "center_weight": "a number >= 0 (0: no pull to the arm box's centre)",
    "center_gain": "a number >= 0 [1/s]",
}
"""The ``[allocation]`` keys and what each accepts."""

_BOOLEAN = ("rotation_compensation", "effector_centric")


@dataclass(frozen=True)
class AllocationTable:
    """What an ``[allocation]`` table sets.

    Attributes:
        rotation_compensation: the paper's rotation term in the QP.
        centric: the effector-centric reference update.
        arm_approach_time: the arm box's approach time [s], or ``None`` for the
            :class:`~casadi_am.allocation.Limits` default.
        weights: the QP's weights, the centring's from the table (``center_weight``,
            ``center_gain``), the effort weights those :func:`parse_allocation` started from
            (the library's by default).
    """

    rotation_compensation: bool = False
    centric: EffectorCentric = field(default_factory=EffectorCentric)
    arm_approach_time: float | None = None
    weights: AllocationWeights = field(default_factory=AllocationWeights)


def _check_types(table: dict[str, Any], where: str) -> None:
    """Every key known and of its type: exact, so a string is not a boolean and a boolean
    is not a number."""
    for key, val in table.items():
        if key not in ALLOCATION_KEYS:
            known = ", ".join(ALLOCATION_KEYS)
            raise ConfigurationError(f"{where}: unknown key {key!r}; known keys: {known}")
        numbers = val if key == "base_band" and isinstance(val, list) else [val]
        ok = isinstance(val, bool) if key in _BOOLEAN else all(is_number(v) for v in numbers)
        if not ok:
            raise ConfigurationError(f"{where}: {key} = {val!r}: expected {ALLOCATION_KEYS[key]}")


def parse_allocation(
    table: Any, source: str, start: AllocationTable | None = None
) -> AllocationTable:
    """What the ``[allocation]`` table ``table`` of ``source`` sets.

    Args:
        table: the table's keys (:data:`ALLOCATION_KEYS`).
        source: where it was read, for the messages.
        start: what a key the table does not name keeps (the library's defaults when
            ``None``); its effort weights are kept whatever the table says, since the table
            sets only the centring.

    Raises:
        ConfigurationError: not a table, an unknown key, or a value of the wrong type or
            out of range (the message names the key and what it accepts).
    """
    where = f"{source} [allocation]"
    if not isinstance(table, dict):
        raise ConfigurationError(f"{where}: expected a table, got {table!r}")
    _check_types(table, where)
    start = start or AllocationTable()
    for key in ("center_weight", "center_gain"):
        val = table.get(key, 0.0)
        if not (is_real(val) and val >= 0):
            raise ConfigurationError(f"{where}: {key} = {val!r}: expected {ALLOCATION_KEYS[key]}")
    was, w = start.centric, start.weights
    try:
        centric = EffectorCentric(
            enabled=table.get("effector_centric", was.enabled),
            base_band=table.get("base_band", was.base_band),
            base_gain=float(table.get("base_gain", was.base_gain)),
            tilt_gain=float(table.get("tilt_gain", was.tilt_gain)),
            tilt_lead=float(table.get("tilt_lead", was.tilt_lead)),
        )
        weights = replace(
            w,
            center=float(table.get("center_weight", w.center)),
            center_gain=float(table.get("center_gain", w.center_gain)),
        )
    except ConfigurationError as err:
        raise ConfigurationError(f"{where}: {err}") from err
    approach = table.get("arm_approach_time", start.arm_approach_time)
    if approach is not None and not (is_real(approach) and approach >= 0):
        raise ConfigurationError(
            f"{where}: arm_approach_time = {approach!r}: "
            f"expected {ALLOCATION_KEYS['arm_approach_time']}"
        )
    return AllocationTable(
        table.get("rotation_compensation", start.rotation_compensation),
        centric,
        None if approach is None else float(approach),
        weights,
    )


__all__ = ["ALLOCATION_KEYS", "AllocationTable", "parse_allocation"]
