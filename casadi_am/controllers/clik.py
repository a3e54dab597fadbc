"""CLIK baseline: ``pdot_E,d = pdot_O - K_p e (- K_d edot)``, fed to the same QP allocation
(the paper's comparison method, after Baizid et al. 2017)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from ..allocation.allocator import ReferenceAllocator
from ..exceptions import ConfigurationError
from ..fastfn import FastFunction
from .allocated import AllocatedController
from .base import Measurement, Task
from .compiled_form import CompiledLaw


@cache
def clik_law_function() -> ca.Function:
    """``clik_law(e, e_prev, edot_prev, pdot_O, Kp, Kd, a, dt) -> (pdot_Ed, edot)``: the error
    rate filtered to first order, ``edot = (1 - a) edot_prev + a (e - e_prev) / dt`` with
    ``a = dt / (T_f + dt)``, and ``pdot_Ed = pdot_O - Kp e - Kd edot`` (per axis; vectors (3,)
    [m], [m/s], gains [1/s] and [-], ``dt`` [s]). The Python controller evaluates it and the
    compiled loop composes it: the law written once."""
    e, e_prev, edot_prev, pdot_O, Kp, Kd = (
        ca.SX.sym(n, 3) for n in ("e", "e_prev", "edot_prev", "pdot_O", "Kp", "Kd")
    )
    a, dt = ca.SX.sym("a"), ca.SX.sym("dt")
    edot = (1 - a) * edot_prev + a * (e - e_prev) / dt
    pdot_Ed = pdot_O - Kp * e - Kd * edot
    return ca.Function(
        "clik_law",
        [e, e_prev, edot_prev, pdot_O, Kp, Kd, a, dt],
        [pdot_Ed, edot],
        ["e", "e_prev", "edot_prev", "pdot_O", "Kp", "Kd", "a", "dt"],
        ["pdot_Ed", "edot"],
    )


@dataclass(frozen=True)
class ClikSettings:
    """Gains of CLIK (a scenario's ``[methods.clik]`` table).

    Attributes:
        Kp: proportional gain [1/s]; the shipped scenarios set the tuned value.
        Kd: derivative gain [dimensionless].
        rate_filter: time constant of the error-rate filter [s].
    """

    Kp: float = 1.0
    Kd: float = 0.0
    rate_filter: float = 0.05

    def __post_init__(self) -> None:
        _check_gains(np.asarray(self.Kp, dtype=float), np.asarray(self.Kd), self.rate_filter)


def _check_gains(Kp: np.ndarray, Kd: np.ndarray, rate_filter: float) -> None:
    if np.any(Kp <= 0) or np.any(Kd < 0) or not rate_filter > 0:
        raise ConfigurationError(
            f"CLIK gains Kp = {Kp}, Kd = {Kd}, rate_filter = {rate_filter}: "
            "Kp must be positive, Kd non-negative and the filter's time constant positive"
        )


class ClikController(AllocatedController):
    """Closed-loop inverse kinematics with the QP allocation.

    Args:
        allocator: the reference allocator.
        Kp: proportional gain [1/s] (scalar or per axis).
        Kd: derivative gain [dimensionless]; the error rate is a first-order filtered
            difference of the measured error (time constant ``rate_filter`` [s]).
        rate_filter: [s].
    """

    name = "clik"
    compiled_form = "law"

    def __init__(
        self,
        allocator: ReferenceAllocator,
        Kp: float | np.ndarray = ClikSettings.Kp,
        Kd: float | np.ndarray = ClikSettings.Kd,
        rate_filter: float = ClikSettings.rate_filter,
    ) -> None:
        super().__init__(allocator)
        self.Kp = np.broadcast_to(np.asarray(Kp, dtype=float), (3,)).copy()
        self.Kd = np.broadcast_to(np.asarray(Kd, dtype=float), (3,)).copy()
        _check_gains(self.Kp, self.Kd, rate_filter)
        self.rate_filter = float(rate_filter)
        self._e_prev = np.zeros(3)
        self._edot = np.zeros(3)
        self._law = FastFunction(clik_law_function())

    @property
    def _a(self) -> float:
        """The rate filter's ``a = dt / (T_f + dt)``."""
        return self.dt / (self.rate_filter + self.dt)

    def _reset_law(self, task: Task, meas: Measurement) -> None:
        self._e_prev = meas.p_E - task.target_at(meas.t)
        self._edot = np.zeros(3)

    def _velocity(self, meas: Measurement) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        task = self._require_task()
        e = meas.p_E - task.target_at(meas.t)
        pdot_Ed, self._edot = self._law(
            e, self._e_prev, self._edot, task.target_velocity, self.Kp, self.Kd, self._a, self.dt
        )
        self._e_prev = e
        return pdot_Ed, {}

    def compiled_law(self) -> CompiledLaw:
        """:func:`clik_law_function`, state ``(e_prev, edot)`` (6,)."""
        Kp, Kd, a, dt = self.Kp, self.Kd, self._a, self.dt

        def expr(t: Any, p_E: Any, par: dict[str, Any], st: Any) -> tuple[Any, ...]:
            e = p_E - par["p_O"]
            pdot_Ed, edot = clik_law_function()(e, st[0:3], st[3:6], par["pdot_O"], Kp, Kd, a, dt)
            return pdot_Ed, ca.vertcat(e, edot), ca.DM.nan(3), ca.DM.zeros(3), ca.DM.nan(6)

        return CompiledLaw(6, expr)

    def law_state(self) -> np.ndarray:
        return np.concatenate([self._e_prev, self._edot])

    def set_law_state(self, state: np.ndarray) -> None:
        self._e_prev, self._edot = state[:3].copy(), state[3:6].copy()

    def law_fingerprint(self) -> tuple[object, ...]:
        return (tuple(self.Kp), tuple(self.Kd), self.rate_filter)


__all__ = ["ClikController", "ClikSettings"]
