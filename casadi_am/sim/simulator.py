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
from dataclasses import replace
from typing import Any

import numpy as np

from ..allocation.limits import Limits
from ..controllers.base import ControlCommand, Controller, Measurement, Task
from ..exceptions import ConfigurationError, SimulationDivergedError, UnreachableError
from ..model.chain import AerialManipulator, default_robot
from ..model.platform import PlatformParameters
from ..tracking.law import PresetTrackingLaw
from .compiled_loop import CompiledLoop, supports_compiled_loop
from .delta import LawInputs, law_terms, summarize, z_shares
from .dispersion import FlightDraw, vehicle_parameters
from .effort import effort_metrics
from .flight_controller import FlightControllerGains
from .metrics import compute_metrics
from .plant import ServoParameters
from .plant_base import Plant, PlantInput, PlantOutputs
from .plants import DEFAULT_PLANT, make_plant
from .recording import Recorder, SimulationResult
from .settings import MAX_DURATION, SimulationSettings

CRASH_MARGIN = 0.3
"""How far [m] the base may leave its flight volume (``Limits.base_lower``/``base_upper``)
before the run counts as crashed: on z the volume's floor is 0.3 m above the ground, so past
it the vehicle is on the ground; sideways and up, it has flown away."""


class Simulator:
    """Builds the plant once and runs controllers on it.

    Args:
        robot: the aerial manipulator (its arm's linkage, if any, is simulated);
            :func:`~casadi_am.model.chain.default_robot` when ``None``.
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
        ConfigurationError: ``compiled`` with the MuJoCo plant, or without a C compiler; a
            payload in ``settings`` the vehicle cannot hover with.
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
        self.robot = robot or default_robot()
        self.platform = platform or PlatformParameters()
        self.limits = limits or Limits()
        self.servo = servo or ServoParameters()
        self.gains = gains or FlightControllerGains()
        self.settings = settings or SimulationSettings()
        self.platform.check_lift(self.settings.payload)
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
                (the plant is built for them), or carries a payload the vehicle cannot
                hover with (:meth:`~casadi_am.model.platform.PlatformParameters.check_lift`).
        """
        if (settings.dt, settings.substeps) != (self.settings.dt, self.settings.substeps):
            raise ConfigurationError(
                f"settings with dt = {settings.dt} s and {settings.substeps} substeps: the "
                f"plant is built for dt = {self.settings.dt} s and {self.settings.substeps}"
            )
        self.platform.check_lift(settings.payload)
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
                f"{np.array2string(hi, precision=3)}] m (z down: z = {hi[2]:.3g} m is the "
                "lowest point it reaches)",
                volume=True,
            )

    def initial_state(self, start: np.ndarray, flight: FlightDraw | None = None) -> np.ndarray:
        """Hover with the arm at the centre of its box and the end-effector at ``start``
        (3,) [m] (with ``flight``, a drawn flight of the settings' dispersion: offset,
        tilted and drifting as it drew, on its true vehicle); or, where ``start`` is a plant
        state (a previous run's
        :attr:`~casadi_am.sim.recording.SimulationResult.final_state`: a flying start, as
        when a mission goes on to its next task), that state, checked.

        Raises:
            ConfigurationError: a plant state that is not finite or not the plant's.
        """
        start = np.asarray(start, dtype=float)
        if start.shape != (3,):
            return self._flying_state(start)
        arm = 0.5 * (self.limits.arm_lower + self.limits.arm_upper)
        p_B = start - (self.robot.R_D_B @ arm + self.robot.p_C_B)
        theta = self.robot.arm.servos_from_joints(self.robot.arm.ik(arm))
        if flight is None:
            return self.plant.initial_state(p_B, theta, self.settings.payload)
        return self.plant.initial_state(
            p_B + flight.position,
            theta,
            self.settings.payload,
            flight.params,
            flight.velocity,
            flight.attitude,
        )

    def _flying_state(self, x: np.ndarray) -> np.ndarray:
        """The plant state ``x`` to start a run from, checked (see :meth:`initial_state`)."""
        if x.ndim != 1 or not np.all(np.isfinite(x)):
            raise ConfigurationError(
                f"start of shape {x.shape}: expected the effector's start (3,) [m], or a "
                "finite plant state (a previous run's final_state) to go on from"
            )
        try:
            self.plant.outputs(x)
        except Exception as exc:  # CasADi's and MuJoCo's own errors name no run
            raise ConfigurationError(
                f"start: a state of {x.size} values is not a state of the {self.plant.name} "
                f"plant ({exc}); expected a final_state of a run on this plant"
            ) from exc
        return x.copy()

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
        draws: np.ndarray = rng.standard_normal((n, 7, 3)) * scale[None, :, None]
        return draws

    @staticmethod
    def measure(t: float, out: PlantOutputs, d: np.ndarray) -> Measurement:
        """What the controller measures at ``t`` [s]: the true outputs plus the noise ``d``
        (a row of :meth:`draw_noise`; the gyroscope's noise is in the body frame)."""
        return Measurement(
            t, out.p_E + d[0], out.p_B + d[1], out.R_B, out.omega + out.R_B @ d[2], out.q + d[3]
        )

    def plant_input(
        self, cmd: ControlCommand, wind: np.ndarray, d: np.ndarray, params: np.ndarray
    ) -> PlantInput:
        """The plant's input for one period: the command, servo cranks from the joint
        reference through the linkage, the wind, the flight controller's noise, the payload
        and the true vehicle's parameters ``params``."""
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
            params,
        )

    # ------------------------------------------------------------------ run
    def prepare(
        self, task: Task, start: np.ndarray, duration: float, seed: int
    ) -> tuple[np.ndarray, int, np.ndarray, np.ndarray, np.ndarray, FlightDraw | None]:
        """What a run starts from, checked: ``(target, n, x0, noise, winds, flight)``,
        ``start`` as :meth:`initial_state` takes it (a hover at the effector's position, or
        a plant state to go on from). From the seeded generator the noise of all ``n``
        periods first, then the wind of each period
        (:meth:`~casadi_am.sim.sensors.Wind.series`), so that every loop over the same seed
        sees the same draws; with a dispersion in the settings, the flight it draws from its
        own stream of the seed (:meth:`~casadi_am.sim.dispersion.Dispersion.draw`): the
        hover's offset, tilt and drift (not for a flying start), the sensors' biases, added
        to every period's noise, and the true vehicle (``flight``, what was drawn and
        applied; ``None`` without a dispersion: the nominal vehicle).

        Raises:
            UnreachableError: the start or the target is outside the reachable volume.
            ConfigurationError: a duration that is not positive, longer than
                :data:`MAX_DURATION`, or not longer than the measurement latency.
        """
        if not 0.0 < duration <= MAX_DURATION:  # also refuses NaN
            raise ConfigurationError(
                f"duration = {duration:g} s: expected more than 0 and at most "
                f"{MAX_DURATION:.0f} s (an hour: longer than a multirotor flies on one "
                "battery); a run lasts its scenario's duration, and at least t_p + 10 s"
            )
        latency = self.settings.latency
        if latency * self.settings.dt >= duration:
            raise ConfigurationError(
                f"latency = {latency} periods ({latency * self.settings.dt:g} s) is not shorter "
                f"than the run ({duration:g} s): the controller would act on the first "
                "measurement throughout; expected a latency below the run's length"
            )
        dispersion = self.settings.dispersion
        flight = None if dispersion is None else dispersion.draw(seed)
        if flight is not None and np.shape(start) != (3,):
            flight = flight.flying()  # going on from a flying state: no hover drawn
        x0 = self.initial_state(start, flight)
        target = np.asarray(task.target, dtype=float)
        self.check_reachable(self.plant.outputs(x0).p_E, "start")
        self.check_reachable(target, "target")
        if task.moving:  # a straight path: inside the (convex) volume where both ends are
            self.check_reachable(task.target_at(duration), "target at the end of the run")
        rng = np.random.default_rng(seed)
        n = round(duration / self.settings.dt)
        noise = self.draw_noise(rng, n)
        winds = self.settings.wind.series(n, self.settings.dt, rng)
        if flight is None:
            return target, n, x0, noise, winds, None
        return target, n, x0, noise + flight.bias[None], winds, flight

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
        """Simulate ``controller`` on ``task`` from ``start``.

        Args:
            start: the end-effector's start (3,) [m], hovering there with the arm at the
                centre of its box; or a plant state (a previous run's
                :attr:`~casadi_am.sim.recording.SimulationResult.final_state`) to go on from.
            on_step: called after the controller at every control period with the
                measurement it saw and the command it gave (to record or inspect a run).

        Raises:
            UnreachableError: the start or the target is outside the reachable volume
                (before the run starts).
            SimulationDivergedError: the plant state became non-finite.
        """
        s = self.settings
        target, n, x, draws, winds, flight = self.prepare(task, start, duration, seed)
        params = vehicle_parameters(flight)
        moving = task.moving
        rec = Recorder(n)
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
            x = self.plant.step(x, self.plant_input(cmd, winds[k], d, params))
            if not np.all(np.isfinite(x)):
                raise SimulationDivergedError(f"the plant state became non-finite at t = {t:.3f} s")
            before, out = out, self.plant.outputs(x)
            rec.step(k, s.dt, meas, before, out, cmd, task.target_at(t) if moving else target)
            if progress is not None and k % 50 == 0:
                progress(t)
        wall = time.perf_counter() - t_wall
        return self._result(controller, task, rec, seed, wall, warnings_seen, x, flight)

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
        chunk of periods) is one call, about 17 times faster; for an
        :class:`~casadi_am.controllers.mpc.MpcController` the period is compiled around its
        QP solve, which stays in Python, and for a
        :class:`~casadi_am.controllers.mpc_generated.GeneratedMpcController` (what
        :func:`~casadi_am.sim.runner.run_scenario` builds on this path for the MPC on DAQP)
        it is its generated C step between two compiled pieces. The same seed gives the same
        run to rounding (the tests bound the difference). The compiled loop of a controller
        configuration is built once per simulator. A moving target (``task.moving``) runs
        on :meth:`run` (the compiled forms take the target as a constant).

        Raises:
            ConfigurationError: another method, not the CasADi plant, or no compiler.
            UnreachableError, SimulationDivergedError: as :meth:`run`.
        """

        if not supports_compiled_loop(controller):
            raise ConfigurationError(
                f"the compiled loop runs the preset method and CLIK on DAQP, and the MPC; not "
                f"{controller.name!r} with this backend (which runs in Python, on the "
                "compiled plant)"
            )
        if task.moving:
            return self.run(controller, task, start, duration, seed, progress)
        # What the compiled period depends on: the controller's configuration (its own
        # fingerprint, the allocator's included) and the simulator's.
        key = (controller.fingerprint(), self.settings.latency, self.settings.yaw)
        loop = self._loops.get(key)
        if loop is None:
            loop = self._loops[key] = CompiledLoop(self, controller)
        return loop.run(self, controller, task, start, duration, seed, progress)

    def _result(
        self,
        controller: Controller,
        task: Task,
        rec: Recorder,
        seed: int,
        wall: float,
        warnings_seen: list[str],
        final_state: np.ndarray,
        flight: FlightDraw | None = None,
    ) -> SimulationResult:
        """The series, the envelope, the metrics and the Delta decomposition of a run that
        ended in the plant state ``final_state``, on the drawn ``flight`` (``None``: the
        nominal vehicle)."""
        s, n = self.settings, rec.n
        envelope = task.envelope()
        t_grid = np.arange(n) * s.dt
        series = dict(rec.series)
        series["rho"] = envelope.rho(t_grid)
        series["R_B"] = rec.truth_R[:-1].copy()  # true attitude, (n, 3, 3), for animations
        # The true base's mean velocity over each period, and the commanded velocities.
        series["v_B"] = np.diff(rec.truth["p_B"], axis=0) / s.dt
        series["thrust"] = rec.thrust[:-1].copy()
        series["sdot"] = rec.alloc["sdot"].copy()
        summary = self._delta(controller, task, rec, t_grid, series)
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
            series["delta_hat"],
            series["alpha"],
        )
        effort = None
        if n >= 2:
            effort = effort_metrics(
                series["t"],
                rec.true_states(),
                series["e"],
                series["alpha"],
                series["pdot_Ed"],
                series["p_B_d"],
                series["delta"],
                float(task.t_p),
                metrics.first_entry_s,
            )
        crashed_at = self._crash_time(t_grid, rec.truth["p_B"][:n])
        if crashed_at is not None:
            warnings_seen = [
                *warnings_seen,
                f"the vehicle left its flight volume by more than {CRASH_MARGIN:g} m at "
                f"t = {crashed_at:.2f} s (on z: it hit the ground): a crashed run",
            ]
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
            effort,
            crashed=crashed_at is not None,
            final_state=np.array(final_state, dtype=float),
            flight=flight,
        )

    def _delta(
        self,
        controller: Controller,
        task: Task,
        rec: Recorder,
        t_grid: np.ndarray,
        series: dict[str, np.ndarray],
    ) -> dict[str, Any] | None:
        """The Delta decomposition of a run (its sources, and for a tracking law their shares
        of ``z``) written into ``series``, and its summary over ``0..t_p``; ``None`` for a
        run that does not report its allocation."""
        dt = self.settings.dt
        sources = rec.delta_sources(self.robot, dt)
        if sources is None:
            return None
        # The law's own terms are the preset law's (CLIK and the MPC have none).
        law = getattr(controller, "law", None)
        shares = None
        if isinstance(law, PresetTrackingLaw):
            gains = law.gains
            on_z, on_integral, initial = law_terms(
                LawInputs(
                    dt,
                    series["e"] - series["alpha"],
                    rec.law["z"],
                    rec.law["sigma"],
                    series["p_E"] - series["e"],
                    series["alpha"],
                    series["pdot_Ed"],
                    series["delta_hat"],
                    gains.Lambda,
                    gains.K,
                    law.v_sat,
                    gains.anchor_share,
                    series["p_B_d"],
                    rec.alloc["sdot"][:, :3],
                )
            )
            shares = z_shares({**sources, **on_z}, gains.Lambda, gains.K, dt, on_integral, initial)
        series.update({f"delta_{name}": v for name, v in sources.items()})
        series.update({f"z_share_{name}": v for name, v in (shares or {}).items()})
        return summarize(t_grid, sources, shares, task.t_p)

    def _crash_time(self, t: np.ndarray, p_B: np.ndarray) -> float | None:
        """When the true base ``p_B`` (n, 3) [m], at the periods' times ``t`` (n,) [s], first
        left its flight volume by more than :data:`CRASH_MARGIN` [s], or ``None``. The true
        state, not the measured one: a crash is the vehicle's, not its sensor's."""
        out = np.any(p_B < self.limits.base_lower - CRASH_MARGIN, axis=1) | np.any(
            p_B > self.limits.base_upper + CRASH_MARGIN, axis=1
        )
        return float(t[np.argmax(out)]) if out.any() else None


__all__ = ["SimulationDivergedError", "SimulationResult", "SimulationSettings", "Simulator"]
