"""The paper's experiments as TOML scenario files, and loading the user's own."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..allocation.limits import Limits
from ..allocation.update import EffectorCentric
from ..allocation.weights import AllocationWeights
from ..controllers.base import Task
from ..controllers.registry import check_options
from ..exceptions import CasadiAmError, ConfigurationError, LemmaWarning, is_number, is_real
from ..tracking.design import task_trajectory, vehicle_verdict
from ..tracking.envelope import EPS_RATIO
from ..tracking.feasibility import Capacity, Feasibility
from ..tracking.gains import TrackingGains
from ..tracking.preset import PresetTrajectory
from .allocation_table import AllocationTable, parse_allocation
from .carry import Carry, parse_carry
from .metrics import TERMINAL_WINDOW
from .plants import DEFAULT_PLANT
from .settings import MAX_DURATION
from .vehicle import CALIBRATION, Vehicle, parse_vehicle
from .vehicle import TABLES as VEHICLE_TABLES


def _built_in() -> tuple[str, ...]:
    """The scenario files shipped in ``casadi_am/scenarios``, in the paper's order (the
    ``example`` number each file gives, then the name)."""
    found = []
    for res in resources.files("casadi_am.scenarios").iterdir():
        if res.name.endswith(".toml"):
            example = tomllib.loads(res.read_text(encoding="utf-8")).get("example", 99)
            found.append((example, res.name.removesuffix(".toml")))
    return tuple(name for _, name in sorted(found))


BUILT_IN = _built_in()
"""The built-in scenarios (discovered from the packaged files)."""

RUN_MARGIN = 10.0
"""[s] a run lasts at least this long past its preset time: the 5 s terminal-error window
plus 5 s (used when a preset time is overridden)."""


@dataclass(frozen=True)
class Scenario:
    """An experiment: start, target, envelope parameters, gains, duration.

    Attributes:
        name: short name.
        description: one line.
        start: (3,) end-effector start [m], inertial frame (z down).
        target: (3,) target ``p_O`` [m] (at ``t = 0`` where it moves).
        target_velocity: (3,) the target's constant velocity ``pdot_O`` [m/s]: zero (the
            default) for a static target, else a moving object (``target_velocity`` in the
            file).
        duration: simulated time [s].
        t_p, rho0, rho_inf, eps_ratio: envelope parameters (paper Section III-A).
        paper_c: the paper's ``c`` (may break Lemma 1), if it gives one.
        gains: the tracking gains.
        methods: per-method settings (``[methods.clik]``, ``[methods.mpc]``), as read.
        tuning_rule: the tuning rule that chose ``methods`` (``[tuning] rule``, one of
            :data:`TUNING_RULES`), if the file says.
        tuned: per other tuning rule, the settings it chose (``[tuning.<rule>.<method>]``),
            kept for the record (``reproduce`` reports both): :meth:`methods_under`.
        tuned_t_p: per tuning rule, the preset method's preset time [s] it chose (``t_p``
            in ``[tuning]`` for the file's rule, in ``[tuning.<rule>]`` for another); the
            task keeps its own ``t_p``, the promise asked of it.
        tuning_relaxed: the methods whose ``methods`` entry is the constrained rule's
            relaxation (``[tuning] relaxed``): no grid point kept every constraint in every
            tuning seed (:mod:`casadi_am.studies.tuning`).
        rotation_compensation: the paper's rotation term in the allocation QP
            (``[allocation]``); off unless a file turns it on: the tilt's effect is
            compensated at position level by the effector-centric update instead.
        centric: the end-effector-centric reference update (``[allocation]`` keys
            ``effector_centric``, ``base_band``, ``base_gain``, ``tilt_gain``, ``tilt_lead``).
        arm_approach_time: the arm box's approach time [s] (``[allocation]``), or ``None``
            for the :class:`~casadi_am.allocation.Limits` default.
        weights: the allocation QP's weights (``[allocation]`` keys ``center_weight`` and
            ``center_gain`` for its pull of the arm to its box's centre;
            :mod:`casadi_am.sim.allocation_table`).
        example: the paper's example number, if the scenario is one of them.
        vehicle: what it flies (``[robot]``, ``[platform]``, ``[limits]``, ``[servo]``,
            ``[flight_controller]``; :mod:`casadi_am.sim.vehicle`), the default robot's
            where the file has none of them.
        carry: what is carried after the task, if the file says (``[carry]``,
            :mod:`casadi_am.sim.carry`): the task is then a grasp, and
            :meth:`carry_leg` the task after it.
        source: the file it came from.
    """

    name: str
    description: str
    start: np.ndarray
    target: np.ndarray
    duration: float
    t_p: float
    rho0: np.ndarray
    rho_inf: np.ndarray
    eps_ratio: float = EPS_RATIO
    paper_c: np.ndarray | None = None
    gains: TrackingGains = field(default_factory=TrackingGains)
    methods: dict[str, dict[str, Any]] = field(default_factory=dict)
    tuning_rule: str | None = None
    tuned: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    tuned_t_p: dict[str, float] = field(default_factory=dict)
    tuning_relaxed: tuple[str, ...] = ()
    example: int | None = None
    rotation_compensation: bool = False
    centric: EffectorCentric = field(default_factory=EffectorCentric)
    arm_approach_time: float | None = None
    weights: AllocationWeights = field(default_factory=AllocationWeights)
    target_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vehicle: Vehicle = field(default_factory=Vehicle)
    carry: Carry | None = None
    source: str = ""

    def carry_leg(self) -> Scenario:
        """The carry after this scenario's grasp (its ``[carry]``) as a scenario of its own:
        from the grasp's target to the carry's, with the carry's envelope and duration and
        this scenario's gains, methods, allocation and vehicle. Run on from the grasp's
        final state (:func:`~casadi_am.sim.runner.run_grasp_and_carry`), not from a hover.

        Raises:
            ConfigurationError: the scenario has no ``[carry]``, or its vehicle cannot hover
                with the carried mass.
        """
        c = self.carry
        if c is None:
            raise ConfigurationError(
                f"{self.source or self.name}: no [carry] table: it is not a grasp-and-carry "
                "mission (the shipped one: aerial-grasping)"
            )
        self.vehicle.platform.check_lift(c.payload)
        return replace(
            self,
            name=f"{self.name} (carry)",
            description=f"Carry {c.payload:g} kg to {np.array2string(c.target, precision=2)} m.",
            start=self.target.copy(),
            target=c.target,
            duration=c.duration,
            t_p=c.t_p,
            rho0=c.rho0,
            rho_inf=c.rho_inf,
            eps_ratio=c.eps_ratio,
            paper_c=None,
            target_velocity=np.zeros(3),
            tuned_t_p={},
            example=None,
            carry=None,
        )

    def methods_under(self, rule: str) -> dict[str, dict[str, Any]]:
        """The per-method settings the tuning ``rule`` chose: ``methods`` for the file's own
        rule, the ``[tuning.<rule>]`` record for another.

        Raises:
            ConfigurationError: a rule that is not one of :data:`TUNING_RULES`, or one the
                file records nothing for.
        """
        require_tuning_rule(rule)
        if rule == self.tuning_rule:
            return self.methods
        if rule not in self.tuned:
            raise ConfigurationError(
                f"{self.source or self.name}: no settings recorded for the {rule} tuning rule "
                f"(its [methods.*] are the {self.tuning_rule or 'unstated'} rule's; record "
                f"another in [tuning.{rule}.<method>])"
            )
        return self.tuned[rule]

    def duration_for(self, t_p: float | None) -> float:
        """The run length [s] for preset time ``t_p`` (the scenario's own when ``None``):
        at least :data:`RUN_MARGIN` past it."""
        return self.duration if t_p is None else max(self.duration, t_p + RUN_MARGIN)

    def with_allocation(self, overrides: dict[str, Any]) -> Scenario:
        """A copy with ``[allocation]`` keys overridden (validated as in a file).

        Raises:
            ConfigurationError: an unknown key or a value of the wrong type.
        """
        now = AllocationTable(
            self.rotation_compensation, self.centric, self.arm_approach_time, self.weights
        )
        table = parse_allocation(overrides, f"{self.source or self.name} (overrides)", now)
        return replace(
            self,
            rotation_compensation=table.rotation_compensation,
            centric=table.centric,
            arm_approach_time=table.arm_approach_time,
            weights=table.weights,
        )

    def with_estimation(
        self, hover_thrust_gain: float | None = None, observer_bandwidth: float | None = None
    ) -> Scenario:
        """A copy with the flight controller's hover-thrust estimator at ``hover_thrust_gain``
        [1/s] and the law's observer of ``Delta`` at ``observer_bandwidth`` [rad/s]
        (``docs/estimation.md``; 0: off; ``None``: as the file has it).

        Raises:
            ConfigurationError: a negative or non-finite gain or bandwidth.
        """
        out = self
        if hover_thrust_gain is not None:
            fc = self.vehicle.with_flight_controller(hover_thrust_gain=hover_thrust_gain)
            out = replace(out, vehicle=fc)
        if observer_bandwidth is not None:
            out = replace(out, gains=replace(out.gains, observer_bandwidth=observer_bandwidth))
        return out

    def task(self, use_paper_c: bool = False, t_p: float | None = None) -> Task:
        """The task for the controllers; ``c`` from Lemma 1 unless ``use_paper_c``."""
        if use_paper_c and self.paper_c is None:
            raise ConfigurationError(f"scenario {self.name!r} gives no paper c")
        if t_p is not None and not self.duration_for(t_p) <= MAX_DURATION:  # NaN too
            raise ConfigurationError(
                f"t_p = {t_p:g} s: a run lasts at least t_p + {RUN_MARGIN:g} s, and at most "
                f"{MAX_DURATION:.0f} s (an hour: longer than a multirotor flies on one "
                f"battery); expected t_p <= {MAX_DURATION - RUN_MARGIN:.0f} s"
            )
        return Task(
            target=self.target,
            t_p=float(t_p if t_p is not None else self.t_p),
            rho0=self.rho0,
            rho_inf=self.rho_inf,
            c=self.paper_c if use_paper_c else None,
            eps_ratio=self.eps_ratio,
            target_velocity=self.target_velocity,
        )

    def trajectory(
        self, t_p: float | None = None, use_paper_c: bool = False
    ) -> tuple[PresetTrajectory, list[LemmaWarning]]:
        """The preset trajectory the preset controller designs at the start of this scenario's
        task (at ``t_p``, the scenario's own when ``None``), from the nominal start, with the
        Lemma's warnings (:func:`~casadi_am.tracking.design.task_trajectory`).

        Raises:
            EnvelopeError: an envelope that cannot contain the initial error.
        """
        task = self.task(use_paper_c, t_p)
        return task_trajectory(task.envelope(), self.start - self.target, self.gains, task.c)

    def feasibility(
        self,
        t_p: float | None = None,
        limits: Limits | None = None,
        use_paper_c: bool = False,
        plant: str = DEFAULT_PLANT,
        capacity: Capacity | None = None,
    ) -> Feasibility:
        """Whether the vehicle (the allocation's ``limits``, the scenario's vehicle's by
        default, its flight controller's tilt limit, the closed-loop errors measured on
        ``plant``; or a ``capacity`` given whole, a user's own measured ``steady_error`` or
        ``tilt_coupling``, say) keeps this scenario's promise with the preset method's
        trajectory from the start (:func:`~casadi_am.tracking.feasibility.check_feasibility`),
        with the smallest feasible preset time and the smallest wider ``rho0``.

        Raises:
            EnvelopeError: an envelope that cannot contain the initial error.
            UnknownPlantError: ``plant`` is not registered.
        """
        task = self.task(use_paper_c, t_p)
        e0 = self.start - self.target

        def build(tp: float) -> Any:
            env = replace(task, t_p=tp).envelope()
            return task_trajectory(env, e0, self.gains, task.c)[0]

        def widen(factor: float) -> Any:
            env = replace(task, rho0=factor * task.rho0).envelope()
            return task_trajectory(env, e0, self.gains, task.c)[0]

        cap = capacity or self.vehicle.capacity(plant, limits)
        return vehicle_verdict(build, task.t_p, cap, self.gains, widen)


_TABLES = ("envelope", "gains", "allocation", "methods", "tuning", "carry")

_SCHEMA: dict[str, set[str]] = {
    "": {
        "example",
        "name",
        "description",
        "start",
        "target",
        "target_velocity",
        "duration",
        *_TABLES,
        *VEHICLE_TABLES,
        CALIBRATION,
    },
    "envelope": {"t_p", "rho0", "rho_inf", "eps_ratio", "paper_c", "paper_rho0"},
    "gains": {"Lambda", "K", "delta_E", "anti_windup", "observer_bandwidth", "anchor_unwind"},
}
"""The keys a scenario file may have, at the top level and in ``[envelope]`` and ``[gains]``
(``[allocation]``, ``[methods.*]`` and the vehicle's tables are checked by their own
readers)."""

TUNING_RULES = ("constrained", "unconstrained")
"""The tuning rules (:mod:`casadi_am.studies.tuning`); the first is the default."""


def _check_keys(data: dict[str, Any], source: str) -> None:
    """Unknown keys, and tables that are not tables, fail with the known ones listed."""
    for table, known in _SCHEMA.items():
        section = data if not table else data.get(table, {})
        where = source if not table else f"{source} [{table}]"
        if not isinstance(section, dict):
            raise ConfigurationError(f"{where}: expected a table, got {section!r}")
        for key in section:
            if key not in known:
                raise ConfigurationError(
                    f"{where}: unknown key {key!r}; known keys: {', '.join(sorted(known))}"
                )
    for table in _TABLES:
        if table in data and not isinstance(data[table], dict):
            raise ConfigurationError(f"{source}: {table} = {data[table]!r}: expected a table")


def _vec(data: dict[str, Any], key: str, where: str) -> np.ndarray:
    if key not in data:
        raise ConfigurationError(f"{where}: missing key {key!r}")
    val = data[key]
    items = val if isinstance(val, list) else [val]
    if not all(is_number(v) for v in items):
        raise ConfigurationError(f"{where}: {key} = {val!r} is not numeric")
    arr = np.asarray(val, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{where}: {key} must be 3 finite numbers, got {data[key]!r}")
    return arr


def _num(data: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    if key not in data:
        if default is None:
            raise ConfigurationError(f"{where}: missing key {key!r}")
        return default
    val = data[key]
    if not is_real(val):
        raise ConfigurationError(f"{where}: {key} = {val!r} must be a finite number")
    return float(val)


def _flag(data: dict[str, Any], key: str, where: str, default: bool) -> bool:
    val = data.get(key, default)
    if not isinstance(val, bool):
        raise ConfigurationError(f"{where}: {key} = {val!r} must be true or false")
    return val


def _example(data: dict[str, Any], source: str) -> int | None:
    val = data.get("example")
    if val is not None and (isinstance(val, bool) or not isinstance(val, int)):
        raise ConfigurationError(f"{source}: example = {val!r}: expected a whole number")
    return val


def _methods(table: Any, source: str) -> dict[str, dict[str, Any]]:
    """The ``[methods.*]`` tables, each checked against its method's settings."""

    if not isinstance(table, dict):
        raise ConfigurationError(f"{source}: [methods] must be a table of tables")
    out: dict[str, dict[str, Any]] = {}
    for method, options in table.items():
        where = f"{source} [methods.{method}]"
        if not isinstance(options, dict):
            raise ConfigurationError(f"{where}: expected a table, got {options!r}")
        check_options(method, options, where)
        out[method] = dict(options)
    return out


def require_tuning_rule(rule: str) -> None:
    """Raise :class:`ConfigurationError` naming :data:`TUNING_RULES` unless ``rule`` is one."""
    if rule not in TUNING_RULES:
        raise ConfigurationError(f"tuning rule {rule!r}: expected one of {', '.join(TUNING_RULES)}")


_Tuning = tuple[str | None, dict[str, dict[str, dict[str, Any]]], dict[str, float], tuple[str, ...]]


def _tuned_t_p(table: dict[str, Any], rule: str, where: str) -> dict[str, float]:
    """``t_p = S`` in a tuning table: the preset method's preset time ``rule`` chose."""
    if "t_p" not in table:
        return {}
    value = table["t_p"]
    if not is_real(value) or not value > 0:
        raise ConfigurationError(f"{where}: t_p = {value!r}: expected a preset time > 0 [s]")
    return {rule: float(value)}


def _tuning(table: Any, source: str) -> _Tuning:
    """``[tuning]``: the rule that chose ``[methods.*]`` (and the preset method's ``t_p``
    it chose, ``t_p``; the methods it chose by its relaxation, ``relaxed``), and per other
    rule a record of the same (``[tuning.<rule>]``)."""
    where = f"{source} [tuning]"
    rule = table.get("rule")
    if rule is not None and rule not in TUNING_RULES:
        raise ConfigurationError(
            f"{where}: rule = {rule!r}; expected one of {', '.join(TUNING_RULES)}"
        )
    records: dict[str, dict[str, dict[str, Any]]] = {}
    t_p = _tuned_t_p(table, rule, where) if rule else {}
    relaxed = table.get("relaxed", [])
    if not (isinstance(relaxed, list) and all(isinstance(m, str) for m in relaxed)):
        raise ConfigurationError(f"{where}: relaxed = {relaxed!r}: expected a list of methods")
    for key, value in table.items():
        if key in ("rule", "t_p", "relaxed") and (key == "rule" or rule):
            continue
        if key not in TUNING_RULES or key == rule:
            others = [r for r in TUNING_RULES if r != rule]
            raise ConfigurationError(
                f"{where}: unknown key {key!r}; known keys: rule, t_p, relaxed, {', '.join(others)}"
            )
        inner = f"{source} [tuning.{key}]"
        if not isinstance(value, dict):
            raise ConfigurationError(f"{inner}: expected a table, got {value!r}")
        t_p |= _tuned_t_p(value, key, inner)
        records[key] = _methods({m: o for m, o in value.items() if m != "t_p"}, inner)
    return rule, records, t_p, tuple(relaxed)


_GAIN_NUMBERS = ("delta_E", "observer_bandwidth")
_GAIN_AXES = ("Lambda", "K", "anchor_unwind")  # one number, or one per axis


def _gains(gains: dict[str, Any], where: str) -> TrackingGains:
    """``[gains]`` (``Lambda``, ``K`` and ``anchor_unwind`` one number or one per axis;
    defaults the class's)."""
    try:  # a key left out keeps the class's default (per axis where it is one)
        values: dict[str, Any] = {
            k: _vec(gains, k, where) if isinstance(gains[k], list) else _num(gains, k, where)
            for k in _GAIN_AXES
            if k in gains
        }
        values.update({k: _num(gains, k, where) for k in _GAIN_NUMBERS if k in gains})
        default = TrackingGains.anti_windup  # the dataclass field's default
        return TrackingGains(anti_windup=_flag(gains, "anti_windup", where, default), **values)
    except (ValueError, TypeError) as err:
        raise ConfigurationError(f"{where}: {err}") from err


def parse_scenario(data: dict[str, Any], source: str) -> Scenario:
    """A :class:`Scenario` from parsed TOML.

    Raises:
        ConfigurationError: a missing or malformed entry, naming the file and key.
    """
    _check_keys(data, source)
    env = data.get("envelope")
    if not isinstance(env, dict):
        raise ConfigurationError(f"{source}: missing table [envelope]")
    tracking_gains = _gains(data.get("gains", {}), f"{source} [gains]")
    allocation = parse_allocation(data.get("allocation", {}), source)
    rule, tuned, tuned_t_p, relaxed = _tuning(data.get("tuning", {}), source)
    duration = _num(data, "duration", source)
    t_p = _num(env, "t_p", f"{source} [envelope]")
    scenario = Scenario(
        name=str(data.get("name", Path(source).stem)),
        description=str(data.get("description", "")),
        start=_vec(data, "start", source),
        target=_vec(data, "target", source),
        duration=duration,
        t_p=t_p,
        rho0=_vec(env, "rho0", f"{source} [envelope]"),
        rho_inf=_vec(env, "rho_inf", f"{source} [envelope]"),
        eps_ratio=_num(env, "eps_ratio", f"{source} [envelope]", 0.1),
        paper_c=_vec(env, "paper_c", f"{source} [envelope]") if "paper_c" in env else None,
        gains=tracking_gains,
        methods=_methods(data.get("methods", {}), source),
        tuning_rule=rule,
        tuned=tuned,
        tuned_t_p=tuned_t_p,
        tuning_relaxed=relaxed,
        example=_example(data, source),
        rotation_compensation=allocation.rotation_compensation,
        centric=allocation.centric,
        arm_approach_time=allocation.arm_approach_time,
        weights=allocation.weights,
        target_velocity=_vec(data, "target_velocity", source)
        if "target_velocity" in data
        else np.zeros(3),
        vehicle=parse_vehicle(data, source),
        carry=parse_carry(data["carry"], f"{source} [carry]") if "carry" in data else None,
        source=source,
    )
    # The envelopes and the preset trajectories from the start (and, for a carry, from the
    # grasp's target), built now so that an error in them names the file (the run would
    # raise the same later, without it).
    legs = [(scenario, "envelope")]
    if scenario.carry is not None:
        legs.append((scenario.carry_leg(), "carry"))
    for leg, table in legs:
        d, tp = leg.duration, leg.t_p
        if not TERMINAL_WINDOW < d <= MAX_DURATION or d < tp + TERMINAL_WINDOW:
            raise ConfigurationError(
                f"{source}{'' if leg is scenario else ' [carry]'}: duration = {d:g} s: "
                f"expected at least t_p + {TERMINAL_WINDOW:g} s = {tp + TERMINAL_WINDOW:g} s "
                f"(the preset time and the terminal-error window after it) and at most "
                f"{MAX_DURATION:.0f} s"
            )
        try:
            task_trajectory(leg.task().envelope(), leg.start - leg.target, tracking_gains)
        except CasadiAmError as err:
            raise ConfigurationError(f"{source} [{table}]: {err}") from err
    return scenario


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name (``static-point``, ``aerial-grasping``, ``peg-in-hole``)
    or a TOML file by path.

    Raises:
        ConfigurationError: an unknown name (listing the built-in ones), an unreadable or
            malformed file.
    """
    text: str
    source = str(name_or_path)
    if str(name_or_path) in BUILT_IN:
        res = resources.files("casadi_am.scenarios").joinpath(f"{name_or_path}.toml")
        text = res.read_text(encoding="utf-8")
        source = f"casadi_am/scenarios/{name_or_path}.toml"
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ConfigurationError(
                f"scenario {source!r} is neither a built-in name ({', '.join(BUILT_IN)}) "
                "nor an existing TOML file"
            )
        text = path.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigurationError(f"{source}: not valid TOML: {err}") from err
    return parse_scenario(data, source)


__all__ = [
    "BUILT_IN",
    "RUN_MARGIN",
    "TUNING_RULES",
    "Scenario",
    "load_scenario",
    "parse_scenario",
    "require_tuning_rule",
]
