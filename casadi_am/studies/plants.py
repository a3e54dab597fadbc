"""The plants measured against each other: an open-loop arm step (how hard the arm pushes
the base on each plant, and how well MuJoCo's loops stay closed) and the speed of closed-loop
runs on each plant (``casadi-am bench-plant``)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..model.chain import default_robot
from ..sim.mujoco_model import MujocoSettings
from ..sim.mujoco_plant import MujocoPlant
from ..sim.plant_base import Plant, PlantInput, PlantOutputs
from ..sim.plants import require_plant
from ..sim.runner import run_scenario
from ..sim.scenario import load_scenario
from ..sim.simulator import Simulator


def arm_step(
    plant: str,
    angle: float = 0.75,
    leg: int = 0,
    duration: float = 1.5,
    mujoco: MujocoSettings | None = None,
) -> dict[str, Any]:
    """Hover, then step one servo by ``angle`` [rad] with the base's set-point held, and
    measure how far the base is pushed.

    The step starts from the simulator's initial pose (the arm at the centre of its box).
    ``mujoco`` sets MuJoCo's step and solver (its defaults when ``None``).

    Returns:
        ``peak_base_deviation_m`` (norm) and ``peak_base_deviation`` (3,) [m], the largest
        base displacement during ``duration`` [s]; ``max_closure_error_m``, the largest gap
        in the arm's loops (``None`` for a plant without loops); ``joint_error_rad``, the
        Delta joint's distance from its commanded value at the end; ``step_us``, the median
        wall time of the plant's step per control period [us]; ``timestep_s``, MuJoCo's
        step (``None`` for the CasADi plant).
    """
    sim = Simulator(default_robot(), plant=require_plant(plant))
    if plant == "mujoco" and mujoco is not None:
        sim.plant = MujocoPlant(
            sim.robot, sim.platform, sim.servo, sim.gains, sim.settings.dt, mujoco
        )
    robot, dt = sim.robot, sim.settings.dt
    x = sim.initial_state(np.zeros(3))
    out0 = sim.plant.outputs(x)
    q_cmd = out0.q.copy()
    q_cmd[leg] += angle
    z = np.zeros(3)
    u = PlantInput(out0.p_B, z, z, 0.0, robot.arm.servos_from_joints(q_cmd), z, z, z, z)
    closure = getattr(sim.plant, "closure_error", None)
    dev, gaps, times = [], [], []
    for _ in range(round(duration / dt)):
        t0 = time.perf_counter()
        x = sim.plant.step(x, u)
        times.append(time.perf_counter() - t0)
        out = sim.plant.outputs(x)
        dev.append(out.p_B - out0.p_B)
        if closure is not None:
            gaps.append(closure(x))
    dev_arr = np.array(dev)
    i = int(np.argmax(np.linalg.norm(dev_arr, axis=1)))
    return {
        "plant": plant,
        "angle_rad": angle,
        "leg": leg,
        "peak_base_deviation_m": float(np.linalg.norm(dev_arr[i])),
        "peak_base_deviation": dev_arr[i].tolist(),
        "max_closure_error_m": float(max(gaps)) if gaps else None,
        "joint_error_rad": float(np.max(np.abs(out.q - q_cmd))),
        "step_us": float(np.median(times) * 1e6),
        "timestep_s": sim.plant.settings.timestep if isinstance(sim.plant, MujocoPlant) else None,
    }


def bench_plants(
    plants: Sequence[str],
    scenarios: Sequence[str] = ("static-point", "aerial-grasping", "peg-in-hole"),
    method: str = "preset",
    repeats: int = 3,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Real-time factors of closed-loop runs on each plant, measured side by side:
    for each scenario and repeat, one run on every plant in turn (seed = repeat), so that a
    noisy machine slows every plant alike; also the plant's own step time.

    Returns one row per scenario and plant: the median real-time factor of the whole loop,
    the median wall time of the plant's step per control period [us], and the run's
    metrics (seed 0).
    """
    plants = [require_plant(p) for p in plants]
    sims = {p: Simulator(default_robot(), plant=p) for p in plants}
    timed = {p: _TimedPlant(sim.plant) for p, sim in sims.items()}
    for p, sim in sims.items():
        sim.plant = timed[p]
    total, done = len(scenarios) * repeats * len(plants), 0
    rows = []
    for name in scenarios:
        sc = load_scenario(name)
        rtf: dict[str, list[float]] = {p: [] for p in plants}
        step_us: dict[str, list[float]] = {p: [] for p in plants}
        first: dict[str, dict[str, Any]] = {}
        for rep in range(repeats):
            for p in plants:
                res = run_scenario(sc, method, rep, simulator=sims[p])
                rtf[p].append(res.realtime_factor)
                step_us[p].append(timed[p].median_us())
                first.setdefault(p, res.summary())
                done += 1
                if progress:
                    progress(done, total)
        for p in plants:
            s = first[p]
            rows.append(
                {
                    "scenario": name,
                    "plant": p,
                    "method": method,
                    "repeats": repeats,
                    "realtime_factor_median": float(np.median(rtf[p])),
                    "plant_step_us_median": float(np.median(step_us[p])),
                    "mean_error_m": s["mean_error_m"],
                    "terminal_error_m": s["terminal_error_m"],
                    "envelope_violation_steps": s["envelope_violation_steps"],
                }
            )
    return rows


class _TimedPlant(Plant):
    """A plant that times its own steps (wraps another)."""

    def __init__(self, inner: Plant) -> None:
        self.inner, self.dt, self.name = inner, inner.dt, inner.name
        self.times: list[float] = []

    def initial_state(
        self,
        p_B: np.ndarray,
        theta: np.ndarray,
        payload: float = 0.0,
        params: np.ndarray | None = None,
        v_B: np.ndarray | None = None,
        R_B: np.ndarray | None = None,
    ) -> np.ndarray:
        return self.inner.initial_state(p_B, theta, payload, params, v_B, R_B)

    def step(self, x: np.ndarray, u: PlantInput) -> np.ndarray:
        t0 = time.perf_counter()
        xn = self.inner.step(x, u)
        self.times.append(time.perf_counter() - t0)
        return xn

    def outputs(self, x: np.ndarray) -> PlantOutputs:
        return self.inner.outputs(x)

    def median_us(self) -> float:
        """Median step time [us] since the last call, then forget them."""
        med = float(np.median(self.times) * 1e6) if self.times else float("nan")
        self.times.clear()
        return med


__all__ = ["arm_step", "bench_plants"]
