"""What ``codegen --check`` replays for each target: the step's inputs recorded from a
closed-loop run of an experiment, and the same work timed through the Python library.

One entry of :data:`CLOSED_LOOP` per target (:data:`~casadi_am.native.targets.TARGETS`); a
target without one is checked on random inputs alone.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..allocation.allocator import ReferenceAllocator
from ..allocation.mpc_qp import MpcSettings
from ..controllers.base import Controller, Measurement, Task
from ..controllers.mpc import MpcController
from ..controllers.preset import PresetController
from ..fastfn import FastFunction
from ..native.options import GeneratedCode
from ..native.steps import QP_TOLERANCE
from ..sim.scenario import load_scenario
from ..sim.simulator import Simulator
from ..tracking.gains import TrackingGains
from ..tracking.law import anti_windup_speed, preset_law_function
from ..tracking.observer import observer_gains

Inputs = list[list[np.ndarray]]
"""Input sets of a step, each in the order of the step's inputs."""


@dataclass(frozen=True)
class TargetCheck:
    """A target's closed-loop part of ``codegen --check``.

    Attributes:
        controller: ``(gen, gains, records) -> controller``: a controller of the closed loop
            (with the scenario's tracking gains) whose steps append the generated step's
            inputs to ``records``.
        python_step_time: ``(gen, inputs) -> median [us]`` of the same work in Python.
    """

    controller: Callable[[GeneratedCode, TrackingGains, Inputs], Controller]
    python_step_time: Callable[[GeneratedCode, Inputs], float]


def _allocator(
    gen: GeneratedCode, cls: type[ReferenceAllocator] = ReferenceAllocator
) -> ReferenceAllocator:
    """The Python allocator (``cls``) of a generated step: CasADi's plugin for the same
    solver."""
    o = gen.options
    return cls(
        gen.robot,
        gen.limits,
        dt=o.dt,
        backend=f"casadi-{o.solver}",
        rotation_compensation=o.rotation_compensation,
        centric=o.centric,
    )


def mpc_settings(gen: GeneratedCode) -> MpcSettings:
    """The Python MPC's settings for a generated MPC step (its horizon and weight; the
    solver and tolerance of the C step)."""
    return MpcSettings(
        horizon=gen.options.horizon,
        tracking_weight=gen.options.tracking_weight,
        backend=f"casadi-{gen.options.solver}",
        tolerance=QP_TOLERANCE,
    )


def _recording_allocator(gen: GeneratedCode, gains: TrackingGains, records: Inputs) -> Controller:
    """The preset method, its allocator recording each step's inputs."""

    class Recorder(ReferenceAllocator):
        def step(self, R_B, omega, q, pdot_Ed, p_B=None):  # type: ignore[no-untyped-def]
            records.append(
                [
                    np.asarray(R_B),
                    np.asarray(omega),
                    np.asarray(q),
                    np.asarray(p_B),
                    np.asarray(pdot_Ed),
                    self.s_d.copy(),
                    self.sdot_prev.copy(),
                ]
            )
            return super().step(R_B, omega, q, pdot_Ed, p_B)

    return PresetController(_allocator(gen, Recorder), gains)


def _recording_controller(gen: GeneratedCode, gains: TrackingGains, records: Inputs) -> Controller:
    """The preset method recording each control step's inputs, the states before the step
    included."""

    class RecordingController(PresetController):
        def step(self, meas):  # type: ignore[no-untyped-def]
            tr, task, al = self.law.trajectory, self.task, self.allocator
            if tr is not None and task is not None:
                records.append(
                    [
                        np.array([meas.t]),
                        meas.p_E,
                        task.target,
                        task.target_velocity,
                        meas.R_B,
                        meas.omega,
                        meas.q,
                        meas.p_B,
                        self.law.z_int.copy(),
                        self.law.eso.copy(),
                        al.s_d.copy(),
                        al.sdot_prev.copy(),
                        tr.e0,
                        tr.b,
                        np.asarray(tr.c, dtype=float),
                        np.array([tr.envelope.decay]),
                    ]
                )
            return super().step(meas)

    return RecordingController(_allocator(gen), gains)


def _recording_mpc(gen: GeneratedCode, gains: TrackingGains, records: Inputs) -> Controller:
    """The Python MPC recording each step's inputs, the states before the step included."""

    class RecordingMpc(MpcController):
        def step(self, meas):  # type: ignore[no-untyped-def]
            task = self._require_task()
            records.append(
                [
                    meas.R_B,
                    meas.omega,
                    meas.p_B,
                    meas.p_E,
                    task.target,
                    self.allocator.s_d.copy(),
                    self.allocator.sdot_prev.copy(),
                ]
            )
            return super().step(meas)

    al = ReferenceAllocator(gen.robot, gen.limits, dt=gen.options.dt, centric=gen.options.centric)
    return RecordingMpc(al, mpc_settings(gen))


def _allocation_time(gen: GeneratedCode, inputs: Inputs, with_law: bool) -> float:
    """Median [us] of the allocation step (QP, solve, update) through the Python allocator,
    with the tracking law before it where ``with_law`` (the controller target)."""
    al = _allocator(gen)
    law = FastFunction(preset_law_function())
    gains = generated_gains(gen)
    v_sat = anti_windup_speed(gains, al.limits.base_velocity)
    l_o = observer_gains(gains.observer_bandwidth, gen.options.dt)
    names = gen.function.name_in()
    times = []
    for args in inputs:
        v = dict(zip(names, args, strict=True))
        t0 = time.perf_counter()
        if with_law:
            law_in = [v[n] for n in ("t", "p_E", "p_O", "pdot_O", "z_int", "e0", "b", "c")]
            pdot = law(
                *law_in, v["decay"], gains.Lambda, gains.K, gen.options.dt, v_sat, v["eso"], l_o
            )[0]
        else:
            pdot = v["pdot_Ed"]
        al.s_d, al.sdot_prev = v["s"], v["sdot_prev"]
        qp = al.build_qp(v["R_B"], v["omega"], v["q"], pdot)
        sdot, sol, fb = al.solve(qp)
        resolved = qp.resolved if qp.resolved is not None else np.zeros(6)
        al.apply(sdot, sol, fb, resolved, v["R_B"], v["omega"], v["p_B"])
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def _mpc_time(gen: GeneratedCode, inputs: Inputs) -> float:
    """The MPC's step through the Python library (:meth:`MpcController.step`: its QP data, the
    unconstrained check, the solve with CasADi's plugin for the same solver, the reference
    update), median [us]."""
    robot = gen.robot
    mpc = MpcController(
        ReferenceAllocator(robot, gen.limits, dt=gen.options.dt, centric=gen.options.centric),
        mpc_settings(gen),
    )
    al = mpc.allocator
    q = robot.arm.ik(0.5 * (al.limits.arm_lower + al.limits.arm_upper))
    times = []
    for args in inputs:
        v = dict(zip(gen.function.name_in(), args, strict=True))
        mpc.task = Task(v["p_O"], 5.0, np.full(3, 1.0), np.full(3, 0.02))
        t0 = time.perf_counter()
        al.s_d, al.sdot_prev = v["s"], v["sdot_prev"]
        mpc.step(Measurement(0.0, v["p_E"], v["p_B"], v["R_B"], v["omega"], q))
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


CLOSED_LOOP: dict[str, TargetCheck] = {
    "allocator": TargetCheck(
        _recording_allocator, lambda gen, inputs: _allocation_time(gen, inputs, False)
    ),
    "controller": TargetCheck(
        _recording_controller, lambda gen, inputs: _allocation_time(gen, inputs, True)
    ),
    "mpc": TargetCheck(_recording_mpc, _mpc_time),
}
"""Each target's closed-loop check, by target name."""


def recorded_inputs(gen: GeneratedCode, scenario: str, seed: int = 0) -> Inputs:
    """The step's inputs at every period of a closed-loop run of ``scenario`` (the preset
    method, or the MPC for the MPC step, on the same QP solver through CasADi's plugin); none
    for a target without a :data:`CLOSED_LOOP` entry."""
    entry = CLOSED_LOOP.get(gen.options.target)
    if entry is None:
        return []
    sc = load_scenario(scenario)
    records: Inputs = []
    ctrl = entry.controller(gen, generated_gains(gen), records)
    v = sc.vehicle  # the scenario's platform, servos and flight controller; the step's robot
    sim = Simulator(gen.robot, v.platform, gen.limits, v.servo, v.flight_controller)
    sim.run(ctrl, sc.task(), sc.start, sc.duration, seed=seed)
    return records


def generated_gains(gen: GeneratedCode) -> TrackingGains:
    """The tracking gains the step was generated with (its ``stamp.json``): the closed loop
    that records its inputs runs the law the step carries."""
    return TrackingGains(**gen.stamp.get("gains", {}))


def python_step_time(gen: GeneratedCode, inputs: Inputs) -> float:
    """Median time [us] of the same work through the Python library (NaN for a target without
    a :data:`CLOSED_LOOP` entry)."""
    entry = CLOSED_LOOP.get(gen.options.target)
    return float("nan") if entry is None else entry.python_step_time(gen, inputs)


__all__ = [
    "CLOSED_LOOP",
    "TargetCheck",
    "generated_gains",
    "mpc_settings",
    "python_step_time",
    "recorded_inputs",
]
