"""Controllers that feed a desired end-effector velocity to the QP allocator (preset, CLIK)."""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from ..allocation.allocator import AllocationStep, ReferenceAllocator
from ..exceptions import ConfigurationError
from .base import ControlCommand, Controller, Measurement, Task
from .compiled_form import CompiledLaw


class AllocatedController(Controller):
    """Base of the methods that end in the paper's QP allocation.

    Args:
        allocator: the reference allocator (its ``dt`` is the control period).
    """

    def __init__(self, allocator: ReferenceAllocator) -> None:
        self.allocator = allocator
        self.task: Task | None = None

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.allocator.dt

    def reset(self, task: Task, meas: Measurement) -> None:
        meas = meas.validated(self.allocator.joint_range)
        self.task = task
        self.allocator.reset(meas.p_B, self.allocator.robot.arm.fk(meas.q))
        self._reset_law(task, meas)

    @abstractmethod
    def _reset_law(self, task: Task, meas: Measurement) -> None: ...

    @abstractmethod
    def _velocity(self, meas: Measurement) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Desired end-effector velocity (3,) [m/s] and method-specific extras."""

    # The compiled form (casadi_am.controllers.compiled_form), for ``compiled_form = "law"``.

    def compiled_law(self) -> CompiledLaw:
        """This controller's law, symbolically.

        Raises:
            ConfigurationError: a method without one (it runs in Python).
        """
        raise ConfigurationError(f"the {self.name} controller has no compiled law")

    def law_state(self) -> np.ndarray:
        """The state the law carries between periods (``CompiledLaw.n_state``,)."""
        return np.zeros(0)

    def set_law_state(self, state: np.ndarray) -> None:
        """Continue from ``state`` (as :meth:`law_state` gives it)."""

    def task_parameters(self, task: Task) -> dict[str, np.ndarray]:
        """The task's parameters the law reads, by name (``TASK_PARAMETERS``)."""
        return {"p_O": task.target, "pdot_O": task.target_velocity}

    def law_fingerprint(self) -> tuple[object, ...]:
        """The law's gains (hashable), for :meth:`fingerprint`."""
        return ()

    def fingerprint(self) -> tuple[object, ...]:
        if self.compiled_form is None:
            return super().fingerprint()
        return (self.name, self.law_fingerprint(), self.allocator.fingerprint())

    def step(self, meas: Measurement) -> ControlCommand:
        meas = meas.validated(self.allocator.joint_range)
        pdot_Ed, extras = self._velocity(meas)
        prev = self.allocator.sdot_prev[:3].copy()
        s_B = self.allocator.s_d[:3].copy()
        st = self.allocator.step(meas.R_B, meas.omega, meas.q, pdot_Ed, meas.p_B)
        self._after_allocation(s_B, st)
        return command_from_step(st, prev, self.dt, pdot_Ed, extras)

    def _after_allocation(self, s_B: np.ndarray, st: AllocationStep) -> None:
        """What the law takes from the allocation of this period (nothing here): ``s_B`` (3,)
        the base reference before it [m], ``st`` the step."""


def command_from_step(
    st: AllocationStep,
    prev_base_velocity: np.ndarray,
    dt: float,
    pdot_Ed: np.ndarray,
    extras: dict[str, np.ndarray],
) -> ControlCommand:
    """The command of an allocation step: references, velocity and acceleration
    feed-forward for the base (the latter from the change of the base command over ``dt``),
    and the allocation's plan and correction (for the ``Delta`` decomposition)."""
    return ControlCommand(
        st.p_B_d,
        st.sdot[:3].copy(),
        (st.sdot[:3] - prev_base_velocity) / dt,
        st.q_d,
        pdot_Ed,
        st.fallback,
        st.clamped,
        bool(np.any(st.resolved)),
        st.solution.solve_time,
        extras,
        sdot=st.sdot.copy(),
        arm_plan=st.p_E_D_plan,
        arm_unclipped=st.p_E_D_unclipped,
        arm_reference=st.p_E_D_d,
        deadline_missed=st.solution.deadline_missed,
    )


__all__ = ["AllocatedController", "command_from_step"]
