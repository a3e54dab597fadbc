r"""The error-based MPC baseline's QP over its horizon, built with CasADi alone (no acados).

Building the QP is kept apart from solving it (:class:`~casadi_am.controllers.mpc.MpcController`
solves it in Python; :mod:`casadi_am.native.steps` composes it into the generated C step).

Decision ``X = [sdot_0; ...; sdot_{N-1}]`` (6N). Model: ``s_{k+1} = s_k + dt sdot_k`` and, with
the attitude held over the horizon, ``e_{k+1} = e_k + dt J sdot_k`` from the measured error
``e_0`` (``J = [I, R_B R_D^B]`` from the symbolic chain). Cost
``0.5 sum_k [ q ||e_{k+1}||^2 + sdot_k' W sdot_k + w_c ||sdot_a,k + k_c (s_a,k - p_c)||^2 ]``
with the allocator's ``W`` and centring terms. Hard constraints, the same limits as the
allocator's: position, approached as the allocator approaches it, ``s_{k+1} - s_k <= r (s_max
- s_k)`` and ``>= r (s_min - s_k)`` with ``r = dt / max(dt, T_a)`` per axis (``T_a`` the
limits' approach time; ``r = 1`` is ``s_min <= s_{k+1} <= s_max``), velocity ``|sdot_k| <=
v_max``, acceleration ``|sdot_k - sdot_{k-1}| <= a_max dt`` (``sdot_{-1}`` the previous
command).

Feasibility by construction: the constraints are separable per axis, and on each axis the
maximum-braking plan (the speed driven towards zero at ``a_max``) meets the velocity and
acceleration limits. Where that plan itself breaks a position row (moving fast towards a
limit), the position bound of that stage is widened just enough to contain it: position
safety first, as the allocator does, and a solver never sees an infeasible QP. The step
reports it (``resolved``). With ``N = 1``, ``q = 1/dt^2`` and the allocator's weights, the QP is
the allocator's fed by CLIK with ``K_p = 1/dt`` (checked by a test).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..backends.registry import DEFAULT_BACKEND
from ..exceptions import ConfigurationError
from ..model._trig import Expr
from ..model.chain import AerialManipulator
from .allocator import ReferenceAllocator


@dataclass(frozen=True)
class MpcSettings:
    """Settings of the error-based MPC.

    Attributes:
        horizon: number of stages ``N``.
        tracking_weight: ``q`` [1/s^2], the weight of ``||e||^2`` per stage.
        backend: QP backend, any name of the registry. DAQP by default: on these QPs (60
            variables, 114 rows at N = 10) OSQP needs 500 to 1800 iterations (9 to 70 ms a
            step) where DAQP needs about 70 (0.2 to 0.6 ms), measured on the static-point
            task; OSQP remains available by name.
        tolerance: solver tolerance. 1e-6 (qpbenchmark's "mid"): OSQP's ADMM needs thousands
            of iterations to reach the allocator's 1e-10 on this larger, ill-conditioned QP,
            and polishing recovers the exact active set anyway.
        unconstrained_check: before calling the backend, test the QP's unconstrained
            minimiser (closed form, see :func:`mpc_cost_function`): where it meets every
            bound and row it is the QP's solution (zero multipliers satisfy the KKT
            conditions), and the backend is not called (``Solution.status`` says so). In
            closed loop most periods are of this kind (74 % on static-point), and DAQP's
            set-up of the dense ``6N``-variable QP is most of the MPC's time. ``False``
            hands every QP to the backend (to compare backends on the MPC).
    """

    horizon: int = 10
    tracking_weight: float = 0.03
    backend: str = DEFAULT_BACKEND
    tolerance: float = 1e-6
    unconstrained_check: bool = True

    def __post_init__(self) -> None:
        if self.horizon < 1 or self.tracking_weight <= 0:
            raise ConfigurationError(
                f"MPC horizon = {self.horizon}, tracking_weight = {self.tracking_weight}: "
                "the horizon must be >= 1 and the weight positive"
            )


FREE_ORTHONORMALITY = 1e-9
"""Largest ``|R'R - I|`` entry of the measured attitude's Delta-frame rotation at which the
closed-form unconstrained minimiser is used (it assumes an orthonormal ``R``)."""


def _axis_factor(w: Any, H_0: np.ndarray) -> np.ndarray | None:
    """The 2N x 2N ``M`` with ``H_0 = kron(M, I_3)`` (the x axis's Hessian; stages and parts
    interleaved as the variables are), or ``None`` where the weights make the axes differ."""
    M = H_0[0::3, 0::3]
    if np.ptp(w.base) == 0 and np.ptp(w.arm) == 0 and np.allclose(H_0, np.kron(M, np.eye(3))):
        return M
    return None


def _rotated_hessian(allocator: ReferenceAllocator, settings: MpcSettings) -> np.ndarray:
    """``H_0``: the MPC's Hessian where ``R = R_B R_D^B = I`` (``H = (I_N (x) U)' H_0 (I_N (x)
    U)`` at any attitude, see :func:`mpc_cost_function`)."""
    R_B = allocator.robot.R_D_B.T  # R = R_B R_D^B = I
    H = mpc_cost_function(allocator, settings)(R_B, np.zeros(3), np.zeros(6))[0]
    return np.array(H)


@dataclass(frozen=True)
class LdpTables:
    """The constant data of the MPC's least-distance form (:func:`mpc_ldp_functions`), for a
    step that builds it in loops (the generated C step) instead of one expression.

    With ``z`` in stage-part-major, axis-minor order (entry ``3 j + b``: stage-part ``j`` =
    ``2 k + part``, axis ``b``), row ``r`` of ``[A; I] P`` acts on one component ``comp[r]``
    (``3 part + axis``) of ``x`` and reads ``C[r, j]`` at ``3 j + axis`` for a base row, and
    ``R'[axis, b] C[r, j]`` at every ``3 j + b`` for an arm row (``R = R_B R_D^B``).

    Attributes:
        L: (2N, 2N) ``L'^{-1}`` (upper triangular), ``M = L L'`` the x axis's Hessian
            factor: ``P' g`` is the 3 x 2N layout of ``g`` (stage ``k``'s base part column
            ``2k``, its arm part times ``R`` column ``2k + 1``) times this matrix, ``P z`` the
            3 x 2N layout of ``z`` times its transpose, the arm parts then times ``R'``.
        C: (12N - 6 + 6N, 2N) each row's coefficients over the stage-parts.
        comp: (12N - 6 + 6N,) the component each row acts on.
        norms: (12N - 6 + 6N,) each row's Euclidean norm, ``|C[r]|``, at every attitude: an
            arm row's entries ``R'[axis, b] C[r, j]`` have the norm of ``C[r]`` for a rotation
            ``R``. A solver that normalises its rows (DAQP) can take them normalised once.
        rate: (6,) the position rows' approach rate :func:`position_rate`.
        dt: control period [s].
        horizon: ``N``.
    """

    L: np.ndarray
    C: np.ndarray
    comp: np.ndarray
    norms: np.ndarray
    rate: np.ndarray
    dt: float
    horizon: int


def ldp_tables(allocator: ReferenceAllocator, settings: MpcSettings) -> LdpTables | None:
    """:class:`LdpTables` of the MPC's QP, or ``None`` where the weights differ within a part
    (no constant ``H_0``)."""
    N = settings.horizon
    M = _axis_factor(allocator.weights, _rotated_hessian(allocator, settings))
    if M is None:
        return None
    # M = L L' (Cholesky), so H_0 = kron(L', I_3)' kron(L', I_3) and R_0^{-1} = kron(L'^-1, I_3).
    L_inv_t = np.linalg.inv(np.linalg.cholesky(M).T)
    rows = np.vstack([mpc_rows(allocator, settings), np.eye(6 * N)])
    # Every row of [A; I] acts on one component (part p, axis a) of x: its entries in z are
    # C[r, i] for z's axis a (a base row: constant) or R'[a, b] C[r, i] for every axis b (an
    # arm row), with C = rows' part-p columns times L'^-1's part-p rows.
    comp = np.argmax(rows != 0, axis=1) % 6  # the component each row acts on
    assert all(set(np.flatnonzero(row) % 6) == {c} for row, c in zip(rows, comp, strict=True))
    C = np.stack([rows[r, c::6] @ L_inv_t[c // 3 :: 2, :] for r, c in enumerate(comp)])
    rate = position_rate(allocator)
    norms = np.linalg.norm(C, axis=1)
    return LdpTables(L_inv_t, C, comp.astype(int), norms, rate, float(allocator.dt), N)


def orthonormal_attitude(R_B: Any) -> Any:
    """``R_B`` where it is orthonormal to :data:`FREE_ORTHONORMALITY`, else its nearest
    rotation by two Newton-Schulz steps ``R <- R (3 I - R'R) / 2`` (quadratic: an attitude
    the steps accept, ``|R'R - I| <= 1e-4``, comes out orthonormal to rounding), symbolic.
    The MPC's closed forms (its minimiser, its least-distance form) hold for a rotation; a
    float32 quaternion's matrix is one to 1e-7 only. An orthonormal ``R_B`` is used as it is,
    to the bit."""
    R = R_B
    for _ in range(2):
        R = 0.5 * ca.mtimes(R, 3.0 * ca.DM.eye(3) - ca.mtimes(R.T, R))
    exact = ca.mmax(ca.fabs(ca.mtimes(R_B.T, R_B) - ca.DM.eye(3))) <= FREE_ORTHONORMALITY
    return ca.if_else(exact, R_B, R)


def closed_form_rotation(robot: AerialManipulator, R_B: Any) -> Any:
    """``R = R_B R_D^B`` (3 x 3), the arm's rotation into the inertial frame that the MPC's
    closed forms use: the arm block of the Jacobian at :func:`orthonormal_attitude`'s
    ``R_B``, symbolic."""
    return robot.jacobian_function(orthonormal_attitude(R_B))[:, 3:]


def mpc_ldp_functions(
    allocator: ReferenceAllocator, settings: MpcSettings, tables: LdpTables | None = None
) -> tuple[ca.Function, ca.Function] | None:
    r"""The MPC's QP as a least-distance problem, for a solver that factorises its Hessian
    per call (DAQP: its Cholesky and inverse of the 6N x 6N ``H`` and the product ``A R^{-1}``
    are 1 ms of the 1.2 ms a constrained N = 20 solve takes, measured): with ``y = (I_N (x)
    U) x`` the Hessian is the constant ``H_0 = kron(M, I_3) = R_0' R_0``, and with ``z = R_0
    y`` it is the identity. ``x = P z`` with ``P = (I_N (x) U)' R_0^{-1}`` (a constant matrix
    and the attitude's 3 x 3 blocks: no factorisation per period), the cost ``z'z / 2 +
    (P' g)' z``, every row and bound of ``x`` a row of ``[A; I] P`` (:class:`LdpTables`).

    Returns ``(mpc_ldp, mpc_ldp_x)``, ``mpc_ldp(R_B, g) -> (Mt, fz, ok)``: ``Mt = ([A; I]
    P)'`` (6N x (18N - 6), sparse: its structural zeros are the same at every attitude),
    ``fz = P' g``, ``ok`` 1 where ``R`` is orthonormal to :data:`FREE_ORTHONORMALITY` after
    :func:`orthonormal_attitude` (always, for an attitude the steps accept);
    ``mpc_ldp_x(R_B, z) -> x``. ``None`` where the weights differ within a part.
    ``tables``: :func:`ldp_tables`' for these, where the caller has them already.
    """
    tables = tables or ldp_tables(allocator, settings)
    if tables is None:
        return None
    N, C, comp, n_z = tables.horizon, tables.C, tables.comp, 6 * tables.horizon
    n_rows = C.shape[0]
    const = np.zeros((n_rows, n_z))
    scaled = np.zeros((3, 3, n_rows, n_z))
    for r, c in enumerate(comp):
        part, axis = divmod(int(c), 3)
        if part == 0:
            const[r, axis::3] = C[r]
        else:
            for b in range(3):
                scaled[axis, b, r, b::3] = C[r]
    R_B, g, z = ca.MX.sym("R_B", 3, 3), ca.MX.sym("g", n_z), ca.MX.sym("z", n_z)
    R = closed_form_rotation(allocator.robot, R_B)
    # vec(Mt) = S [1; vec(R')]: S's first column the constant entries, column 1 + (a, b) the
    # ones scaled by R'[a, b]; one sparse product writes the whole matrix.
    S = np.stack(
        [const.T.ravel(order="F")]
        + [scaled[a, b].T.ravel(order="F") for b in range(3) for a in range(3)],
        axis=1,
    )
    Mt = ca.reshape(ca.mtimes(ca.sparsify(ca.DM(S)), ca.vertcat(1, ca.vec(R.T))), n_z, n_rows)
    # P = (I (x) U)' kron(L'^-1, I_3) in the 3 x 2N layout of the axes: P' g rotates the
    # arm parts of g by R and multiplies by L'^-1 from the right; P z the other way round.
    L_dm = ca.DM(tables.L)

    def rotate(v: Any, Q: Any) -> Any:
        """The 3 x 2N layout of ``v`` (6N), its arm parts multiplied by ``Q``."""
        V = ca.reshape(v, 6, N)
        return ca.reshape(ca.vertcat(V[:3, :], ca.mtimes(Q, V[3:, :])), 3, 2 * N)

    fz = ca.vec(ca.mtimes(rotate(g, R), L_dm))
    Y = ca.reshape(ca.mtimes(ca.reshape(z, 3, 2 * N), L_dm.T), 6, N)
    x = ca.vec(ca.vertcat(Y[:3, :], ca.mtimes(R.T, Y[3:, :])))
    ok = ca.mmax(ca.fabs(ca.mtimes(R.T, R) - ca.DM.eye(3))) <= FREE_ORTHONORMALITY
    ldp = ca.Function("mpc_ldp", [R_B, g], [Mt, fz, ok], ["R_B", "g"], ["Mt", "fz", "ok"])
    back = ca.Function("mpc_ldp_x", [R_B, z], [x], ["R_B", "z"], ["x"])
    return ldp, back


def mpc_cost_function(
    allocator: ReferenceAllocator, settings: MpcSettings, hessian: bool = True
) -> ca.Function:
    r"""``mpc_cost(R_B[3x3], e0[3] m, s0[6] m) -> (H[6N x 6N], g[6N], free[6N])``, the MPC's
    cost and its unconstrained minimiser ``free = -H^{-1} g`` (an MX Function); without
    ``H`` where ``hessian`` is false (``g`` and ``free`` need no ``H``: a caller that needs
    ``H`` only some periods saves its 36N^2 entries the others).

    Built in its structured form rather than by differentiating the summed cost: with the
    error after stage ``k`` equal to ``e0 + dt J sum_{j<=k} sdot_j``, the tracking part's
    Hessian block ``(i, j)`` is ``q dt^2 (N - max(i, j)) J'J`` and its gradient block ``j``
    at ``X = 0`` is ``q dt (N - j) J' e0`` (stages counted from 0); the effort and centring
    parts are constant in ``H`` and affine in ``s0`` in ``g``, computed once. The
    straight-line expansion of the same Hessian is 14 400 entries at ``N = 20`` and slow to
    compile and to evaluate; this form is a Kronecker product of a constant matrix and the
    6x6 ``J'J`` (equal to the expansion to rounding: tested).

    The minimiser needs no factorisation per period: ``J = [I, R] = [I, I] U`` with ``U =
    blkdiag(I, R)`` orthogonal (``R = R_B R_D^B``), so ``J'J = U' [[I, I], [I, I]] U``; when
    the effort weights are equal within the base and within the arm (the default), the
    effort and centring parts commute with ``I_N (x) U`` too, hence ``H = (I_N (x) U)' H_0 (I_N
    (x) U)`` with ``H_0`` constant and ``free = -(I_N (x) U)' H_0^{-1} (I_N (x) U) g``, a
    constant matrix times a rotated vector (the attitude :func:`orthonormal_attitude`'s). With
    unequal weights, or an attitude still not a rotation, ``free`` is NaN (the MPC then
    calls its backend).
    """
    robot, dt, N = allocator.robot, allocator.dt, settings.horizon
    w = allocator.weights
    R_B = ca.SX.sym("R_B", 3, 3)
    e0, s0 = ca.SX.sym("e0", 3), ca.SX.sym("s0", 6)
    X = ca.SX.sym("X", 6 * N)
    W = ca.DM(w.W)
    centre = ca.DM(0.5 * (allocator.limits.arm_lower + allocator.limits.arm_upper))
    # The constant parts: effort and centring (no J, so small and evaluated numerically).
    cost: Expr = 0
    s = s0
    for k in range(N):
        x = X[6 * k : 6 * k + 6]
        cost += ca.sum1(W * x**2)
        if w.center > 0:
            cost += w.center * ca.sumsqr(x[3:] + w.center_gain * (s[3:] - centre))
        s = s + dt * x
    H_c, g_c = ca.hessian(0.5 * cost, X)
    g_c = ca.substitute(g_c, X, ca.DM.zeros(6 * N))
    G_s = ca.evalf(ca.jacobian(g_c, s0))
    g_0 = ca.evalf(ca.substitute(g_c, s0, ca.DM.zeros(6)))
    # The tracking part, q sum_k ||e_{k+1}||^2 / 2: J'J and J'e0 in SX, the Kronecker
    # products in MX (CasADi generates those as a loop, not as 14 400 statements).
    J = robot.jacobian_function(R_B)
    products = ca.Function(
        "mpc_jacobian_products",
        [R_B, e0],
        [ca.mtimes(J.T, J), ca.mtimes(J.T, e0), J[:, 3:]],
    )
    R_m, e0_m, s0_m = ca.MX.sym("R_B", 3, 3), ca.MX.sym("e0", 3), ca.MX.sym("s0", 6)
    JtJ, Jte0, R = products(orthonormal_attitude(R_m), e0_m)
    stage = np.arange(N)
    later = N - np.maximum.outer(stage, stage)  # stages k >= max(i, j)
    q = settings.tracking_weight
    H_const = np.array(ca.evalf(H_c))
    H = ca.DM(H_const) + ca.kron(ca.DM(q * dt**2 * later), JtJ)
    g = ca.mtimes(G_s, s0_m) + g_0 + ca.kron(ca.DM(q * dt * (N - stage)), Jte0)
    H_0 = H_const + np.kron(q * dt**2 * later, np.kron(np.ones((2, 2)), np.eye(3)))
    # With equal weights per part, H_0 is kron(M, I_3) (axes x, y, z alike) for the 2N x 2N
    # M of the x axis, so H_0^{-1} v is a 3 x 2N by 2N x 2N product.
    M = _axis_factor(w, H_0)
    if M is not None:
        G = ca.reshape(g, 6, N)
        Gy = ca.reshape(ca.vertcat(G[:3, :], ca.mtimes(R, G[3:, :])), 3, 2 * N)
        V = ca.reshape(ca.mtimes(Gy, ca.DM(np.linalg.inv(M))), 6, N)
        free = -ca.vec(ca.vertcat(V[:3, :], ca.mtimes(R.T, V[3:, :])))
        # The closed form holds for an orthonormal R only.
        orthonormal = ca.mmax(ca.fabs(ca.mtimes(R.T, R) - ca.DM.eye(3))) <= FREE_ORTHONORMALITY
        free = ca.if_else(orthonormal, free, ca.DM.nan(6 * N))
    else:
        free = ca.MX(ca.DM.nan(6 * N))
    outs, names = [ca.densify(H), ca.densify(g), free], ["H", "g", "free"]
    if not hessian:
        outs, names = outs[1:], names[1:]
    return ca.Function("mpc_cost", [R_m, e0_m, s0_m], outs, ["R_B", "e0", "s0"], names)


def mpc_rows(allocator: ReferenceAllocator, settings: MpcSettings) -> np.ndarray:
    """(12N - 6, 6N) the MPC's constant row matrix ``A``: the position rows of each stage,
    ``dt x_k + r dt sum_{j<k} x_j`` (``r = 1``: ``s_{k+1} - s_0``), then the acceleration rows
    ``x_k - x_{k-1}``, ``k = 1..N-1``."""
    N, dt, eye = settings.horizon, allocator.dt, np.eye(6)
    pos = np.kron(np.eye(N), eye * dt) + np.kron(
        np.tril(np.ones((N, N)), -1), np.diag(position_rate(allocator)) * dt
    )
    acc = np.kron(np.eye(N - 1, N) * -1 + np.eye(N - 1, N, 1), eye) if N > 1 else np.zeros((0, 6))
    return np.vstack([pos, acc])


def position_rate(allocator: ReferenceAllocator) -> np.ndarray:
    """(6,) ``r = dt / max(dt, T_a)``: the share of the distance to a position limit a stage
    may close (module docstring)."""
    rate: np.ndarray = allocator.dt / np.maximum(allocator.dt, allocator.limits.approach_time)
    return rate


def mpc_qp_function(
    allocator: ReferenceAllocator, settings: MpcSettings, hessian: bool = True
) -> ca.Function:
    """``mpc_qp(R_B[3x3], e0[3] m, s0[6] m, prev[6] m/s) -> (H, g, lb, ub, l, u, relaxed,
    free, free_ok)``: the MPC's whole QP for a period but its constant row matrix ``A``
    (:func:`mpc_rows`): the cost (:func:`mpc_cost_function`), the velocity and first-move
    acceleration bounds, and the position and acceleration rows, the position bounds of each
    stage widened to contain the maximum-braking plan (module docstring); ``relaxed`` (6)
    flags the axes widened; ``free`` is the unconstrained minimiser and ``free_ok`` 1 where
    it meets every bound and row exactly (then it is the QP's solution). Without ``H`` where
    ``hessian`` is false (see :func:`mpc_cost_function`)."""
    N, dt, lim = settings.horizon, allocator.dt, allocator.limits
    s0, prev = ca.SX.sym("s0", 6), ca.SX.sym("prev", 6)
    v, a = ca.DM(lim.v_max), ca.DM(lim.a_max * dt)
    rate, s_min, s_max = ca.DM(position_rate(allocator)), ca.DM(lim.s_min), ca.DM(lim.s_max)
    # The first move within one period's acceleration of the previous command, and always
    # within the velocity limit: where the two do not meet (a previous command outside the
    # box by more than a), the velocity limit wins, as in the allocator's box, and the move
    # collapses onto the limit nearest to it (the bounds never cross).
    lb = ca.vertcat(ca.fmin(ca.fmax(prev - a, -v), v), *([-v] * (N - 1)))
    ub = ca.vertcat(ca.fmax(ca.fmin(prev + a, v), -v), *([v] * (N - 1)))
    # Braking, each stage's speed drops by a towards 0 and is held within v:
    # |vel_k| = max(0, min(|prev| - k a, v - (k - 1) a)), k = 1..N, in closed form.
    lo, hi, relaxed = [], [], ca.SX.zeros(6)
    pos = s0
    for k in range(1, N + 1):
        vel = ca.sign(prev) * ca.fmax(0.0, ca.fmin(ca.fabs(prev) - k * a, v - (k - 1) * a))
        reach = pos + dt * vel / rate
        p_lo, p_hi = ca.fmin(s_min, reach), ca.fmax(s_max, reach)
        relaxed = ca.fmax(relaxed, ca.logic_or(p_lo < s_min, p_hi > s_max))
        lo.append(rate * (p_lo - s0))
        hi.append(rate * (p_hi - s0))
        pos = pos + dt * vel
    l_rows = ca.vertcat(*lo, *([-a] * (N - 1)))
    u_rows = ca.vertcat(*hi, *([a] * (N - 1)))
    bounds = ca.Function(
        "mpc_bounds",
        [s0, prev],
        [lb, ub, l_rows, u_rows, relaxed],
        ["s0", "prev"],
        ["lb", "ub", "l", "u", "relaxed"],
    )
    R_B, e0 = ca.MX.sym("R_B", 3, 3), ca.MX.sym("e0", 3)
    s0_m, prev_m = ca.MX.sym("s0", 6), ca.MX.sym("prev", 6)
    cost = mpc_cost_function(allocator, settings, hessian)(R_B, e0, s0_m)
    if hessian:
        H, g, free = cost
        head, names = [H], ["H"]
    else:
        g, free = cost
        head, names = [], []
    lb_m, ub_m, l_m, u_m, relaxed_m = bounds(s0_m, prev_m)
    rows = ca.mtimes(ca.sparsify(ca.DM(mpc_rows(allocator, settings))), free)
    # NaN (unequal weights, a non-orthonormal attitude) fails every comparison.
    free_ok = ca.logic_and(
        ca.logic_and(ca.mmin(free - lb_m) >= 0, ca.mmin(ub_m - free) >= 0),
        ca.logic_and(ca.mmin(rows - l_m) >= 0, ca.mmin(u_m - rows) >= 0),
    )
    outs = [*head, g, lb_m, ub_m, l_m, u_m, relaxed_m, free, free_ok]
    names += ["g", "lb", "ub", "l", "u", "relaxed", "free", "free_ok"]
    return ca.Function("mpc_qp", [R_B, e0, s0_m, prev_m], outs, ["R_B", "e0", "s0", "prev"], names)


__all__ = [
    "FREE_ORTHONORMALITY",
    "LdpTables",
    "MpcSettings",
    "closed_form_rotation",
    "ldp_tables",
    "mpc_cost_function",
    "mpc_ldp_functions",
    "mpc_qp_function",
    "mpc_rows",
    "orthonormal_attitude",
    "position_rate",
]
