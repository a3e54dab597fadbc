"""The paper's method: preset-performance tracking law feeding the QP allocation."""

from __future__ import annotations

import warnings
from typing import Any

import casadi as ca
import numpy as np

from ..allocation.allocator import AllocationStep, ReferenceAllocator
from ..exceptions import LemmaWarning, NotResetError
from ..tracking.design import task_trajectory
from ..tracking.gains import TrackingGains
from ..tracking.law import PresetTrackingLaw, anchor_unwind_function, preset_law_function
from ..tracking.observer import N_OBSERVER
from ..tracking.preset import PresetTrajectory
from .allocated import AllocatedController
from .base import Measurement, Task
from .compiled_form import CompiledLaw


class PresetController(AllocatedController):
    """Preset-performance kinematic tracking (paper Sections III and IV).

    Args:
        allocator: the reference allocator.
        gains: ``Lambda``, ``K``, ``delta_E`` (paper: 0.2, 1.2, 0.01).

    At :meth:`reset` the envelope is designed from the task's ``rho0``, ``rho_inf`` and
    ``t_p``, and the preset trajectory from the measured initial error (``edot0 = 0``: the
    task starts from hover). ``eps`` of Lemma 1 is Theorem 1's ``delta_z`` where it fits.
    A task ``c`` that breaks Lemma 1 warns (:class:`LemmaWarning`) and is used as given.
    """

    name = "preset"
    compiled_form = "law"

    def __init__(self, allocator: ReferenceAllocator, gains: TrackingGains | None = None) -> None:
        super().__init__(allocator)
        self.gains = gains or TrackingGains()
        self.law = PresetTrackingLaw(
            self.gains, dt=allocator.dt, speed_limit=allocator.limits.base_velocity
        )
        self.trajectory: PresetTrajectory | None = None
        self.lemma_warnings: list[LemmaWarning] = []

    def _reset_law(self, task: Task, meas: Measurement) -> None:
        self.trajectory, self.lemma_warnings = task_trajectory(
            task.envelope(), meas.p_E - task.target, self.gains, task.c
        )
        for w in self.lemma_warnings:
            warnings.warn(w, stacklevel=3)
        self.law.reset(self.trajectory)

    def _velocity(self, meas: Measurement) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        task = self._require_task()
        st = self.law.step(meas.t, meas.p_E, task.target_at(meas.t), task.target_velocity)
        extras = {"alpha": st.alpha, "z": st.z, "sigma": st.sigma, "delta_hat": st.delta_hat}
        return st.pdot_Ed, extras

    def compiled_law(self) -> CompiledLaw:
        """``preset_law`` (the Function :class:`PresetTrackingLaw` evaluates), state
        ``[z_int (3); the observer's (6)]``."""
        gains, dt, v_sat, l_o = self.gains, self.dt, self.law.v_sat, self.law.observer

        def expr(t: Any, p_E: Any, par: dict[str, Any], state: Any) -> tuple[Any, ...]:
            pdot_Ed, z_next, z, sigma, alpha, eso_next, delta_hat = preset_law_function()(
                t, p_E, par["p_O"], par["pdot_O"], state[:3], par["e0"], par["b"], par["c"],
                par["decay"], gains.Lambda, gains.K, dt, v_sat, state[3:], l_o,
            )  # fmt: skip
            return pdot_Ed, ca.vertcat(z_next, eso_next), alpha, delta_hat, ca.vertcat(z, sigma)

        share = gains.anchor_share

        def after_update(state: Any, s_B: Any, sdot_B: Any, p_B_d: Any) -> Any:
            z_int = anchor_unwind_function()(
                state[:3], gains.K, ca.DM(share), s_B, sdot_B, p_B_d, dt
            )
            return ca.vertcat(z_int, state[3:])

        return CompiledLaw(3 + N_OBSERVER, expr, after_update if share.any() else None)

    def _after_allocation(self, s_B: np.ndarray, st: AllocationStep) -> None:
        self.law.unwind_anchor(s_B, st.sdot[:3], st.p_B_d)

    def law_state(self) -> np.ndarray:
        return np.concatenate([self.law.z_int, self.law.eso])

    def set_law_state(self, state: np.ndarray) -> None:
        state = np.asarray(state, dtype=float)
        self.law.z_int, self.law.eso = state[:3].copy(), state[3:].copy()

    def task_parameters(self, task: Task) -> dict[str, np.ndarray]:
        """The target and the preset trajectory designed at :meth:`reset`.

        Raises:
            NotResetError: before :meth:`reset`.
        """
        tr = self.trajectory
        if tr is None:
            raise NotResetError("the preset controller has no trajectory: call reset first")
        return {
            **super().task_parameters(task),
            "e0": tr.e0,
            "b": tr.b,
            "c": np.asarray(tr.c, dtype=float),
            "decay": np.array([tr.envelope.decay]),
        }

    def law_fingerprint(self) -> tuple[object, ...]:
        return (repr(self.gains),)  # v_sat follows from them and the allocator's limits


__all__ = ["PresetController"]
