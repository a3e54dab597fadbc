"""The carry after a grasp: a second task flown on from where the first ended, with the
grasped object's mass on the effector.

A scenario's ``[carry]`` table (the shipped ``aerial-grasping`` has one) makes its run a
two-leg mission, :func:`~casadi_am.sim.runner.run_grasp_and_carry`:

1. the grasp: the scenario's own task, from a hover at its ``start``;
2. the carry: from the grasp's final plant state (flying, not re-trimmed), the object of
   ``payload`` kg attached to the effector at that instant (the plant carries it; the flight
   controller and the kinematic controller keep the nominal model, as after a real grasp of
   an object of unknown mass), and a second task: ``target`` within ``t_p`` inside its own
   envelope (``rho0``, ``rho_inf``, ``eps_ratio``), over ``duration``.

The kinematic controller is reset with the carry's task at the switch (a mission planner
handing over the next task): its preset trajectory starts from the error it measures then.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError
from ..model.platform import check_payload
from .recording import SimulationResult
from .vehicle import build_table


def _vector(value: float) -> np.ndarray:
    return np.full(3, value)


@dataclass(frozen=True)
class Carry:
    """The carry leg of a grasp-and-carry mission (a scenario's ``[carry]`` table).

    Attributes:
        target: (3,) where the object is carried to [m], inertial frame (z down).
        payload: the grasped object's mass [kg], attached to the effector at the grasp;
            0.3 kg by default (a filled 0.33 l can, or a small parcel: within the payload
            this platform's rotors lift with the tilt margin the robustness study measured).
        t_p: the carry's preset time [s].
        rho0, rho_inf: (3,) its envelope's initial and terminal bounds [m].
        eps_ratio: its ``epsilon / rho_inf`` (paper Section III-A).
        duration: how long the carry is flown [s] (at least ``t_p`` + the 5 s terminal
            window).
    """

    target: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    payload: float = 0.3
    t_p: float = 10.0
    rho0: np.ndarray = field(default_factory=lambda: _vector(2.0))
    rho_inf: np.ndarray = field(default_factory=lambda: _vector(0.02))
    eps_ratio: float = 0.1
    duration: float = 20.0

    def __post_init__(self) -> None:
        if not np.all(np.isfinite(self.target)):
            raise ConfigurationError(
                f"target = {self.target!r}: expected 3 finite numbers [m] (where the object "
                "is carried to)"
            )
        check_payload(self.payload)
        for name in ("t_p", "duration", "eps_ratio"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"{name} = {value!r}: expected a positive number")


def parse_carry(table: Any, where: str) -> Carry:
    """A :class:`Carry` from a scenario file's ``[carry]`` table.

    Raises:
        ConfigurationError: not a table, an unknown key (listing the known ones), a missing
            ``target``, a value of the wrong type or out of range.
    """
    if isinstance(table, dict) and "target" not in table:
        raise ConfigurationError(f"{where}: missing key 'target' (where the object is carried)")
    carry: Carry = build_table(Carry, table, where)
    return carry


@dataclass(frozen=True)
class CarryResult:
    """The two legs of one grasp-and-carry run.

    Attributes:
        grasp: the grasp leg (the scenario's task from its start).
        carry: the carry leg, flown on from ``grasp.final_state`` with the payload on.
        payload: the carried mass [kg].
    """

    grasp: SimulationResult
    carry: SimulationResult
    payload: float

    @property
    def inside(self) -> bool:
        """Both legs inside their envelopes throughout (the mission's promise)."""
        return all(r.metrics.envelope_violation_steps == 0 for r in (self.grasp, self.carry))

    def summary(self) -> dict[str, Any]:
        """Each leg's summary (:meth:`SimulationResult.summary`) and the mission's facts, as
        a JSON-ready dict."""
        return {
            "method": self.grasp.method,
            "plant": self.grasp.plant,
            "seed": self.grasp.seed,
            "payload_kg": self.payload,
            "inside_both": self.inside,
            "crashed": self.grasp.crashed or self.carry.crashed,
            "grasp": self.grasp.summary(),
            "carry": self.carry.summary(),
        }


def carry_seed(seed: int) -> int:
    """The carry leg's seed for the mission's ``seed``: its own stream (the grasp leg's draws
    are the scenario's run of ``seed``), a function of ``seed`` alone."""
    return int(np.random.SeedSequence([seed, 1]).generate_state(1)[0])


__all__ = ["Carry", "CarryResult", "carry_seed", "parse_carry"]
