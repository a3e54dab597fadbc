"""The record of one closed-loop run: its time series, filled period by period
(:class:`Recorder`), and the result they make (:class:`SimulationResult`, with the metrics and
the ``Delta`` decomposition). The Python loop and the compiled loop fill the same record.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..controllers.base import ControlCommand, Measurement, Task
from ..model.chain import AerialManipulator
from ..timing import TIMING_SERIES
from .delta import DELTA_SOURCES, LAW_TERMS, DeltaInputs, decompose
from .dispersion import FlightDraw
from .effort import EffortMetrics, TrueStates
from .metrics import RunMetrics, compute_metrics
from .plant_base import PlantOutputs
from .plants import DEFAULT_PLANT

AXES = ("x", "y", "z")
"""The inertial axes' names, as columns and figure titles use them."""
CSV_UNITS = {
    "p_E": "m",
    "p_B": "m",
    "e": "m",
    "rho": "m",
    "alpha": "m",
    "pdot_Ed": "m/s",
    "p_B_d": "m",
    "q": "rad",
    "q_d": "rad",
    "delta": "m/s",
    "delta_hat": "m/s",
    "z_share": "m",
}
"""The unit of each series in ``timeseries.csv``'s header (``delta_<source>`` are m/s, the
shares of ``z`` metres)."""


@dataclass
class SimulationResult:
    """Time series of one run (one row per control step) and its metrics.

    Arrays: ``t`` (n,), ``p_E``, ``p_B``, ``e``, ``rho``, ``alpha`` (NaN for methods without
    one), ``pdot_Ed``, ``p_B_d``, ``q``, ``q_d``, ``delta`` (n, 3) [SI], ``delta_hat`` (n, 3)
    [m/s] (the law's estimate of ``delta``, :mod:`casadi_am.tracking.observer`; zero without
    one); the sources of
    ``delta``, ``delta_<source>`` (n, 3) [m/s] for each of
    :data:`~casadi_am.sim.delta.DELTA_SOURCES` (for methods that allocate) and, for the
    preset method, each source's share of ``z``, ``z_share_<source>`` (n, 3) [m], with the
    law's own terms (:data:`~casadi_am.sim.delta.LAW_TERMS`): together they add up to the
    true ``z = e - alpha``; flags
    ``fallback``, ``clamped``, ``resolved`` (n,); the timings (:data:`TIMING_SERIES`, which
    depend on the machine and its load, not on the run's inputs): ``solve_time`` (n,) [s] and
    ``deadline_missed`` (n,).
    ``delta_summary``: per source over ``0..t_p``, RMS and peak of its norm and, for the
    preset method, the peak of its share of ``z``, and each law term's peak share (see
    :mod:`casadi_am.sim.delta`).
    ``effort``: what the run cost the vehicle and the terminal error's split
    (:mod:`casadi_am.sim.effort`), in the summary beside the metrics.
    """

    method: str
    seed: int
    task: Task
    series: dict[str, np.ndarray]
    metrics: RunMetrics
    sim_time_s: float
    wall_time_s: float
    warnings: list[str] = field(default_factory=list)
    delta_summary: dict[str, Any] | None = None
    plant: str = DEFAULT_PLANT
    effort: EffortMetrics | None = None
    crashed: bool = False
    """The base left its flight volume by more than
    :data:`~casadi_am.sim.simulator.CRASH_MARGIN` (hit the ground, or flew away)."""
    final_state: np.ndarray | None = None
    """The plant's state at the end of the run (its own layout), to go on from: a run
    started from it (``start`` of :meth:`~casadi_am.sim.simulator.Simulator.run`) continues
    this flight."""
    flight: FlightDraw | None = None
    """What the settings' dispersion drew for this run (the true vehicle, the hover, the
    biases; :class:`~casadi_am.sim.dispersion.FlightDraw`); ``None``: the nominal vehicle."""

    @property
    def realtime_factor(self) -> float:
        """Simulated time over wall time."""
        return self.sim_time_s / self.wall_time_s

    def preset_trajectory_metrics(self) -> dict[str, Any] | None:
        """The paper's metrics of the preset trajectory ``alpha`` itself, as if it were the
        error (mean error, convergence time, terminal error): what the design asks of the
        loop. ``None`` for methods without one."""
        s = self.series
        if not np.all(np.isfinite(s["alpha"])):
            return None
        m = compute_metrics(
            s["t"],
            s["alpha"],
            s["rho"],
            np.asarray(self.task.rho_inf, dtype=float),
            s["delta"],
            s["fallback"],
            s["clamped"],
            s["resolved"],
        )
        return {
            "mean_error_m": m.mean_error_m,
            "convergence_time_s": m.convergence_time_s,
            "terminal_error_m": m.terminal_error_m,
        }

    def summary(self) -> dict[str, Any]:
        """Metrics and run facts as a JSON-ready dict."""
        solve = self.series["solve_time"]
        return {
            "method": self.method,
            "plant": self.plant,
            "seed": self.seed,
            "crashed": self.crashed,
            **self.metrics.as_dict(),
            **(self.effort.as_dict() if self.effort is not None else {}),
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "realtime_factor": self.realtime_factor,
            "qp_solve_us_median": float(np.median(solve) * 1e6),
            "qp_solve_us_max": float(np.max(solve) * 1e6),
            "deadline_misses": int(np.sum(self.series["deadline_missed"])),
            "warnings": self.warnings,
            "delta_sources": self.delta_summary,
            "preset_trajectory": self.preset_trajectory_metrics(),
            "flight": None if self.flight is None else self.flight.record(),
        }

    def csv_columns(self) -> tuple[list[str], np.ndarray]:
        """Column names (each with its unit, ``p_E_x [m]``) and the (n, k) table written by
        ``--out``: positions, errors and references per axis, the joints per joint
        (``q_1 .. q_3``, as the figures name them), the true base's mean velocity over each
        period (``v_B``), the commanded velocities (``sdot``: the base's, then the arm's in
        the Delta frame; NaN for a method that commands none), the four rotors' thrusts
        (``thrust_1 .. thrust_4``, the motors' output behind the flight controller's
        commands), the true attitude as roll,
        pitch and yaw (ZYX Euler angles, ``scipy.spatial.transform.Rotation``), the sources
        of ``Delta`` and their shares of ``z``, and the period's flags (0 or 1)."""
        from scipy.spatial.transform import Rotation

        names, cols = ["t [s]"], [self.series["t"][:, None]]
        keys = ["p_E", "p_B", "e", "rho", "alpha", "pdot_Ed", "p_B_d", "q", "q_d", "delta"]
        keys += ["delta_hat"]
        keys += [
            f"{kind}_{src}"
            for kind in ("delta", "z_share")
            for src in (DELTA_SOURCES if kind == "delta" else (*DELTA_SOURCES, *LAW_TERMS))
            if f"{kind}_{src}" in self.series
        ]
        for key in keys:
            kind = "z_share" if key.startswith("z_share") else key
            unit = CSV_UNITS["delta" if kind.startswith("delta_") else kind]
            axes = ("1", "2", "3") if key in ("q", "q_d") else AXES
            names += [f"{key}_{ax} [{unit}]" for ax in axes]
            cols.append(self.series[key])
        if "v_B" in self.series:  # the true base's mean velocity over the period
            names += [f"v_B_{ax} [m/s]" for ax in AXES]
            cols.append(self.series["v_B"])
        if "sdot" in self.series:  # the command: base velocity, then the arm's (Delta frame)
            names += [f"sdot_{part}_{ax} [m/s]" for part in ("base", "arm") for ax in AXES]
            cols.append(self.series["sdot"])
        if "thrust" in self.series:  # the rotors' true thrusts at the start of the period
            names += [f"thrust_{i} [N]" for i in range(1, 5)]
            cols.append(self.series["thrust"])
        if "R_B" in self.series and len(self.series["R_B"]):
            zyx = Rotation.from_matrix(self.series["R_B"]).as_euler("ZYX")
            names += ["roll [rad]", "pitch [rad]", "yaw [rad]"]
            cols.append(zyx[:, ::-1])
        for key in ("fallback", "clamped", "resolved"):
            names.append(f"{key} [0/1]")
            cols.append(self.series[key][:, None].astype(float))
        return names, np.hstack(cols)

    def timing_columns(self) -> tuple[list[str], np.ndarray]:
        """Column names and the (n, k) table of the run's timings (:data:`TIMING_SERIES`),
        kept apart from :meth:`csv_columns` so that the run's data do not depend on the
        machine's load."""
        names = ["t", *TIMING_SERIES]
        cols = [self.series[k][:, None].astype(float) for k in names]
        return names, np.hstack(cols)


class Recorder:
    """The time series of a run, filled one control step at a time (see
    :class:`SimulationResult` for the arrays)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.series: dict[str, np.ndarray] = {
            k: np.full((n, 3), np.nan)
            for k in ("p_E", "p_B", "e", "alpha", "pdot_Ed", "p_B_d", "q", "q_d", "delta")
        }
        self.series["delta_hat"] = np.zeros((n, 3))
        # The law's own z and sigma (preset method), for the decomposition's law terms.
        self.law = {k: np.full((n, 3), np.nan) for k in ("z", "sigma")}
        self.flags = {k: np.zeros(n, dtype=bool) for k in ("fallback", "clamped", "resolved")}
        self.solve_time = np.zeros(n)
        self.deadline_missed = np.zeros(n, dtype=bool)
        # True states at steps 0..n and the allocation's plan, for the Delta decomposition.
        self.truth = {k: np.zeros((n + 1, 3)) for k in ("p_B", "r")}
        self.thrust = np.full((n + 1, 4), np.nan)
        self.truth_R = np.zeros((n + 1, 3, 3))
        self.alloc = {
            k: np.full((n, d), np.nan)
            for k, d in (("sdot", 6), ("plan", 3), ("unclipped", 3), ("reference", 3))
        }

    def state(self, k: int, out: PlantOutputs) -> None:
        """The true state at step ``k`` (0..n)."""
        self.truth["p_B"][k], self.truth_R[k] = out.p_B, out.R_B
        self.truth["r"][k] = out.R_B.T @ (out.p_E - out.p_B)
        self.thrust[k] = out.thrust

    def step(
        self,
        k: int,
        dt: float,
        meas: Measurement,
        before: PlantOutputs,
        after: PlantOutputs,
        cmd: ControlCommand,
        target: np.ndarray,
    ) -> None:
        """Control step ``k``: the measurement, the command, and the plant before and after."""
        sr = self.series
        sr["p_E"][k] = before.p_E
        sr["p_B"][k] = meas.p_B
        sr["e"][k] = before.p_E - target  # the target where it is at step k
        sr["alpha"][k] = cmd.extras.get("alpha", np.full(3, np.nan))
        sr["delta_hat"][k] = cmd.extras.get("delta_hat", np.zeros(3))
        self.law["z"][k] = cmd.extras.get("z", np.nan)
        self.law["sigma"][k] = cmd.extras.get("sigma", np.nan)
        sr["pdot_Ed"][k] = cmd.pdot_Ed
        sr["p_B_d"][k] = cmd.p_B_d
        sr["q"][k] = before.q
        sr["q_d"][k] = cmd.q_d
        sr["delta"][k] = (after.p_E - before.p_E) / dt - cmd.pdot_Ed
        for key, val in (
            ("sdot", cmd.sdot),
            ("plan", cmd.arm_plan),
            ("unclipped", cmd.arm_unclipped),
            ("reference", cmd.arm_reference),
        ):
            if val is not None:
                self.alloc[key][k] = val
        self.flags["fallback"][k] = cmd.fallback
        self.flags["clamped"][k] = cmd.clamped
        self.flags["resolved"][k] = cmd.resolved
        self.solve_time[k] = cmd.solve_time
        self.deadline_missed[k] = cmd.deadline_missed
        self.state(k + 1, after)

    def true_states(self) -> TrueStates:
        """The true base position, attitude and effector position at steps ``0..n``."""
        p_B, R = self.truth["p_B"], self.truth_R
        return TrueStates(p_B, R, p_B + np.einsum("kij,kj->ki", R, self.truth["r"]))

    def delta_sources(self, robot: AerialManipulator, dt: float) -> dict[str, np.ndarray] | None:
        """The decomposition of ``delta`` (``None`` when some step did not allocate, or did
        not report its plan)."""
        needed = ("sdot", "plan", "unclipped")
        if not self.n or not all(np.all(np.isfinite(self.alloc[k])) for k in needed):
            return None
        alloc = self.alloc
        return decompose(
            DeltaInputs(
                dt,
                self.truth["p_B"],
                self.truth_R,
                self.truth["r"],
                (self.truth["r"] - robot.p_C_B) @ robot.R_D_B,
                robot.R_D_B,
                self.series["pdot_Ed"],
                alloc["sdot"],
                alloc["plan"],
                alloc["unclipped"],
                alloc["reference"],
                alloc["plan"][0] - dt * alloc["sdot"][0, 3:],
            )
        )


__all__ = ["Recorder", "SimulationResult"]
