r"""The control steps as CasADi Functions that the C generator takes.

A step is generated in three straight-line pieces around the QP solve, so that the solve
can keep its workspace between calls (factorisation, working set, warm start) and the
generated code never allocates:

- ``<name>_data`` (inputs) -> (``H`` 6x6, ``g``, ``lb``, ``ub``, ``bad``, ``aux``): the QP data
  of this period, from the symbolic model; ``bad`` is 1 when an input is not finite or the
  attitude is not a rotation (:data:`ATTITUDE_TOLERANCE`; the data is then that of a safe
  pose, so a solver never sees a non-finite number); ``aux``
  carries what the output piece needs besides the solution (the QP's ``offset``, and for the
  controller the law's ``pdot_Ed`` and next integral state);
- ``<name>_fallback`` (``H``, ``g``, ``lb``, ``ub``) -> ``x``: the allocator's documented
  fallback ``clip(-H^{-1} g, lb, ub)``, called only when the solver fails;
- ``<name>_output`` (inputs, ``lb``, ``ub``, ``bad``, ``aux``, ``x``, ``fallback``) -> outputs:
  the reference update of :mod:`casadi_am.allocation.update` (integration, the base anchored
  to the measured base, the arm's effector-centric correction, clip, Delta inverse
  kinematics: the same expression the Python allocator evaluates), next state and status.

The hand-written ``cam_step.c`` (top-level ``codegen/``) calls them with the QP solver in
between. :attr:`StepFunctions.model` composes the same pieces with CasADi's own ``conic``
for the solver: that is the Python path the generated code is checked against.

``<prefix>_allocator``: one allocation period. Inputs (in order, all dense, column-major):

==========  ======  ======================================================================
R_B         3x3     attitude, body to inertial
omega       3       base angular velocity [rad/s], inertial frame (rotation compensation
                    and the tilt lead of the effector-centric update)
q           3       measured Delta joint angles [rad]
p_B         3       measured base position [m], inertial frame
pdot_Ed     3       desired end-effector velocity [m/s]
s           6       reference state ``[p_B,d; p_E,d^D]`` [m]           (state)
sdot_prev   6       previous command [m/s]                             (state)
==========  ======  ======================================================================

Outputs: ``p_B_d`` (3) [m], ``p_E_D_d`` (3) [m], ``q_d`` (3) [rad], ``sdot`` (6) [m/s],
``s_next`` (6) [m] (next state), ``status`` (1).

``<prefix>_controller``: the whole control step: the preset-performance law with its integral
state, the allocation, integration and Delta inverse kinematics. Inputs: ``t`` [s], ``p_E``,
``p_O``, ``pdot_O`` (3 each) [m, m/s], ``R_B`` (3x3), ``omega``, ``q``, ``p_B`` (3), the states
``z_int`` (3), ``eso`` (6: the observer of ``Delta``, ``[hat e; hat Delta]``,
:mod:`casadi_am.tracking.observer`; start it at ``[e0; 0]``), ``s`` (6), ``sdot_prev`` (6), and
the task parameters ``e0``, ``b``, ``c`` (3 each) and ``decay`` (1) (as ``casadi-am envelope
--json`` prints them). Outputs: ``pdot_Ed`` (3), ``p_B_d`` (3), ``v_B_ff`` (3), ``q_d`` (3),
``z_int_next`` (3), ``eso_next`` (6), ``s_next`` (6), ``sdot`` (6), ``status`` (1). Gains
(the observer's bandwidth among them; 0: no observer, the paper's law; and the anchor's share
of :mod:`casadi_am.tracking.law`, taken from ``z_int_next`` after the update), limits, weights and
``dt`` are constants (the law's anti-windup takes the base's speed limit, as the Python
controller's does).

``<prefix>_mpc``: one period of the error-based MPC baseline
(:mod:`casadi_am.controllers.mpc`): its condensed QP over ``6N`` variables with the
position and acceleration rows, or, where the closed-form unconstrained minimiser is
feasible, taken without a solve (``MpcSettings.unconstrained_check``, as in Python); the first
move then goes through the same reference update as the allocator's. Inputs: ``R_B`` (3x3),
``omega``, ``p_B``, ``p_E``, ``p_O`` (3 each), the states ``s`` (6) and ``sdot_prev`` (6).
Outputs: those of the allocator. Horizon, tracking weight, limits, weights and ``dt`` are
constants. With DAQP (and equal effort weights within the base and within the arm, the
default) the step is the QP's least-distance form (``codegen/cam_mpc.c``): ``<prefix>_mpc_data``
gives the gradient, the bounds and the attitude (made a rotation,
:func:`~casadi_am.allocation.mpc_qp.orthonormal_attitude`), and the hand-written step builds
the rows, ``P' g``, ``P z``, the minimiser and the fallback ``clip(-H^{-1} g, lb, ub)`` in
loops over the tables of :class:`~casadi_am.allocation.mpc_qp.LdpTables` (``cam_mpc_tables.h``),
with the rows held once, in DAQP's own workspace. Otherwise (OSQP) the dense QP with its
constant rows (``<prefix>_mpc_rows``) goes to the adapter.

Status (the C counterpart of the Python errors and fallbacks): 0 success; 1 a non-finite
input: the references are held (``sdot = 0``, ``s_next = s``) where Python raises
:class:`~casadi_am.exceptions.MeasurementError`; 2 the QP solution failed its check (solver
failure, not finite, or outside its bounds by more than 1e-6): the allocator's fallback
``clip(-H^{-1} g, lb, ub)`` is used, as in Python. Conflicting limits never reach the solver
(the velocity box is resolved inside, see :mod:`casadi_am.allocation.box`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..allocation.allocator import ReferenceAllocator
from ..allocation.limits import Limits
from ..allocation.mpc_qp import (
    LdpTables,
    MpcSettings,
    closed_form_rotation,
    ldp_tables,
    mpc_ldp_functions,
    mpc_qp_function,
    mpc_rows,
)
from ..allocation.qp import allocation_qp_expr
from ..allocation.step import (
    checked_solve_expr,
    fallback_function,
    finite_expr,
)
from ..allocation.update import EffectorCentric, reference_update_expr
from ..allocation.weights import AllocationWeights
from ..backends.casadi_conic import GENERATED_SOLVERS, GENERATED_TOLERANCE, conic_solver
from ..exceptions import ATTITUDE_TOLERANCE
from ..model._trig import Expr
from ..model.chain import AerialManipulator
from ..tracking.gains import TrackingGains
from ..tracking.law import anchor_unwind_function, anti_windup_speed, preset_law_function
from ..tracking.observer import observer_gains

SOLVERS = GENERATED_SOLVERS
STATUS_OK, STATUS_BAD_INPUT, STATUS_FALLBACK = 0, 1, 2
QP_TOLERANCE = GENERATED_TOLERANCE
SOLUTION_TOLERANCE = QP_TOLERANCE
"""The C step's acceptance of a solution: the backends' own rule, the tolerance asked."""
NX = 6

ALLOCATOR_INPUTS = ["R_B", "omega", "q", "p_B", "pdot_Ed", "s", "sdot_prev"]
ALLOCATOR_OUTPUTS = ["p_B_d", "p_E_D_d", "q_d", "sdot", "s_next", "status"]
CONTROLLER_INPUTS = [
    "t",
    "p_E",
    "p_O",
    "pdot_O",
    "R_B",
    "omega",
    "q",
    "p_B",
    "z_int",
    "eso",
    "s",
    "sdot_prev",
    "e0",
    "b",
    "c",
    "decay",
]
CONTROLLER_OUTPUTS = [
    "pdot_Ed",
    "p_B_d",
    "v_B_ff",
    "q_d",
    "z_int_next",
    "eso_next",
    "s_next",
    "sdot",
    "status",
]
MPC_INPUTS = ["R_B", "omega", "p_B", "p_E", "p_O", "s", "sdot_prev"]
MPC_OUTPUTS = ALLOCATOR_OUTPUTS
_SHAPES = {
    "R_B": (3, 3),
    "s": (6, 1),
    "sdot_prev": (6, 1),
    "t": (1, 1),
    "decay": (1, 1),
    "eso": (6, 1),
}


@dataclass(frozen=True)
class StepFunctions:
    """The generated pieces of a step and the model they are checked against.

    Attributes:
        qp: ``<name>_data``, inputs -> ``(H, g, lb, ub, bad, aux)``, and for a QP with rows
            (the MPC) also ``(l, u, free, free_ok)``: the rows' bounds, the unconstrained
            minimiser and whether it is the solution.
        fallback: ``<name>_fallback``, ``(H, g, lb, ub) -> x``.
        out: ``<name>_output``, ``(inputs, lb, ub, bad, aux, x, fallback) -> outputs``.
        model: ``<name>``: the whole step with CasADi's ``conic`` for the solver.
        rows: ``<name>_rows``, ``() -> A``, the constant row matrix (QPs with rows only).
        tables: the MPC's least-distance form (:class:`~casadi_am.allocation.mpc_qp.LdpTables`)
            where the step is generated for it (DAQP, equal weights within a part): ``qp``
            then gives ``(g, lb, ub, bad, aux, l, u, R)`` and the hand-written ``cam_mpc.c``
            does the rest in loops over the tables; only ``qp`` and ``out`` are generated.
    """

    qp: ca.Function
    fallback: ca.Function
    out: ca.Function
    model: ca.Function
    rows: ca.Function | None = None
    tables: LdpTables | None = None

    @property
    def pieces(self) -> tuple[ca.Function, ...]:
        """What goes into the generated C file."""
        if self.tables is not None:
            return self.qp, self.out
        return self.qp, self.fallback, self.out, *(f for f in (self.rows,) if f is not None)

    @property
    def n_ldp(self) -> int:
        """Rows of the least-distance form, 0 without one."""
        return 0 if self.tables is None else int(self.tables.C.shape[0])

    @property
    def n(self) -> int:
        """Variables of the QP."""
        return int(self.qp.size1_out("g"))

    @property
    def m(self) -> int:
        """Rows of the QP's ``A`` (0 for a box QP)."""
        return 0 if self.rows is None else int(self.rows.size1_out(0))


def _any_nonfinite(*xs: Expr) -> Expr:
    return sum(ca.mmin(finite_expr(ca.vec(x))) for x in xs) < len(xs)


def _bad_inputs(R_B: Expr, *xs: Expr) -> Expr:
    """1 where an input is not finite or ``R_B`` is not a rotation (:data:`ATTITUDE_TOLERANCE`;
    a non-finite ``R_B`` fails that comparison too)."""
    orthonormal = ca.mmax(ca.fabs(ca.mtimes(R_B.T, R_B) - ca.DM.eye(3))) <= ATTITUDE_TOLERANCE
    return ca.logic_or(_any_nonfinite(R_B, *xs), ca.logic_not(orthonormal))


def _symbols(names: list[str]) -> list[ca.SX]:
    return [ca.SX.sym(n, *_SHAPES.get(n, (3, 1))) for n in names]


class _Design:
    """The model, limits and weights a step is generated from (one place for both targets)."""

    def __init__(
        self,
        robot: AerialManipulator,
        limits: Limits,
        weights: AllocationWeights,
        dt: float,
        rotation_compensation: bool,
        centric: EffectorCentric,
    ) -> None:
        self.robot, self.limits, self.weights, self.dt = robot, limits, weights, dt
        self.rotation_compensation = rotation_compensation
        self.centric = centric
        centre = 0.5 * (limits.arm_lower + limits.arm_upper)
        self.home = np.concatenate([np.zeros(3), centre])
        self.q_home = robot.arm.ik(centre)

    def qp_data(
        self, R_B: Expr, omega: Expr, q: Expr, pdot_Ed: Expr, s: Expr, sdot_prev: Expr, bad: Expr
    ) -> tuple[Expr, ...]:
        """``(H, g, lb, ub, offset)``; where ``bad``, the data of a safe pose (hover, arm at
        home)."""
        safe = [
            ca.if_else(bad, ca.DM(v), x)
            for v, x in (
                (np.eye(3), R_B),
                (np.zeros(3), omega),
                (self.q_home, q),
                (np.zeros(3), pdot_Ed),
                (self.home, s),
                (np.zeros(6), sdot_prev),
            )
        ]
        R_c, w_c, q_c, v_c, s_c, p_c = safe
        H, g, lb, ub, _, offset = allocation_qp_expr(
            self.robot,
            self.limits,
            self.weights,
            self.dt,
            R_c,
            w_c,
            q_c,
            s_c,
            p_c,
            v_c,
            self.rotation_compensation,
        )
        return tuple(ca.densify(x) for x in (H, g, lb, ub, offset))

    def finish(
        self,
        s: Expr,
        lb: Expr,
        ub: Expr,
        bad: Expr,
        x: Expr,
        fallback: Expr,
        offset: Expr,
        p_B: Expr,
        R_B: Expr,
        omega: Expr,
    ) -> tuple[Expr, ...]:
        """``(p_B_d, p_E_D_d, q_d, sdot, s_next, status)`` from the QP's answer ``x``
        (``sdot = clip(x, lb, ub) + offset``): the reference update of
        :func:`~casadi_am.allocation.update.reference_update_expr`; where ``bad``, from the
        held state with the base taken at its reference."""
        sdot = ca.if_else(bad, ca.DM.zeros(6), ca.fmin(ca.fmax(x, lb), ub) + offset)
        s_hold = ca.if_else(_any_nonfinite(s), ca.DM(self.home), s)
        s_u = ca.if_else(bad, s_hold, s)
        p_u = ca.if_else(bad, s_hold[:3], p_B)
        R_u = ca.if_else(bad, ca.DM.eye(3), R_B)
        w_u = ca.if_else(bad, ca.DM.zeros(3), omega)
        s_next, p_B_d, _, _, arm_ref, q_d = reference_update_expr(
            self.robot, self.limits, self.centric, self.dt, s_u, sdot, p_u, R_u, w_u
        )
        status = ca.if_else(bad, STATUS_BAD_INPUT, ca.if_else(fallback, STATUS_FALLBACK, STATUS_OK))
        return p_B_d, arm_ref, q_d, sdot, s_next, status


_DATA_OUT = ["H", "g", "lb", "ub", "bad", "aux"]
_OUTPUT_EXTRA = ["lb", "ub", "bad", "aux", "x", "fallback"]


def _output_symbols(n_aux: int) -> list[ca.SX]:
    """The extra inputs of ``<name>_output``: ``lb, ub, bad, aux, x, fallback``."""
    sizes = {"lb": NX, "ub": NX, "bad": 1, "aux": n_aux, "x": NX, "fallback": 1}
    return [ca.SX.sym(n, sizes[n]) for n in _OUTPUT_EXTRA]


def _assemble(
    name: str,
    solver: str,
    syms: list[ca.SX],
    data: list[Expr],
    extra: list[ca.SX],
    outs: list[Expr],
    in_names: list[str],
    out_names: list[str],
) -> StepFunctions:
    """The three pieces, and the model: ``output(inputs, ..., conic(data(inputs)))`` with the
    C step's solution check (a failed check takes the fallback, status 2)."""
    qp = ca.Function(f"{name}_data", syms, data, in_names, _DATA_OUT)
    fallback = fallback_function(NX, f"{name}_fallback")
    out = ca.Function(
        f"{name}_output", [*syms, *extra], outs, [*in_names, *_OUTPUT_EXTRA], out_names
    )
    model = _model(name, solver, qp, fallback, out, out_names)
    return StepFunctions(qp, fallback, out, model)


def _model(
    name: str,
    solver: str,
    qp: ca.Function,
    fallback: ca.Function,
    out: ca.Function,
    out_names: list[str],
    A: np.ndarray | None = None,
    ldp: ca.Function | None = None,
) -> ca.Function:
    """The model of a step: ``out(inputs, ..., x)`` with ``x`` from CasADi's ``conic`` on
    ``qp``'s data and the C step's logic around it: a non-finite input skips the solve, the
    unconstrained minimiser is taken where ``qp`` flags it feasible (``free_ok``, QPs with
    rows ``A``), and a solution failing the check (bounds, rows, finite) takes the fallback,
    status 2."""
    in_names = qp.name_in()
    args = [ca.MX.sym(nm, qp.sparsity_in(i)) for i, nm in enumerate(in_names)]
    d = dict(zip(qp.name_out(), qp(*args), strict=True))
    H, g, lb, ub, bad = d["H"], d["g"], d["lb"], d["ub"], d["bad"]
    rows = None if A is None else (ca.DM(A), d["l"], d["u"])
    size = ca.mmax(ca.fabs(g))
    if ldp is not None:  # the C step's round-off allowance: its least-distance data's size
        _, fz, ldp_ok = ldp(args[in_names.index("R_B")], g)
        size = ca.if_else(ldp_ok, ca.fmax(size, ca.mmax(ca.fabs(fz))), size)
    _, solved, bad_x = checked_solve_expr(H, g, lb, ub, solver, QP_TOLERANCE, rows, fallback, size)
    failed = ca.logic_and(ca.logic_not(bad), bad_x)
    if "free_ok" in d:
        failed = ca.logic_and(failed, ca.logic_not(d["free_ok"]))
        solved = ca.if_else(d["free_ok"], d["free"], solved)
    x_used = ca.if_else(bad, ca.DM.zeros(H.size1()), solved)
    model_out = out(*args, lb, ub, bad, d["aux"], x_used, failed)
    return ca.Function(name, args, list(model_out), in_names, out_names)


def allocator_step_function(
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    dt: float,
    solver: str = "qrqp",
    name: str = "cam_allocator",
    rotation_compensation: bool = False,
    centric: EffectorCentric | None = None,
) -> StepFunctions:
    """``<prefix>_allocator`` (``name``): see the module docstring."""
    design = _Design(
        robot, limits, weights, dt, rotation_compensation, centric or EffectorCentric()
    )
    syms = _symbols(ALLOCATOR_INPUTS)
    R_B, omega, q, p_B, pdot_Ed, s, sdot_prev = syms
    bad = _bad_inputs(R_B, omega, q, p_B, pdot_Ed, s, sdot_prev)
    H, g, lb, ub, offset = design.qp_data(R_B, omega, q, pdot_Ed, s, sdot_prev, bad)
    extra = _output_symbols(NX)
    lb_, ub_, bad_, aux_, x_, fb_ = extra
    outs = design.finish(s, lb_, ub_, bad_, x_, fb_, aux_, p_B, R_B, omega)
    return _assemble(
        name,
        solver,
        syms,
        [H, g, lb, ub, bad, offset],
        extra,
        list(outs),
        ALLOCATOR_INPUTS,
        ALLOCATOR_OUTPUTS,
    )


def controller_step_function(
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    gains: TrackingGains,
    dt: float,
    solver: str = "qrqp",
    name: str = "cam_controller",
    rotation_compensation: bool = False,
    centric: EffectorCentric | None = None,
) -> StepFunctions:
    """``<prefix>_controller`` (``name``): see the module docstring."""
    design = _Design(
        robot, limits, weights, dt, rotation_compensation, centric or EffectorCentric()
    )
    syms = _symbols(CONTROLLER_INPUTS)
    v = dict(zip(CONTROLLER_INPUTS, syms, strict=True))
    law_names = ["t", "p_E", "p_O", "pdot_O", "z_int", "e0", "b", "c", "decay", "eso"]
    bad_law = _any_nonfinite(*(v[n] for n in law_names))
    safe = {
        n: ca.if_else(bad_law, 1.0 if n == "decay" else ca.DM.zeros(v[n].shape), v[n])
        for n in law_names
    }
    law = preset_law_function()
    v_sat = ca.DM(anti_windup_speed(gains, limits.base_velocity))
    l_o = ca.DM(observer_gains(gains.observer_bandwidth, dt))
    pdot_Ed, z_next, _, _, _, eso_next, _ = law(
        *(safe[n] for n in law_names[:-1]), ca.DM(gains.Lambda), ca.DM(gains.K), dt, v_sat,
        safe["eso"], l_o,
    )  # fmt: skip
    pdot_Ed = ca.if_else(bad_law, ca.DM.zeros(3), pdot_Ed)
    R_B, omega, q, p_B, s, sdot_prev = (
        v[n] for n in ("R_B", "omega", "q", "p_B", "s", "sdot_prev")
    )
    bad = ca.logic_or(bad_law, _bad_inputs(R_B, omega, q, p_B, pdot_Ed, s, sdot_prev))
    H, g, lb, ub, offset = design.qp_data(R_B, omega, q, pdot_Ed, s, sdot_prev, bad)
    z_hold = ca.if_else(_any_nonfinite(v["z_int"]), ca.DM.zeros(3), v["z_int"])
    eso_hold = ca.if_else(_any_nonfinite(v["eso"]), ca.DM.zeros(6), v["eso"])
    aux = ca.vertcat(
        pdot_Ed,
        ca.if_else(bad_law, z_hold, z_next),
        ca.if_else(bad_law, eso_hold, eso_next),
        offset,
    )
    extra = _output_symbols(12 + NX)
    lb_, ub_, bad_, aux_, x_, fb_ = extra
    p_B_d, _, q_d, sdot, s_next, status = design.finish(
        s, lb_, ub_, bad_, x_, fb_, aux_[12:], p_B, R_B, omega
    )
    z_int_next = aux_[3:6]
    if gains.anchor_share.any():  # the anchor's share, as the Python controller gives it up
        unwound = anchor_unwind_function()(
            z_int_next, ca.DM(gains.K), ca.DM(gains.anchor_share), s[:3], sdot[:3], p_B_d, dt
        )
        z_int_next = ca.if_else(bad_, z_int_next, unwound)  # held references: nothing anchored
    return _assemble(
        name,
        solver,
        syms,
        [H, g, lb, ub, bad, aux],
        extra,
        [aux_[:3], p_B_d, sdot[:3], q_d, z_int_next, aux_[6:12], s_next, sdot, status],
        CONTROLLER_INPUTS,
        CONTROLLER_OUTPUTS,
    )


def mpc_step_function(
    robot: AerialManipulator,
    limits: Limits,
    weights: AllocationWeights,
    dt: float,
    horizon: int,
    tracking_weight: float,
    solver: str = "daqp",
    name: str = "cam_mpc",
    centric: EffectorCentric | None = None,
) -> StepFunctions:
    """``<prefix>_mpc`` (``name``): see the module docstring. The QP data are
    :func:`~casadi_am.allocation.mpc_qp.mpc_qp_function`'s (an MX Function: its Hessian is a
    Kronecker product, generated as a loop), so the pieces are MX Functions."""
    design = _Design(robot, limits, weights, dt, False, centric or EffectorCentric())
    allocator = ReferenceAllocator(robot, limits, weights, dt, centric=design.centric)
    settings = MpcSettings(horizon=horizon, tracking_weight=tracking_weight)
    qp_fn = mpc_qp_function(allocator, settings)
    A = mpc_rows(allocator, settings)
    n = A.shape[1]
    syms = [ca.MX.sym(nm, *_SHAPES.get(nm, (3, 1))) for nm in MPC_INPUTS]
    v = dict(zip(MPC_INPUTS, syms, strict=True))
    bad = _bad_inputs(v["R_B"], *(x for nm, x in v.items() if nm != "R_B"))
    # Where an input is not finite, the data of a safe pose (hover, at the target, at home).
    R_c = ca.if_else(bad, ca.DM.eye(3), v["R_B"])
    e_c = ca.if_else(bad, ca.DM.zeros(3), v["p_E"] - v["p_O"])
    s_c = ca.if_else(bad, ca.DM(design.home), v["s"])
    p_c = ca.if_else(bad, ca.DM.zeros(6), v["sdot_prev"])
    H, g, lb, ub, l_rows, u_rows, _, free, free_ok = qp_fn(R_c, e_c, s_c, p_c)
    aux = ca.MX(ca.DM.zeros(1))  # nothing besides the solution (one entry: C has no empty arrays)
    data = [H, g, lb, ub, bad, aux, l_rows, u_rows, free, ca.logic_and(free_ok, 1 - bad)]
    data_names = [*_DATA_OUT, "l", "u", "free", "free_ok"]
    qp = ca.Function(f"{name}_data", syms, data, MPC_INPUTS, data_names)
    # An MX constant: generated as one static array and a copy. As SX it is one statement
    # per entry (6840 at N = 10), which took gcc 30 s at -O3 for nothing.
    rows = ca.Function(f"{name}_rows", [], [ca.MX(ca.DM(A))], [], ["A"])
    fallback = fallback_function(n, f"{name}_fallback")
    lb_, ub_, x_ = ca.MX.sym("lb", n), ca.MX.sym("ub", n), ca.MX.sym("x", n)
    bad_, aux_, fb_ = ca.MX.sym("bad"), ca.MX.sym("aux"), ca.MX.sym("fallback")
    outs = design.finish(
        v["s"],
        lb_[:NX],
        ub_[:NX],
        bad_,
        x_[:NX],
        fb_,
        ca.DM.zeros(NX),
        v["p_B"],
        v["R_B"],
        v["omega"],
    )
    out = ca.Function(
        f"{name}_output",
        [*syms, lb_, ub_, bad_, aux_, x_, fb_],
        list(outs),
        [*MPC_INPUTS, *_OUTPUT_EXTRA],
        MPC_OUTPUTS,
    )
    tables = ldp_tables(allocator, settings) if solver == "daqp" else None
    forms = mpc_ldp_functions(allocator, settings, tables) if tables is not None else None
    model = _model(name, solver, qp, fallback, out, MPC_OUTPUTS, A, forms and forms[0])
    if tables is None:
        return StepFunctions(qp, fallback, out, model, rows)
    # The least-distance form's C step (cam_mpc.c) builds the rows, P'g, P z, the minimiser,
    # the row products and the fallback from the tables in loops: its data are the cost's
    # gradient, the bounds, and the attitude the closed forms use (R = R_B R_D^B, made a
    # rotation), expanded to straight-line code (a small work array: no constant copied in).
    cost = mpc_qp_function(allocator, settings, hessian=False)(R_c, e_c, s_c, p_c)
    g_, lb_q, ub_q, l_q, u_q = cost[:5]
    R_used = closed_form_rotation(design.robot, R_c)
    data_c = [g_, lb_q, ub_q, bad, aux, l_q, u_q, R_used]
    qp_c = ca.Function(f"{name}_data", syms, data_c, MPC_INPUTS, [*data_names[1:8], "R"]).expand()
    return StepFunctions(qp_c, fallback, out, model, rows, tables=tables)


__all__ = [
    "ALLOCATOR_INPUTS",
    "ALLOCATOR_OUTPUTS",
    "ATTITUDE_TOLERANCE",
    "CONTROLLER_INPUTS",
    "CONTROLLER_OUTPUTS",
    "MPC_INPUTS",
    "MPC_OUTPUTS",
    "NX",
    "QP_TOLERANCE",
    "SOLUTION_TOLERANCE",
    "SOLVERS",
    "STATUS_BAD_INPUT",
    "STATUS_FALLBACK",
    "STATUS_OK",
    "StepFunctions",
    "allocator_step_function",
    "conic_solver",
    "controller_step_function",
    "mpc_step_function",
]
