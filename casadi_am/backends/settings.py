"""One tolerance for every backend, mapped onto each solver's own parameter names.

This is the only place that knows the solvers' option names. Presets follow qpbenchmark:
``low`` 1e-3, ``mid`` 1e-6, ``high`` 1e-9. The default (1e-10) lets every backend reach a KKT
residual of at most 1e-6 on the allocation QPs and agree with an exact reference within 1e-6:
the QP is flat along the null space of ``[I, R]`` (curvature ``W``, about 1e-3), which
amplifies the interior-point solvers' residual about a thousandfold in ``x``, so 1e-9 left
PIQP and Clarabel at 2-4e-6 from the reference. OSQP's own defaults stop near 1e-3, so its
accuracy is raised and solution polishing turned on.

The tolerance is absolute, as the acceptance check of ``bench-qp`` (primal and dual
residuals and duality gap, :mod:`casadi_am.backends.kkt`): every relative part of a solver's
stopping rule is set to 0 (OSQP's ``eps_rel``, Clarabel's ``tol_gap_rel``, ProxQP's and
PIQP's), so that what the solver is asked to reach is what it is judged by.

Every backend is bounded by deterministic limits, so that a solve's answer is a function of
its inputs and never of the machine's load: an iteration cap (``max_iter``, or the solver's
own cap where it is lower: ProxQP 100 outer iterations, Clarabel 200, PIQP 250, qrqp
1000), HiGHS's QP iteration limit,
qpOASES's working-set recalculations, or the method itself (quadprog, a dual active-set
method, finishes in a bounded number of steps on these small QPs). No wall-clock limit is
set by default: a solve that was descheduled by another process gives the same answer, only
later.

:attr:`SolverSettings.deadline` is the explicit option for whoever wants to emulate a
real-time budget (``--deadline-ms``): it is passed as the solver's own time limit where it
has one (OSQP, Clarabel, DAQP, HiGHS, and through CasADi qpOASES), a solver stopped by it
reports no solution (the allocator takes its fallback), and every call that took at least
the deadline is counted as a miss (:attr:`Solution.deadline_missed`), whatever the solver.
With a deadline, results depend on the machine's load: the runs report their misses. The
others take no time limit (ProxQP, PIQP, qrqp, CasADi's OSQP 0.6 and DAQP, whose interfaces
have none, and CasADi's HiGHS, whose one HiGHS object's clock adds up over calls): their
misses are counted, not prevented. Generated C steps take no wall-clock limit (a
microcontroller may have no clock); their solvers' iteration caps bound them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..exceptions import ConfigurationError

PRESETS = {"low": 1e-3, "mid": 1e-6, "high": 1e-9}


@dataclass(frozen=True)
class SolverSettings:
    """Common solver settings.

    Attributes:
        tolerance: absolute primal/dual/gap tolerance, dimensionless as the QP data.
        max_iter: iteration limit.
        verbose: let the solver print.
        deadline: wall time a solve may take [s] (the module docstring says how each
            backend honours it); ``None`` (the default): no wall-clock limit, so that the
            answer does not depend on the machine's load.
    """

    tolerance: float = 1e-10
    max_iter: int = 10_000
    verbose: bool = False
    deadline: float | None = None

    def __post_init__(self) -> None:
        if self.deadline is not None and not self.deadline > 0:
            raise ConfigurationError(
                f"deadline = {self.deadline!r} s: expected a positive time, or None"
            )

    def missed(self, solve_time: float) -> bool:
        """Whether a solve that took ``solve_time`` [s] missed :attr:`deadline` (at or past
        it; never without a deadline)."""
        return self.deadline is not None and solve_time >= self.deadline

    @classmethod
    def preset(cls, name: str) -> SolverSettings:
        """Settings for a qpbenchmark tolerance preset (``low``, ``mid``, ``high``)."""
        try:
            return cls(tolerance=PRESETS[name])
        except KeyError as err:
            raise ConfigurationError(
                f"unknown tolerance preset {name!r}; expected one of {sorted(PRESETS)}"
            ) from err


def _time_limit(s: SolverSettings) -> dict[str, float]:
    """The solver's own ``time_limit`` option [s]: the deadline where one is asked for."""
    return {} if s.deadline is None else {"time_limit": s.deadline}


def _osqp(s: SolverSettings) -> dict[str, Any]:
    """OSQP >= 1.0, native API."""
    tol = s.tolerance
    return {
        **_time_limit(s),
        "eps_abs": tol,
        "eps_rel": 0.0,
        "eps_prim_inf": tol,
        "eps_dual_inf": tol,
        "polishing": True,
        "max_iter": s.max_iter,
        "verbose": s.verbose,
        "warm_starting": True,
    }


DAQP_PRIMAL_TOL_MAX = 1e-6
"""The loosest primal tolerance DAQP is given, whatever the preset: its ``primal_tol`` is how
far outside a constraint it lets a solution lie, and an exact active-set solver gains nothing
from a looser one (at 1e-3, 53 of 880 allocation solves of the generated adapter violated
their bounds by 1.2e-3 to 0.136)."""


def daqp_primal_tolerance(tolerance: float) -> float:
    """DAQP's ``primal_tol`` for a requested ``tolerance``: at most :data:`DAQP_PRIMAL_TOL_MAX`;
    the one rule of ``daqp``, ``casadi-daqp`` and ``c-daqp``."""
    return min(tolerance, DAQP_PRIMAL_TOL_MAX)


def _daqp(s: SolverSettings) -> dict[str, Any]:
    tol = daqp_primal_tolerance(s.tolerance)
    return {**_time_limit(s), "primal_tol": tol, "iter_limit": s.max_iter}


def _clarabel(s: SolverSettings) -> dict[str, Any]:
    tol = s.tolerance
    return {
        **_time_limit(s),
        "tol_gap_abs": tol,
        "tol_gap_rel": 0.0,
        "tol_feas": tol,
        "tol_ktratio": max(tol, 1e-10),
        "max_iter": min(s.max_iter, 200),
        "verbose": s.verbose,
    }


def _absolute_gap(tol: float) -> dict[str, Any]:
    """ProxQP's and PIQP's (same-named) absolute stopping rule, the duality gap included."""
    return {
        "eps_abs": tol,
        "eps_rel": 0.0,
        "check_duality_gap": True,
        "eps_duality_gap_abs": tol,
        "eps_duality_gap_rel": 0.0,
    }


def _proxqp(s: SolverSettings) -> dict[str, Any]:
    tol = s.tolerance
    # Without the duality-gap check ProxQP stops with a gap near 1e-5 on these QPs.
    # ProxQP's max_iter caps its outer loop, each outer iteration running up to 1500
    # inner ones (max_iter_in, left at its default): at 10 000,
    # proxsuite 0.8 ran 5.2 million iterations (61 s) on an infeasible random QP. 100
    # outer iterations solve as many of both problem sets (99.7 % allocation, 87.5 %
    # MPC at mid, measured with bench-qp at 10 000, 1 000 and 100).
    return {
        **_absolute_gap(tol),
        "max_iter": min(s.max_iter, 100),
        "verbose": s.verbose,
    }


def _piqp(s: SolverSettings) -> dict[str, Any]:
    tol = s.tolerance
    return {
        **_absolute_gap(tol),
        "max_iter": min(s.max_iter, 250),
    }


def _highs(s: SolverSettings) -> dict[str, Any]:
    tol = s.tolerance
    return {
        **_time_limit(s),
        "qp_iteration_limit": s.max_iter,
        "simplex_iteration_limit": s.max_iter,
        "primal_feasibility_tolerance": max(tol, 1e-10),
        "dual_feasibility_tolerance": max(tol, 1e-10),
        "output_flag": s.verbose,
    }


def _quadprog(s: SolverSettings) -> dict[str, Any]:
    return {}  # a dual active-set method, exact up to round-off; no tolerance


_CASADI_CONIC = {"print_time": False, "error_on_fail": False}
"""Every CasADi conic plugin's: no timing printout, a failed solve reported, not raised."""


def _casadi_qrqp(s: SolverSettings) -> dict[str, Any]:
    tol = s.tolerance
    return {
        "print_iter": s.verbose,
        "print_header": s.verbose,
        "print_info": s.verbose,
        "print_time": False,
        "constr_viol_tol": tol,
        "dual_inf_tol": tol,
        "max_iter": min(s.max_iter, 1000),
        "error_on_fail": False,
    }


def _casadi_osqp(s: SolverSettings) -> dict[str, Any]:
    """CasADi bundles OSQP 0.6, whose option is "polish"."""
    tol = s.tolerance
    return {
        **_CASADI_CONIC,
        "osqp": {
            "eps_abs": tol,
            "eps_rel": 0.0,
            "polish": True,
            # Certificates to the same tolerance: at OSQP's default 1e-4 it declared
            # feasible MPC QPs primal infeasible (3 of 200 random generated-MPC steps).
            "eps_prim_inf": tol,
            "eps_dual_inf": tol,
            "max_iter": s.max_iter,
            "verbose": s.verbose,
        },
    }


def _casadi_daqp(s: SolverSettings) -> dict[str, Any]:
    return {
        **_CASADI_CONIC,
        "daqp": {"primal_tol": daqp_primal_tolerance(s.tolerance), "iter_limit": s.max_iter},
    }


def _casadi_highs(s: SolverSettings) -> dict[str, Any]:
    tol = s.tolerance
    return {
        **_CASADI_CONIC,
        # Not HiGHS's time limit: CasADi's interface keeps one HiGHS object, whose clock
        # adds up over calls, so after about 200 solves every call "ran out of time".
        "highs": {
            "qp_iteration_limit": s.max_iter,
            "primal_feasibility_tolerance": max(tol, 1e-10),
            "dual_feasibility_tolerance": max(tol, 1e-10),
            "output_flag": s.verbose,
        },
    }


def _casadi_qpoases(s: SolverSettings) -> dict[str, Any]:
    tol = s.tolerance
    return {
        **_CASADI_CONIC,
        "printLevel": "tabular" if s.verbose else "none",
        "terminationTolerance": max(tol, 1e-12),
        "nWSR": s.max_iter,
        **({} if s.deadline is None else {"CPUtime": s.deadline}),
    }


_OPTIONS: dict[str, Callable[[SolverSettings], dict[str, Any]]] = {
    "osqp": _osqp,
    "daqp": _daqp,
    "clarabel": _clarabel,
    "proxqp": _proxqp,
    "piqp": _piqp,
    "highs": _highs,
    "quadprog": _quadprog,
    "casadi-qrqp": _casadi_qrqp,
    "casadi-osqp": _casadi_osqp,
    "casadi-daqp": _casadi_daqp,
    "casadi-highs": _casadi_highs,
    "casadi-qpoases": _casadi_qpoases,
}
"""Each built-in solver's options for the settings; a backend outside this table overrides
:meth:`Backend.solver_options <casadi_am.backends.base.Backend.solver_options>`."""


def solver_options(solver: str, s: SolverSettings) -> dict[str, Any]:
    """The options that realise ``s`` for ``solver`` (a registry or CasADi plugin name).

    Raises:
        ConfigurationError: a solver without a mapping in the table.
    """
    if solver.startswith("c-"):  # generated C: the CasADi plugin it was generated from
        return solver_options("casadi-" + solver[2:], s)
    try:
        options = _OPTIONS[solver]
    except KeyError:
        raise ConfigurationError(
            f"no settings mapping for solver {solver!r}; a backend outside the built-in table "
            "overrides Backend.solver_options"
        ) from None
    return options(s)


__all__ = [
    "DAQP_PRIMAL_TOL_MAX",
    "PRESETS",
    "SolverSettings",
    "daqp_primal_tolerance",
    "solver_options",
]
