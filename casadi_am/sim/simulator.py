"""The closed-loop simulator: a kinematic controller at 100 Hz over the plant at 500 Hz.

Each control period: read the true state, add sensor noise to what the controller measures,
run the controller, turn its joint reference into servo crank commands through the four-bar
linkage, and advance the plant (flight controller inside) by one period: by default the
project's CasADi ODE with fixed-step RK4 (the Function ``plant_step``, built once), or MuJoCo
(``plant="mujoco"``). One seed fixes every random draw, so two runs with the same seed are
identical.
"""

from __future__ import annotations

import copy
import time
import warnings
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..allocation.limits import Limits
from ..controllers.base import ControlCommand, Controller, Measurement, Task
from ..exceptions import ConfigurationError, SimulationDivergedError, UnreachableError
from ..model.chain import AerialManipulator
from ..model.platform import PlatformParameters
from ..timing import TIMING_SERIES
from ..tracking.gains import TrackingGains
from .delta import DELTA_SOURCES, DeltaInputs, decompose, summarize, z_shares
from .flight_controller import FlightControllerGains
from .metrics import RunMetrics, compute_metrics
from .plant import ServoParameters
from .plant_base import Plant, PlantInput, PlantOutputs
from .plants import DEFAULT_PLANT, make_plant
from .sensors import SensorNoise, Wind


@dataclass(frozen=True)
class SimulationSettings:
    """How the plant is simulated.

    Attributes:
        dt: control period [s] (100 Hz).
        plant_rate: integration rate of the CasADi plant [Hz] (500 to 1000); MuJoCo keeps its
            own step (:class:`~casadi_am.sim.mujoco_model.MujocoSettings`).
        noise: sensor noise.
        wind: wind model.
        yaw: yaw set-point [rad].
        payload: an unmodelled mass at the effector [kg]: the plant carries it, the flight
            controller and the kinematic controllers keep the nominal model (0: none).
        latency: control periods between a measurement and the controller's use of it
            (the controller knows the current time; the data is ``latency`` periods old;
            0: none).
    """

    dt: float = 0.01
    plant_rate: float = 500.0
    noise: SensorNoise = field(default_factory=SensorNoise)
    wind: Wind = field(default_factory=Wind)
    yaw: float = 0.0
    payload: float = 0.0
    latency: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.payload) and self.payload >= 0.0):
            raise ConfigurationError(f"payload = {self.payload!r} kg: expected a mass >= 0")
        if int(self.latency) != self.latency or self.latency < 0:
            raise ConfigurationError(
                f"latency = {self.latency!r}: expected a whole number of control periods >= 0"
            )

    @property
    def substeps(self) -> int:
        """Integration steps per control period."""
        return max(1, round(self.plant_rate * self.dt))


@dataclass
class SimulationResult:
    """Time series of one run (one row per control step) and its metrics.

    Arrays: ``t`` (n,), ``p_E``, ``p_B``, ``e``, ``rho``, ``alpha`` (NaN for methods without
    one), ``pdot_Ed``, ``p_B_d``, ``q``, ``q_d``, ``delta`` (n, 3) [SI]; the sources of
    ``delta``, ``delta_<source>`` (n, 3) [m/s] for each of
    :data:`~casadi_am.sim.delta.DELTA_SOURCES` (for methods that allocate) and, for the
    preset method, each source's share of ``z``, ``z_share_<source>`` (n, 3) [m]; flags
    ``fallback``, ``clamped``, ``resolved`` (n,); the timings (:data:`TIMING_SERIES`, which
    depend on the machine and its load, not on the run's inputs): ``solve_time`` (n,) [s] and
    ``deadline_missed`` (n,).
    ``delta_summary``: per source over ``0..t_p``, RMS and peak of its norm and, for the
    preset method, the peak of its share of ``z`` (see :mod:`casadi_am.sim.delta`).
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
            **self.metrics.as_dict(),
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "realtime_factor": self.realtime_factor,
            "qp_solve_us_median": float(np.median(solve) * 1e6),
            "qp_solve_us_max": float(np.max(solve) * 1e6),
            "deadline_misses": int(np.sum(self.series["deadline_missed"])),
            "warnings": self.warnings,
            "delta_sources": self.delta_summary,
            "preset_trajectory": self.preset_trajectory_metrics(),
        }

    def csv_columns(self) -> tuple[list[str], np.ndarray]:
        """Column names and the (n, k) table written by ``--out``."""
        names, cols = ["t"], [self.series["t"][:, None]]
        keys = ["p_E", "p_B", "e", "rho", "alpha", "pdot_Ed", "p_B_d", "q", "q_d", "delta"]
        keys += [
            f"{kind}_{src}"
            for kind in ("delta", "z_share")
            for src in DELTA_SOURCES
            if f"{kind}_{src}" in self.series
        ]
        for key in keys:
            names += [f"{key}_{ax}" for ax in ("x", "y", "z")]
            cols.append(self.series[key])
        for key in ("fallback", "clamped", "resolved"):
            names.append(key)
            cols.append(self.series[key][:, None].astype(float))
        return names, np.hstack(cols)

    def timing_columns(self) -> tuple[list[str], np.ndarray]:
        """Column names and the (n, k) table of the run's timings (:data:`TIMING_SERIES`),
        kept apart from :meth:`csv_columns` so that the run's data do not depend on the
        machine's load."""
        names = ["t", *TIMING_SERIES]
        cols = [self.series[k][:, None].astype(float) for k in names]
        return names, np.hstack(cols)


class _Recorder:
    """The time series of a run, filled one control step at a time (see
    :class:`SimulationResult` for the arrays)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.series: dict[str, np.ndarray] = {
            k: np.full((n, 3), np.nan)
            for k in ("p_E", "p_B", "e", "alpha", "pdot_Ed", "p_B_d", "q", "q_d", "delta")
        }
        self.flags = {k: np.zeros(n, dtype=bool) for k in ("fallback", "clamped", "resolved")}
        self.solve_time = np.zeros(n)
        self.deadline_missed = np.zeros(n, dtype=bool)
        # True states at steps 0..n and the allocation's plan, for the Delta decomposition.
        self.truth = {k: np.zeros((n + 1, 3)) for k in ("p_B", "r")}
        self.truth_R = np.zeros((n + 1, 3, 3))
        self.alloc = {
            k: np.full((n, d), np.nan)
            for k, d in (("sdot", 6), ("plan", 3), ("unclipped", 3), ("reference", 3))
        }

    def state(self, k: int, out: PlantOutputs) -> None:
        """The true state at step ``k`` (0..n)."""
        self.truth["p_B"][k], self.truth_R[k] = out.p_B, out.R_B
        self.truth["r"][k] = out.R_B.T @ (out.p_E - out.p_B)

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
        sr["e"][k] = before.p_E - target
        sr["alpha"][k] = cmd.extras.get("alpha", np.full(3, np.nan))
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

    def delta_sources(self, robot: AerialManipulator, dt: float) -> dict[str, np.ndarray] | None:
        """The decomposition of ``delta`` (``None`` when some step did not allocate)."""
        if not self.n or not np.all(np.isfinite(self.alloc["sdot"])):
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


class Simulator:
    """Builds the plant once and runs controllers on it.

    Args:
        robot: the aerial manipulator (its arm's linkage, if any, is simulated).
        platform: mass properties and actuator limits.
        limits: the physical limits, used to check that a task is reachable.
        servo: servo dynamics.
        gains: flight-controller gains.
        settings: rates, noise, wind.
        plant: the plant to run on: a registered name (:data:`~casadi_am.sim.plants.PLANTS`,
            ``casadi`` or ``mujoco``), built from the arguments above, or any
            :class:`~casadi_am.sim.plant_base.Plant` with the same control period. The
            CasADi plant when ``None``.

        compiled: build a named CasADi plant as generated C (:mod:`casadi_am.compiled`);
            :meth:`run_compiled` runs the preset method's whole period in C.

    Raises:
        UnknownPlantError, PlantNotInstalledError: a bad plant name.
        ConfigurationError: ``compiled`` with the MuJoCo plant, or without a C compiler.
    """

    def __init__(
        self,
        robot: AerialManipulator | None = None,
        platform: PlatformParameters | None = None,
        limits: Limits | None = None,
        servo: ServoParameters | None = None,
        gains: FlightControllerGains | None = None,
        settings: SimulationSettings | None = None,
        plant: Plant | str | None = None,
        compiled: bool = False,
    ) -> None:
        self.robot = robot or AerialManipulator()
        self.platform = platform or PlatformParameters()
        self.limits = limits or Limits()
        self.servo = servo or ServoParameters()
        self.gains = gains or FlightControllerGains()
        self.settings = settings or SimulationSettings()
        if plant is None or isinstance(plant, str):
            plant = make_plant(
                plant or DEFAULT_PLANT,
                self.robot,
                self.platform,
                self.servo,
                self.gains,
                self.settings.dt,
                self.settings.substeps,
                compiled=compiled,
            )
        self.plant: Plant = plant
        self._loops: dict[tuple[Any, ...], Any] = {}
        if abs(self.plant.dt - self.settings.dt) > 1e-12:
            raise ConfigurationError(
                f"the plant advances by {self.plant.dt} s per call, the simulation's control "
                f"period is {self.settings.dt} s: they must be equal"
            )

    def with_settings(self, settings: SimulationSettings) -> Simulator:
        """This simulator with other settings (noise, wind, payload, latency, yaw), sharing
        its plant and its compiled loops: cheap, for studies that vary the disturbances.

        Raises:
            ConfigurationError: ``settings`` changes the control period or the plant's rate
                (the plant is built for them).
        """
        if (settings.dt, settings.substeps) != (self.settings.dt, self.settings.substeps):
            raise ConfigurationError(
                f"settings with dt = {settings.dt} s and {settings.substeps} substeps: the "
                f"plant is built for dt = {self.settings.dt} s and {self.settings.substeps}"
            )
        other = copy.copy(self)
        other.settings = settings
        return other

    # ------------------------------------------------------------------ checks
    def reachable_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of end-effector positions reachable level [m]: flight volume plus
        the arm box, through the mount."""
        lo = self.robot.R_D_B @ self.limits.arm_lower
        hi = self.robot.R_D_B @ self.limits.arm_upper
        arm_lo, arm_hi = np.minimum(lo, hi), np.maximum(lo, hi)
        return (
            self.limits.base_lower + self.robot.p_C_B + arm_lo,
            self.limits.base_upper + self.robot.p_C_B + arm_hi,
        )

    def check_reachable(self, point: np.ndarray, what: str) -> None:
        """Raise :class:`UnreachableError` if ``point`` is outside :meth:`reachable_box`."""
        lo, hi = self.reachable_box()
        if np.any(point < lo) or np.any(point > hi):
            raise UnreachableError(
                point,
                None,
                f"the {what} is outside the volume the end-effector can reach within the "
                f"limits, [{np.array2string(lo, precision=3)}, "
                f"{np.array2string(hi, precision=3)}] m",
            )

    def initial_state(self, start: np.ndarray) -> np.ndarray:
        """Hover with the arm at the centre of its box and the end-effector at ``start``."""
        arm = 0.5 * (self.limits.arm_lower + self.limits.arm_upper)
        p_B = start - (self.robot.R_D_B @ arm + self.robot.p_C_B)
        theta = self.robot.arm.servos_from_joints(self.robot.arm.ik(arm))
        return self.plant.initial_state(p_B, theta, self.settings.payload)

    # ------------------------------------------------------------------ the stages of a step
    def draw_noise(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """All the sensor noise of a run in one draw, (n, 7, 3), in a fixed order:
        (controller) end-effector, base, gyroscope, joints; (flight controller) position,
        velocity, gyroscope."""
        noise = self.settings.noise
        scale = np.array(
            [
                noise.position,
                noise.position,
                noise.gyro,
                noise.joint,
                noise.position,
                noise.velocity,
                noise.gyro,
            ]
        )
        return rng.standard_normal((n, 7, 3)) * scale[None, :, None]

    @staticmethod
    def measure(t: float, out: PlantOutputs, d: np.ndarray) -> Measurement:
        """What the controller measures at ``t`` [s]: the true outputs plus the noise ``d``
        (a row of :meth:`draw_noise`; the gyroscope's noise is in the body frame)."""
        return Measurement(
            t, out.p_E + d[0], out.p_B + d[1], out.R_B, out.omega + out.R_B @ d[2], out.q + d[3]
        )

    def plant_input(self, cmd: ControlCommand, wind: np.ndarray, d: np.ndarray) -> PlantInput:
        """The plant's input for one period: the command, servo cranks from the joint
        reference through the linkage, the wind, and the flight controller's noise."""
        return PlantInput(
            cmd.p_B_d,
            cmd.v_B_ff,
            cmd.a_B_ff,
            self.settings.yaw,
            self.robot.arm.servos_from_joints(cmd.q_d),
            wind,
            d[4],
            d[5],
            d[6],
            self.settings.payload,
        )

    # ------------------------------------------------------------------ run
    def prepare(
        self, task: Task, start: np.ndarray, duration: float, seed: int
    ) -> tuple[np.ndarray, np.random.Generator, int, np.ndarray, np.ndarray]:
        """What a run starts from, checked: ``(target, rng, n, x0, noise)``, the noise of all
        ``n`` periods drawn first from the seeded ``rng`` (the gusts come after, one per
        period), so that every loop over the same seed sees the same draws.

        Raises:
            UnreachableError: the start or the target is outside the reachable volume.
        """
        start = np.asarray(start, dtype=float)
        target = np.asarray(task.target, dtype=float)
        self.check_reachable(start, "start")
        self.check_reachable(target, "target")
        rng = np.random.default_rng(seed)
        n = round(duration / self.settings.dt)
        x0 = self.initial_state(start)
        return target, rng, n, x0, self.draw_noise(rng, n)

    @staticmethod
    def reset(controller: Controller, task: Task, meas: Measurement) -> list[str]:
        """``controller.reset(task, meas)``, returning the warnings it gave (a run reports
        them instead of printing them)."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            controller.reset(task, meas)
        return [str(w.message) for w in caught]

    def run(
        self,
        controller: Controller,
        task: Task,
        start: np.ndarray,
        duration: float,
        seed: int = 0,
        progress: Callable[[float], None] | None = None,
        on_step: Callable[[Measurement, ControlCommand], None] | None = None,
    ) -> SimulationResult:
        """Simulate ``controller`` on ``task`` from the end-effector position ``start``.

        Args:
            on_step: called after the controller at every control period with the
                measurement it saw and the command it gave (to record or inspect a run).

        Raises:
            UnreachableError: the start or the target is outside the reachable volume
                (before the run starts).
            SimulationDivergedError: the plant state became non-finite.
        """
        s = self.settings
        target, rng, n, x, draws = self.prepare(task, start, duration, seed)
        rec = _Recorder(n)
        gust = np.zeros(3)
        warnings_seen: list[str] = []
        t_wall = time.perf_counter()
        out = self.plant.outputs(x)
        rec.state(0, out)
        delayed: deque[Measurement] = deque()
        for k in range(n):
            t = k * s.dt
            d = draws[k]
            meas = self.measure(t, out, d)
            if s.latency:  # the controller gets the measurement of ``latency`` periods ago
                delayed.append(meas)
                if len(delayed) > s.latency + 1:
                    delayed.popleft()
                meas = replace(delayed[0], t=t)
            if k == 0:
                warnings_seen = self.reset(controller, task, meas)
            cmd = controller.step(meas)
            if on_step is not None:
                on_step(meas, cmd)
            gust = s.wind.step(gust, s.dt, rng)
            x = self.plant.step(x, self.plant_input(cmd, np.asarray(s.wind.mean) + gust, d))
            if not np.all(np.isfinite(x)):
                raise SimulationDivergedError(f"the plant state became non-finite at t = {t:.3f} s")
            before, out = out, self.plant.outputs(x)
            rec.step(k, s.dt, meas, before, out, cmd, target)
            if progress is not None and k % 50 == 0:
                progress(t)
        wall = time.perf_counter() - t_wall
        return self._result(controller, task, rec, seed, wall, warnings_seen)

    def run_compiled(
        self,
        controller: Controller,
        task: Task,
        start: np.ndarray,
        duration: float,
        seed: int = 0,
        progress: Callable[[float], None] | None = None,
    ) -> SimulationResult:
        """As :meth:`run`, with the control periods in generated C
        (:mod:`casadi_am.sim.compiled_loop`): for the preset method and CLIK each period (or
        chunk of periods) is one call, about 17 times faster; for the MPC the period is
        compiled around its QP solve, which stays in Python. The same seed gives the same run
        to rounding (the tests bound the difference). The compiled loop of a controller
        configuration is built once per simulator.

        Raises:
            ConfigurationError: another method, not the CasADi plant, or no compiler.
            UnreachableError, SimulationDivergedError: as :meth:`run`.
        """
        from ..controllers.allocated import AllocatedController
        from ..controllers.mpc import MpcController
        from ..controllers.mpc_generated import GeneratedMpcController
        from .compiled_loop import CompiledLoop, supports_compiled_loop

        if not (
            supports_compiled_loop(controller)
            and isinstance(controller, AllocatedController | MpcController | GeneratedMpcController)
        ):
            raise ConfigurationError(
                f"the compiled loop runs the preset method and CLIK on DAQP, and the MPC; not "
                f"{controller.name!r} with this backend (which runs in Python, on the "
                "compiled plant)"
            )
        al = controller.allocator
        key = (
            id(al.robot),
            repr(al.limits),
            repr(al.weights),
            repr(al.centric),
            al.rotation_compensation,
            al.dt,
            controller.name,
            repr(getattr(controller, "gains", None)),
            repr([getattr(controller, k, None) for k in ("Kp", "Kd", "rate_filter", "settings")]),
            self.settings.latency,
            self.settings.yaw,
        )
        loop = self._loops.get(key)
        if loop is None:
            loop = self._loops[key] = CompiledLoop(self, controller)
        return loop.run(self, controller, task, start, duration, seed, progress)

    def _result(
        self,
        controller: Controller,
        task: Task,
        rec: _Recorder,
        seed: int,
        wall: float,
        warnings_seen: list[str],
    ) -> SimulationResult:
        """The series, the envelope, the metrics and the Delta decomposition of a run."""
        s, n = self.settings, rec.n
        envelope = task.envelope()
        t_grid = np.arange(n) * s.dt
        series = dict(rec.series)
        series["rho"] = envelope.rho(t_grid)
        series["R_B"] = rec.truth_R[:-1].copy()  # true attitude, (n, 3, 3), for animations
        summary = None
        sources = rec.delta_sources(self.robot, s.dt)
        if sources is not None:
            gains = getattr(controller, "gains", None)
            shares = None
            if isinstance(gains, TrackingGains):
                shares = z_shares(sources, gains.Lambda, gains.K, s.dt)
            summary = summarize(t_grid, sources, shares, task.t_p)
            series.update({f"delta_{name}": v for name, v in sources.items()})
            series.update({f"z_share_{name}": v for name, v in (shares or {}).items()})
        flags = rec.flags
        series = {"t": t_grid, **series, **flags}
        series.update(solve_time=rec.solve_time, deadline_missed=rec.deadline_missed)
        metrics = compute_metrics(
            series["t"],
            series["e"],
            series["rho"],
            np.asarray(task.rho_inf, dtype=float),
            series["delta"],
            flags["fallback"],
            flags["clamped"],
            flags["resolved"],
        )
        return SimulationResult(
            controller.name,
            seed,
            task,
            series,
            metrics,
            n * s.dt,
            wall,
            warnings_seen,
            summary,
            self.plant.name,
        )


__all__ = ["SimulationDivergedError", "SimulationResult", "SimulationSettings", "Simulator"]
