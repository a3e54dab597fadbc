"""What the compiled loop (:mod:`casadi_am.sim.compiled_loop`) asks of a controller, so that
it never looks inside one.

A controller says how its period compiles (:attr:`Controller.compiled_form
<casadi_am.controllers.base.Controller.compiled_form>`): ``"law"`` for a law composed with the
allocation (the preset method, CLIK), ``"mpc"`` for the MPC's QP data compiled around a Python
solve, ``"mpc-c"`` for the MPC's generated C step, ``None`` for none. A ``"law"`` controller
gives its law symbolically (:class:`CompiledLaw`), the state the law carries between periods
(``law_state`` / ``set_law_state``) and its task's parameters by name (:data:`TASK_PARAMETERS`);
every compiled controller gives a fingerprint of what its compiled form depends on, the
compiled loop's cache key.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError


class ParameterLayout:
    """Named slices of one parameter vector: a struct for a compiled Function's input.

    Args:
        fields: ``(name, size)`` in the vector's order.
    """

    def __init__(self, fields: tuple[tuple[str, int], ...]) -> None:
        self.fields = fields
        self.slices: dict[str, slice] = {}
        start = 0
        for name, n in fields:
            self.slices[name] = slice(start, start + n)
            start += n
        self.size = start

    def split(self, v: Any) -> dict[str, Any]:
        """``v`` (a vector of :attr:`size`, symbolic or numeric) by field name."""
        return {name: v[sl] for name, sl in self.slices.items()}

    def pack(self, values: Mapping[str, Any]) -> np.ndarray:
        """The vector of ``values`` by field name; a field not given is zeros.

        Raises:
            ConfigurationError: a name that is not a field, or a value of the wrong size.
        """
        out = np.zeros(self.size)
        for name, value in values.items():
            if name not in self.slices:
                raise ConfigurationError(f"parameter {name!r}: expected one of {list(self.slices)}")
            v = np.asarray(value, dtype=float).ravel()
            sl = self.slices[name]
            if v.size != sl.stop - sl.start:
                raise ConfigurationError(
                    f"parameter {name!r} has {v.size} entries, expected {sl.stop - sl.start}"
                )
            out[sl] = v
        return out


TASK_PARAMETERS = ParameterLayout(
    (
        ("p_O", 3),  # target position [m]
        ("pdot_O", 3),  # target velocity [m/s]
        ("e0", 3),  # the preset trajectory's initial error [m]
        ("b", 3),  # its b [m/s]
        ("c", 3),  # its c [1/s]
        ("decay", 1),  # the envelope's l_E [1/s]
        ("payload", 1),  # the plant's unmodelled payload [kg] (the simulator's, not the law's)
        ("plant", 8),  # the true vehicle's parameters (sim.plant.PLANT_PARAMETERS; ditto)
    )
)
"""The constant task input of a compiled period."""


@dataclass(frozen=True)
class CompiledLaw:
    """A controller's law as the compiled loop composes it.

    Attributes:
        n_state: size of the state the law carries between periods.
        expr: ``(t, p_E, task, state) -> (pdot_Ed, state_next, alpha, delta_hat, z_sigma)``:
            time [s], the measured effector position (3,) [m], the task's parameters by name
            (:data:`TASK_PARAMETERS`), the law's state; the desired effector velocity (3,)
            [m/s], the next state, the preset trajectory (3,) [m] (NaN for a law without
            one), the law's estimate of ``Delta`` (3,) [m/s] (zeros for a law without an
            observer) and the law's own ``z`` and ``sigma`` (6,) [m] (NaN for a law without
            them; the ``Delta`` decomposition's law terms, :mod:`casadi_am.sim.delta`).
            Symbolic in, symbolic out.
        after_update: ``(state_next, s_B, sdot_B, p_B_d) -> state_next``: the law's next
            state once the allocation of the period is known (the base reference before it
            (3,) [m], the base's command (3,) [m/s], the base reference sent (3,) [m]);
            ``None``: the state ``expr`` gave.
    """

    n_state: int
    expr: Callable[[Any, Any, dict[str, Any], Any], tuple[Any, ...]]
    after_update: Callable[[Any, Any, Any, Any], Any] | None = None


COMPILED_FORMS = ("law", "mpc", "mpc-c")
"""The values of ``Controller.compiled_form`` other than ``None``."""


__all__ = ["COMPILED_FORMS", "TASK_PARAMETERS", "CompiledLaw", "ParameterLayout"]
