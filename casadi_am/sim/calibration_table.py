"""A scenario file's ``[calibration.<plant>]`` tables: the closed-loop numbers measured for its
vehicle on a plant (``casadi-am calibrate``, :mod:`casadi_am.studies.calibration`).

The designer's verdict keeps room for two errors its per-axis model does not produce
(``docs/feasibility.md``): the loop's error holding a point (``steady_error``, (3,) [m]) and
the base's altitude error after a hard diagonal start (``tilt_coupling`` [s^2]). Each plant
carries the values measured on it with the default robot (:class:`~casadi_am.sim.plants.
PlantSpec`); a vehicle of one's own measures its own, and a table here puts them in place of
the plant's wherever the designer judges that vehicle on that plant. A key the table leaves
out keeps the plant's value.

    [calibration.casadi]
    steady_error = [0.0006, 0.0005, 0.0003]
    tilt_coupling = 0.002
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError, is_real
from ..tracking.feasibility import Capacity
from .plants import PLANTS

KEYS = {
    "steady_error": "a list of 3 numbers >= 0 [m] (x, y, z)",
    "tilt_coupling": "a number >= 0 [s^2]",
}
"""The keys of a ``[calibration.<plant>]`` table and what each accepts."""


@dataclass(frozen=True)
class Calibration:
    """What a ``[calibration.<plant>]`` table sets; ``None``: the plant's value.

    Attributes:
        steady_error: (3,) [m] the loop's error holding a point, per axis.
        tilt_coupling: [s^2] the altitude error per m/s^2 of diagonal start.
    """

    steady_error: tuple[float, float, float] | None = None
    tilt_coupling: float | None = None

    def applied(self, capacity: Capacity) -> Capacity:
        """``capacity`` with the values this calibration sets."""
        if self.steady_error is not None:
            capacity = replace(capacity, steady_error=np.array(self.steady_error))
        if self.tilt_coupling is not None:
            capacity = replace(capacity, tilt_coupling=float(self.tilt_coupling))
        return capacity


def _number(value: Any) -> bool:
    """A finite TOML number >= 0."""
    return is_real(value) and value >= 0


def parse_calibration(table: Any, source: str) -> dict[str, Calibration]:
    """The ``[calibration]`` table of ``source``: one :class:`Calibration` per plant named.

    Raises:
        ConfigurationError: not a table of tables, a plant that is not registered, an unknown
            key, or a value out of range (the message names the key and what it accepts).
    """
    where = f"{source} [calibration]"
    if not isinstance(table, dict):
        raise ConfigurationError(f"{where}: expected a table of plants, got {table!r}")
    out = {}
    for plant, keys in table.items():
        here = f"{source} [calibration.{plant}]"
        if plant not in PLANTS:
            raise ConfigurationError(
                f"{where}: unknown plant {plant!r}; registered plants: {', '.join(PLANTS)}"
            )
        if not isinstance(keys, dict):
            raise ConfigurationError(f"{here}: expected a table, got {keys!r}")
        for key, value in keys.items():
            if key not in KEYS:
                raise ConfigurationError(
                    f"{here}: unknown key {key!r}; known keys: {', '.join(KEYS)}"
                )
            ok = (
                isinstance(value, list) and len(value) == 3 and all(_number(v) for v in value)
                if key == "steady_error"
                else _number(value)
            )
            if not ok:
                raise ConfigurationError(f"{here}: {key} = {value!r}: expected {KEYS[key]}")
        steady = keys.get("steady_error")
        coupling = keys.get("tilt_coupling")
        out[plant] = Calibration(
            None if steady is None else (float(steady[0]), float(steady[1]), float(steady[2])),
            None if coupling is None else float(coupling),
        )
    return out


__all__ = ["KEYS", "Calibration", "parse_calibration"]
