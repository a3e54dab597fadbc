"""CasADi's own QP plugins (``casadi.conic``): qrqp, osqp, daqp, highs, qpoases.

The solver is built once per problem shape (dense sparsity), then called with new numbers;
warm start passes ``x0`` and ``lam_x0``/``lam_a0``. qrqp is self-contained and, like osqp and
daqp, can be generated as C code by CasADi.
"""

from __future__ import annotations

from typing import ClassVar

import casadi as ca
import numpy as np

from ..exceptions import ConfigurationError
from ..fastfn import FastFunction
from .base import Backend, Capabilities, QPProblem, Solution
from .settings import SolverSettings, solver_options

GENERATED_SOLVERS = ("qrqp", "osqp", "daqp")
"""The plugins CasADi can generate as C code (the generated steps' and compiled paths'
solvers)."""
GENERATED_TOLERANCE = 1e-10
"""The tolerance of the generated and compiled solvers."""


def conic_solver(
    solver: str, n: int = 6, m: int = 0, tolerance: float = GENERATED_TOLERANCE, name: str = ""
) -> ca.Function:
    """The QP solver ``solver`` (one of :data:`GENERATED_SOLVERS`) as a CasADi ``conic``
    Function for dense ``n``-variable, ``m``-row QPs (named ``name``, default
    ``qp_<solver>``) that CasADi can generate.

    Raises:
        ConfigurationError: another solver.
    """
    if solver not in GENERATED_SOLVERS:
        raise ConfigurationError(
            f"solver {solver!r}: expected one of {', '.join(GENERATED_SOLVERS)}"
        )
    # No wall-clock limit in generated code (a microcontroller may have no clock): the
    # generated steps are bounded by their solvers' iteration caps.
    opts = solver_options(f"casadi-{solver}", SolverSettings(tolerance=tolerance))
    opts.pop("print_time", None)
    sp = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
    return ca.conic(name or f"qp_{solver}", solver, sp, opts)


class CasadiConicBackend(Backend):
    """A ``casadi.conic`` plugin behind the common interface."""

    plugin: ClassVar[str] = ""
    package = "casadi"
    extra = ""

    @classmethod
    def available(cls) -> bool:
        return bool(ca.has_conic(cls.plugin))

    def __init__(self, settings: SolverSettings | None = None) -> None:
        super().__init__(settings)
        self._solver: FastFunction | None = None
        self._shape: tuple[int, int] | None = None
        self._t_solver = 0.0  # CasADi's solver time, summed over this Function's calls

    def reset(self) -> None:
        self._solver = None
        self._shape = None
        self._t_solver = 0.0

    def _build(self, n: int, m: int) -> FastFunction:
        sparsity = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
        opts = solver_options(self.name, self.settings)
        return FastFunction(ca.conic(f"qp_{self.plugin}", self.plugin, sparsity, opts))

    def _solve(self, problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None) -> Solution:
        n, m = problem.n, problem.m
        if self._shape != (n, m):
            self._solver = self._build(n, m)
            self._shape = (n, m)
            self._t_solver = 0.0
        assert self._solver is not None
        res = self._solver(*conic_arguments(problem, x0, y0))
        x, _, lam_a, lam_x = res
        stats = self._solver.stats()
        iters = stats.get("iter_count")
        total = _solver_time(stats)
        own = None
        # CasADi sums its timings over the Function's calls; a plugin that does not time
        # itself reports 0 forever (OSQP's: t_wall_solver 0.0 on every call): no time then.
        if total:
            own, self._t_solver = max(total - self._t_solver, 0.0), total
        return Solution(
            x=x,
            found=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "")),
            iterations=int(iters) if isinstance(iters, int) and iters >= 0 else None,
            solver_time=own,
            z=lam_x,
            y=lam_a if m else None,
        )


def conic_arguments(
    problem: QPProblem, x0: np.ndarray | None, y0: np.ndarray | None
) -> list[np.ndarray]:
    """The inputs of a ``casadi.conic`` Function (h, g, a, lba, uba, lbx, ubx, x0, lam_x0,
    lam_a0, q, p) for ``problem``, warm started from ``x0`` and ``y0 = [z; y]``; shared by the
    plugin backends and the generated-C backends."""
    n, m = problem.n, problem.m
    empty = np.zeros(0)
    A = np.zeros((0, n)) if problem.A is None else problem.A
    lba = empty if problem.l is None else problem.l
    uba = empty if problem.u is None else problem.u
    return [
        problem.H,
        problem.g,
        A,
        lba,
        uba,
        problem.lb,
        problem.ub,
        np.zeros(n) if x0 is None else x0,
        np.zeros(n) if y0 is None else y0[:n],
        np.zeros(m) if y0 is None else y0[n:],
        empty,
        empty,
    ]


def _solver_time(stats: dict[str, object]) -> float | None:
    """The solver's wall time [s] as CasADi's statistics give it: the sum over every call of
    the Function so far."""
    val = stats.get("t_wall_total", stats.get("t_wall_solver"))
    return float(val) if isinstance(val, int | float) else None


def _make(plugin: str, caps: Capabilities) -> type[CasadiConicBackend]:
    cls = type(
        f"Casadi{plugin.capitalize()}Backend",
        (CasadiConicBackend,),
        {
            "name": f"casadi-{plugin}",
            "plugin": plugin,
            "capabilities": caps,
            "silence_c_stdout": plugin in ("osqp", "qpoases"),
            "__doc__": f"CasADi's ``{plugin}`` QP plugin.",
            "__module__": __name__,
        },
    )
    return cls


CASADI_PLUGINS: dict[str, type[CasadiConicBackend]] = {
    p: _make(p, caps)
    for p, caps in {
        "qrqp": Capabilities(warm_start=True, duals=True, codegen=True),
        "osqp": Capabilities(warm_start=True, duals=True, codegen=True),
        "daqp": Capabilities(warm_start=True, duals=True, codegen=True),
        "highs": Capabilities(warm_start=False, duals=True),
        "qpoases": Capabilities(warm_start=True, duals=True),
    }.items()
}
"""The plugins registered as ``casadi-<plugin>``. Left out: hpipm (CasADi 3.8's plugin crashes
on a QP without constraint rows, which the allocation QP is) and proxqp (CasADi's interface
does not expose ProxQP's duality-gap check, and without it the gap stays near 1e-5, above
the 1e-6 every backend must reach; ``proxqp``, through proxsuite's own dense ``QP``, is
registered instead)."""
