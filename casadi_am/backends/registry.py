"""The backend registry: names, availability, construction, and one-off solves."""

from __future__ import annotations

from functools import cache

import numpy as np

from ..exceptions import LimitsError, UnknownBackendError, check_finite
from .base import Backend, QPProblem, Solution
from .casadi_conic import CASADI_PLUGINS
from .clarabel_backend import ClarabelBackend
from .daqp_backend import DaqpBackend
from .generated import GENERATED
from .highs_backend import HighsBackend
from .osqp_backend import OsqpBackend
from .piqp_backend import PiqpBackend
from .proxqp_backend import ProxqpBackend
from .quadprog_backend import QuadprogBackend
from .settings import SolverSettings

DEFAULT_BACKEND = "daqp"
"""The backend used wherever none is named: the allocator, the MPC, the scenarios, the CLI.

DAQP (a dual active-set method) is exact on these small dense QPs, and the fastest with 100 %
success in ``casadi-am bench-qp`` on the allocation and MPC problems; it is a core dependency
(a small wheel), so the default works without any extra."""

_REGISTRY: dict[str, type[Backend]] = {}


def register(cls: type[Backend]) -> type[Backend]:
    """Add a backend class to the registry under ``cls.name`` (usable as a decorator)."""
    _REGISTRY[cls.name] = cls
    return cls


_BUILT_IN: tuple[type[Backend], ...] = (
    OsqpBackend,
    DaqpBackend,
    ClarabelBackend,
    ProxqpBackend,
    PiqpBackend,
    QuadprogBackend,
    HighsBackend,
    *CASADI_PLUGINS.values(),
    *GENERATED.values(),
)
for _cls in _BUILT_IN:
    register(_cls)


def known_backends() -> list[str]:
    """Every registered name, installed or not."""
    return list(_REGISTRY)


@cache
def _installed(name: str) -> bool:
    return _REGISTRY[name].available()


def available_backends() -> list[str]:
    """The registered backends whose solver is installed, in registry order."""
    return [name for name in _REGISTRY if _installed(name)]


def backend_class(name: str) -> type[Backend]:
    """The class registered as ``name``.

    Raises:
        UnknownBackendError: no such name; the error lists the available ones.
        BackendNotInstalledError: known, but its package is missing; names the extra.
    """
    try:
        cls = _REGISTRY[name]
    except KeyError:
        raise UnknownBackendError(name, available_backends()) from None
    if not _installed(name):
        raise cls.not_installed()
    return cls


def make_backend(name: str, settings: SolverSettings | None = None) -> Backend:
    """A new instance of backend ``name`` (see :func:`backend_class` for errors)."""
    return backend_class(name)(settings)


@cache
def _shared(name: str, settings: SolverSettings) -> Backend:
    return make_backend(name, settings)


def validate_problem(problem: QPProblem) -> None:
    """Refuse non-finite data and crossing bounds before any solver sees them.

    Raises:
        MeasurementError: NaN in ``H``, ``g`` or ``A``, or NaN bounds.
        LimitsError: ``lb > ub`` or ``l > u`` somewhere.
    """
    n = problem.n
    check_finite("H", problem.H, (n, n))
    check_finite("g", problem.g, (n,))
    for name, lo, hi in (("x bounds", problem.lb, problem.ub), ("A bounds", problem.l, problem.u)):
        if lo is None or hi is None:
            continue
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            check_finite(name, np.where(np.isnan(lo), np.nan, 0.0))
            check_finite(name, np.where(np.isnan(hi), np.nan, 0.0))
        if np.any(lo > hi):
            raise LimitsError(name, lo, hi)
    if problem.A is not None:
        check_finite("A", problem.A, (problem.m, n))


def solve_qp(
    problem: QPProblem,
    backend: str = DEFAULT_BACKEND,
    x0: np.ndarray | None = None,
    settings: SolverSettings | None = None,
) -> Solution:
    """Solve a QP with a named backend (one shared instance per name and settings).

    Raises:
        UnknownBackendError, BackendNotInstalledError: see :func:`backend_class`.
        MeasurementError, LimitsError: see :func:`validate_problem`.
    """
    validate_problem(problem)
    return _shared(backend, settings or SolverSettings()).solve(problem, x0=x0)


def solve_box_qp(
    H: np.ndarray,
    g: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    backend: str = DEFAULT_BACKEND,
    x0: np.ndarray | None = None,
    settings: SolverSettings | None = None,
) -> Solution:
    """Solve ``min 0.5 x'Hx + g'x  s.t.  lb <= x <= ub`` with a named backend.

    Args:
        H: (n, n) positive definite Hessian.
        g: (n,) linear term.
        lb: (n,) lower bounds (``-inf`` allowed).
        ub: (n,) upper bounds (``+inf`` allowed).
        backend: a name from :func:`available_backends`.
        x0: (n,) warm start, used by backends that can.
        settings: solver settings; :class:`SolverSettings` defaults when ``None``.

    Returns:
        The :class:`Solution`: ``x``, ``found``, ``status``, ``iterations``, ``solve_time`` [s].
    """
    problem = QPProblem(
        np.asarray(H, dtype=float),
        np.asarray(g, dtype=float),
        np.asarray(lb, dtype=float),
        np.asarray(ub, dtype=float),
    )
    return solve_qp(problem, backend, x0, settings)


__all__ = [
    "DEFAULT_BACKEND",
    "available_backends",
    "backend_class",
    "known_backends",
    "make_backend",
    "register",
    "solve_box_qp",
    "solve_qp",
    "validate_problem",
]
