"""The problem sets of ``casadi-am bench-qp``: QPs this controller actually solves.

``allocation``: every allocation QP of closed-loop runs of the three paper experiments with
each method that uses the allocator (preset, CLIK), in order (a closed-loop sequence per
run, for warm-start measurements), plus stress problems: the benchmark cases of
:mod:`casadi_am.bench.cases` (saturating commands, states near a limit while moving towards
it, states outside the box) and near-singular weightings (``W`` a hundred times smaller).
``mpc``: the MPC baseline's QPs from closed-loop runs of the three experiments, all with one
setting (:data:`MPC_SET_OPTIONS`: N = 20, 120 variables, 234 rows), subsampled to every
``stride``-th period.

Both are regenerated from seeds (the simulator is deterministic); ``export`` writes them
with a high-accuracy reference solution per problem (quadprog, an exact dual active-set
method) as ``.npz``: arrays ``H`` (k, n, n), ``g``, ``lb``, ``ub`` (k, n), ``A`` (k, m, n),
``l``, ``u`` (k, m), ``x_ref`` (k, n), ``sequence`` (k,) (the closed-loop sequence of each).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..allocation.allocator import ReferenceAllocator
from ..allocation.weights import AllocationWeights
from ..backends.base import QPProblem
from ..backends.registry import DEFAULT_BACKEND, available_backends, solve_qp
from ..backends.settings import SolverSettings
from ..controllers.allocated import AllocatedController
from ..controllers.base import ControlCommand, Controller, Measurement
from ..controllers.mpc import MpcController
from ..controllers.registry import make_controller
from ..exceptions import ConfigurationError
from ..io import atomic_write
from ..model.chain import default_robot
from ..sim.scenario import BUILT_IN, load_scenario
from ..sim.simulator import Simulator
from .cases import allocation_cases

MPC_SET_OPTIONS: dict[str, Any] = {"tracking_weight": 0.03, "horizon": 20}
"""The MPC settings of the ``mpc`` set's runs on every experiment: the 20-stage horizon, the
largest the scenarios ship (peg-in-hole's; static point's is 10) and the one the backend
tables of ``docs/backends.md`` were measured on, so that the set stays that set whatever
gains a scenario is tuned to."""


@dataclass
class ProblemSet:
    """QPs with references, grouped in closed-loop sequences.

    Attributes:
        name: ``allocation`` or ``mpc``.
        problems: the QPs.
        sequence: (k,) index of the closed-loop sequence each problem belongs to (-1 for
            the stress problems, which form no sequence).
        x_ref: (k, n) reference solutions.
    """

    name: str
    problems: list[QPProblem]
    sequence: np.ndarray
    x_ref: np.ndarray

    def sample(self, count: int) -> ProblemSet:
        """``count`` evenly spaced problems of this set (all of it when ``count`` is larger),
        for a quick run; consecutive problems of a sequence are then ``len / count`` periods
        apart, so warm starts help less than in the full set.

        Raises:
            ConfigurationError: ``count < 1``.
        """
        idx = _sample_indices(len(self.problems), count)
        if idx is None:
            return self
        return ProblemSet(
            self.name, [self.problems[i] for i in idx], self.sequence[idx], self.x_ref[idx]
        )


def _sample_indices(n: int, count: int | None) -> np.ndarray | None:
    """The indices of ``count`` evenly spaced items of ``n`` (``None``: all of them).

    Raises:
        ConfigurationError: ``count < 1``.
    """
    if count is None:
        return None
    if count < 1:
        raise ConfigurationError(f"sample size {count}: expected at least 1 problem")
    if count >= n:
        return None
    return np.linspace(0, n - 1, count).round().astype(int)


def _with_references(
    name: str,
    problems: list[QPProblem],
    seq: list[int],
    sample: int | None,
    progress: Callable[[str], None] | None,
) -> ProblemSet:
    """The set of ``problems`` (``sample`` of them, as :meth:`ProblemSet.sample` picks them)
    with their references, solved for the problems kept only."""
    idx = _sample_indices(len(problems), sample)
    if idx is not None:
        problems, seq = [problems[i] for i in idx], [seq[i] for i in idx]
    if progress:
        progress("reference solutions")
    return ProblemSet(name, problems, np.array(seq), np.array([reference(p) for p in problems]))


def reference_backend() -> str:
    """The backend of the high-accuracy references: quadprog (an exact dual active-set
    method, in the ``solvers`` extra) when installed, else DAQP (exact as well, and a core
    dependency), so that the benchmarks run on a core install too."""
    return "quadprog" if "quadprog" in available_backends() else DEFAULT_BACKEND


def reference(problem: QPProblem) -> np.ndarray:
    """High-accuracy reference at tolerance 1e-12 from :func:`reference_backend` (DAQP if
    quadprog fails)."""
    sol = solve_qp(problem, reference_backend(), settings=SolverSettings(1e-12))
    if not sol.found:
        sol = solve_qp(problem, DEFAULT_BACKEND, settings=SolverSettings(1e-12))
    return sol.x


def _experiments(
    method: str,
    record: Callable[[int, Controller], None],
    progress: Callable[[str], None] | None,
    options: dict[str, Any] | None = None,
) -> None:
    """Run ``method`` closed loop (seed 0) on each paper experiment in turn, calling
    ``record(index, controller)`` after every control period (through the simulator's
    ``on_step`` hook: the controller's ``last_qp`` is the QP it just solved); with
    ``options``, the method's settings on every experiment, else each scenario's own."""

    robot = default_robot()
    sim = Simulator(robot)
    for i, name in enumerate(BUILT_IN):
        sc = load_scenario(name)
        al = ReferenceAllocator(robot, backend="daqp", rotation_compensation=False)
        opts = options if options is not None else sc.methods.get(method)
        ctrl = make_controller(method, al, sc.gains, opts)
        if progress:
            progress(f"recording {method} on {name}")
        sim.run(ctrl, sc.task(), sc.start, sc.duration, seed=0, on_step=_hook(record, i, ctrl))


def _hook(
    record: Callable[[int, Controller], None], i: int, ctrl: Controller
) -> Callable[[Measurement, ControlCommand], None]:
    def on_step(_meas: Measurement, _cmd: ControlCommand) -> None:
        record(i, ctrl)

    return on_step


def _recorded(
    method: str, seq_base: int, progress: Callable[[str], None] | None
) -> tuple[list[QPProblem], list[int]]:
    problems: list[QPProblem] = []
    seq: list[int] = []

    def record(i: int, ctrl: Controller) -> None:
        assert isinstance(ctrl, AllocatedController)
        qp = ctrl.allocator.last_qp
        assert qp is not None
        problems.append(QPProblem(qp.H, qp.g, qp.lb, qp.ub))
        seq.append(seq_base + i)

    _experiments(method, record, progress)
    return problems, seq


def allocation_problems(
    n_stress: int = 400,
    progress: Callable[[str], None] | None = None,
    sample: int | None = None,
) -> ProblemSet:
    """The allocation problem set (see the module docstring); ``sample``: that many of its
    problems, as :meth:`ProblemSet.sample` picks them (their references alone solved)."""
    problems: list[QPProblem] = []
    seq: list[int] = []
    for k, method in enumerate(("preset", "clik")):
        p, s = _recorded(method, 10 * k, progress)
        problems += p
        seq += s
    al = ReferenceAllocator(rotation_compensation=False)
    weak = ReferenceAllocator(
        weights=AllocationWeights(base=2e-5, arm=1e-5, center=2e-5), rotation_compensation=False
    )
    for i, case in enumerate(allocation_cases(n_stress, al.limits, al.robot.arm.ik, seed=7)):
        src = weak if i % 4 == 3 else al
        src.s_d, src.sdot_prev = case.s, case.sdot_prev
        qp = src.build_qp(case.R_B, case.omega, case.q, case.pdot_Ed)
        problems.append(QPProblem(qp.H, qp.g, qp.lb, qp.ub))
        seq.append(-1)
    return _with_references("allocation", problems, seq, sample, progress)


def mpc_problems(
    stride: int = 10,
    progress: Callable[[str], None] | None = None,
    sample: int | None = None,
) -> ProblemSet:
    """The MPC problem set: every ``stride``-th period of MPC runs on the experiments, all
    with :data:`MPC_SET_OPTIONS` (each scenario's own would mix horizons, and a set's QPs
    share one size); ``sample`` as in :func:`allocation_problems`."""
    problems: list[QPProblem] = []
    seq: list[int] = []
    count = [0]

    def record(i: int, ctrl: Controller) -> None:
        assert isinstance(ctrl, MpcController) and ctrl.last_qp is not None
        if count[0] % stride == 0:
            problems.append(ctrl.last_qp)
            seq.append(i)
        count[0] += 1

    _experiments("mpc", record, progress, MPC_SET_OPTIONS)
    return _with_references("mpc", problems, seq, sample, progress)


def export(ps: ProblemSet, path: str) -> None:
    """Write ``ps`` as ``.npz`` (see the module docstring), atomically."""

    m = ps.problems[0].m
    arrays = {
        "H": np.array([p.H for p in ps.problems]),
        "g": np.array([p.g for p in ps.problems]),
        "lb": np.array([p.lb for p in ps.problems]),
        "ub": np.array([p.ub for p in ps.problems]),
        "A": np.array([p.A if p.A is not None else np.zeros((0, p.n)) for p in ps.problems]),
        "l": np.array([p.l if p.l is not None else np.zeros(m) for p in ps.problems]),
        "u": np.array([p.u if p.u is not None else np.zeros(m) for p in ps.problems]),
        "x_ref": ps.x_ref,
        "sequence": ps.sequence,
    }

    arrays["name"] = np.array(ps.name)

    def write(tmp):  # type: ignore[no-untyped-def]
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]

    atomic_write(path, write)


def load(path: str) -> ProblemSet:
    """Read a problem set written by :func:`export`."""
    with np.load(path) as npz:
        # Each key of an NpzFile is decompressed on every access: read each array once.
        data = {key: npz[key] for key in npz.files}
    m = data["A"].shape[1]
    problems = [
        QPProblem(
            data["H"][i],
            data["g"][i],
            data["lb"][i],
            data["ub"][i],
            data["A"][i] if m else None,
            data["l"][i] if m else None,
            data["u"][i] if m else None,
        )
        for i in range(len(data["g"]))
    ]
    return ProblemSet(str(data["name"]), problems, data["sequence"], data["x_ref"])


__all__ = [
    "MPC_SET_OPTIONS",
    "ProblemSet",
    "allocation_problems",
    "export",
    "load",
    "mpc_problems",
    "reference",
]
