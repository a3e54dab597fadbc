"""Exceptions and warnings raised by casadi-am.

Every error derives from :class:`CasadiAmError`; each subclass builds an actionable message
(what was wrong, what would be accepted) and keeps the offending data as attributes so that
calling code can inspect it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar, TypeGuard

import numpy as np


def _fmt(v: Any) -> str:
    """Format a scalar or an array compactly for an error message."""
    arr = np.asarray(v, dtype=float)
    if arr.ndim == 0:
        return f"{float(arr):.6g}"
    return np.array2string(arr, precision=5, separator=", ", suppress_small=False)


class _Picklable:
    """Errors that build their message from several arguments keep those arguments
    (``_init_args``), so that they survive pickling: they cross process and cluster
    boundaries (``compare --jobs``), where ``Exception``'s default would call the
    constructor with the message alone."""

    _init_args: tuple[Any, ...] = ()

    def __reduce__(self) -> str | tuple[Any, ...]:
        if self._init_args:
            return (type(self), self._init_args)
        return super().__reduce__()


class CasadiAmError(_Picklable, Exception):
    """Base class of every error raised by casadi-am."""


class CasadiAmWarning(_Picklable, UserWarning):
    """Base class of every warning issued by casadi-am."""


class UnreachableError(CasadiAmError, ValueError):
    """A point lies outside the Delta arm's workspace (or, with ``volume``, outside the
    volume the end-effector can reach in flight, which ``detail`` states).

    Attributes:
        point: (3,) the requested point [m].
        nearest_depth: the reachable depth (z, Delta frame) nearest to the request at the same
            lateral position [m], or ``None`` when no depth is reachable there.
    """

    def __init__(
        self, point: Any, nearest_depth: float | None, detail: str = "", volume: bool = False
    ) -> None:
        self._init_args = (point, nearest_depth, detail, volume)
        self.point = np.asarray(point, dtype=float).copy()
        self.nearest_depth = nearest_depth
        if volume:  # outside the flight volume: ``detail`` says which and where it is
            super().__init__(f"point {_fmt(self.point)} m is unreachable: {detail}")
            return
        where = (
            f"the nearest reachable depth at this lateral position is z = {nearest_depth:.4f} m"
            if nearest_depth is not None
            else "no depth is reachable at this lateral position (it is too far sideways)"
        )
        msg = f"point {_fmt(self.point)} m is outside the Delta workspace: {where}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class AssemblyError(CasadiAmError, ValueError):
    """Joint or crank angles for which the linkage cannot be assembled."""


class GeometryError(CasadiAmError, ValueError):
    """Inconsistent Delta-arm or four-bar dimensions."""


class EnvelopeError(CasadiAmError, ValueError):
    """A performance envelope or preset trajectory that cannot be built as asked.

    Attributes:
        name: the offending parameter.
        value: its value.
        admissible: the smallest (or otherwise nearest) admissible value, when one exists.
    """

    def __init__(self, name: str, value: Any, reason: str, admissible: Any = None) -> None:
        self._init_args = (name, value, reason, admissible)
        self.name = name
        self.value = value
        self.admissible = admissible
        msg = f"{name} = {_fmt(value)}: {reason}"
        if admissible is not None:
            msg += f"; the smallest admissible {name} is {_fmt(admissible)}"
        super().__init__(msg)


class LemmaWarning(CasadiAmWarning):
    """A given preset-trajectory parameter ``c`` breaks Lemma 1 on some axis.

    Attributes:
        c: (3,) the given value.
        c_min: (3,) the Lemma 1 bound (the admissible values are ``c > c_min``).
    """

    def __init__(self, c: Any, c_min: Any) -> None:
        self._init_args = (c, c_min)
        self.c = np.asarray(c, dtype=float).copy()
        self.c_min = np.asarray(c_min, dtype=float).copy()
        axes = [ax for ax, ok in zip("xyz", self.c > self.c_min, strict=True) if not ok]
        super().__init__(
            f"c = {_fmt(self.c)} breaks Lemma 1 on axis {', '.join(axes)}: it needs c > "
            f"{_fmt(self.c_min)}; the preset trajectory may leave the envelope"
        )


class ClusterError(CasadiAmError, RuntimeError):
    """A Dask cluster that cannot run the study: unreachable, without workers, a worker that
    lacks what the runs need (casadi-am itself, its version, a C compiler), or a worker or
    scheduler lost for good mid-study."""


class CacheWarning(CasadiAmWarning):
    """The compile cache could not be used as it was: an entry was damaged and is rebuilt, or
    the cache folder cannot be written and a private temporary one is used instead."""


class LimitsError(CasadiAmError, ValueError):
    """Physical limits that are inconsistent (crossing bounds, negative rates)."""

    def __init__(self, name: str, lower: Any, upper: Any, reason: str = "") -> None:
        self._init_args = (name, lower, upper, reason)
        self.name = name
        self.lower = np.asarray(lower, dtype=float).copy()
        self.upper = np.asarray(upper, dtype=float).copy()
        msg = reason or f"{name}: lower bound {_fmt(lower)} exceeds upper bound {_fmt(upper)}"
        super().__init__(msg + "; every lower bound must be <= its upper bound")


class MeasurementError(CasadiAmError, ValueError):
    """A measurement or command that is not finite (NaN or infinity) or has the wrong shape.

    Attributes:
        name: the offending input.
        value: its value.
    """

    def __init__(self, name: str, value: Any, reason: str = "") -> None:
        self._init_args = (name, value, reason)
        self.name = name
        self.value = value
        super().__init__(
            f"{name} = {_fmt(value) if _is_numeric(value) else value!r}: "
            f"{reason or 'contains NaN or infinity; a finite array is required'}"
        )


def _is_numeric(value: Any) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


class BackendError(CasadiAmError):
    """Base class of errors about QP backends."""


class _UnknownNameError(_Picklable, KeyError):
    """A name that is not in a registry, and the names that are (shared by the registries'
    errors; :attr:`what` and :attr:`plural` name the registry's things).

    Attributes:
        name: the unknown name.
        available: the names that are registered (and, for backends, installed).
    """

    what: ClassVar[str] = "name"
    plural: ClassVar[str] = "names"

    def __init__(self, name: str, available: Sequence[str]) -> None:
        self._init_args = (name, list(available))
        self.name = name
        self.available = list(available)
        super().__init__(name)

    def __str__(self) -> str:
        return (
            f"unknown {self.what} {self.name!r}; available {self.plural}: "
            f"{', '.join(self.available)}"
        )


def install_hint(package: str, extra: str) -> str:
    """The command that installs ``package`` through casadi-am's ``extra`` ("" for a core
    dependency)."""
    if extra:
        return f"pip install 'casadi-am[{extra}]' (or pip install {package})"
    return f"pip install {package} (a core dependency of casadi-am)"


class UnknownBackendError(BackendError, _UnknownNameError):
    """A backend name that is not in the registry (see :class:`_UnknownNameError`)."""

    what, plural = "QP backend", "backends"


class BackendNotInstalledError(BackendError, ImportError):
    """A known backend whose solver is not installed.

    Attributes:
        name: the backend name.
        package: what is missing (a pip package, or a tool such as a C compiler).
        extra: the casadi-am extra that installs it (``""`` for a core dependency).
        hint: the command that installs it.
    """

    def __init__(self, name: str, package: str, extra: str, hint: str = "") -> None:
        self.name = name
        self.package = package
        self.extra = extra
        self.hint = hint or install_hint(package, extra)
        self._init_args = (name, package, extra, self.hint)
        super().__init__(
            f"QP backend {name!r} needs {package!r}, which is not installed; "
            f"install it with: {self.hint}"
        )


class UnknownPlantError(CasadiAmError, _UnknownNameError):
    """A plant name that is not registered (see :class:`_UnknownNameError`)."""

    what, plural = "plant", "plants"


class PlantNotInstalledError(CasadiAmError, ImportError):
    """A registered plant whose physics engine is not installed.

    Attributes:
        name: the plant name.
        package: the missing pip package.
        extra: the casadi-am extra that installs it.
    """

    def __init__(self, name: str, package: str, extra: str) -> None:
        self._init_args = (name, package, extra)
        self.name, self.package, self.extra = name, package, extra
        super().__init__(
            f"plant {name!r} needs {package!r}, which is not installed; install it with: "
            f"{install_hint(package, extra)}"
        )


class ConfigurationError(CasadiAmError, ValueError):
    """A scenario file or settings object that is malformed."""


class InfeasibleTaskError(ConfigurationError):
    """A task whose envelope the vehicle cannot keep (the designer's verdict,
    :func:`casadi_am.tracking.feasibility.check_feasibility`): what breaks, where, when, the
    suggested and the smallest feasible preset time. ``--allow-infeasible`` runs it anyway."""


class EvaluationError(CasadiAmError, RuntimeError):
    """A CasADi Function failed to evaluate (its return code is in the message)."""


class NotResetError(CasadiAmError, RuntimeError):
    """A stateful component (allocator, controller, tracking law) was stepped before
    ``reset``: it has no task or reference state to step from."""


class SimulationDivergedError(CasadiAmError):
    """The plant state became non-finite (reported with the time it happened)."""


class CodegenError(CasadiAmError):
    """Code generation, compilation or verification failed (the message says which step)."""


class OutputNotEmptyError(CodegenError, FileExistsError):
    """The output folder already has files and ``force`` was not given."""


ATTITUDE_TOLERANCE = 1e-4
"""Largest ``|R_B' R_B - I|`` (any entry) of an attitude the controllers
(``Measurement.validated``) and the generated steps take: a float32 quaternion's matrix is
orthonormal to about 1e-7, and a deviation of 1e-4 moves the command by about 1e-4 of its
size, below what the servos resolve. Beyond it the measurement is not a rotation (``2 I``
was taken as an attitude and gave a command 0.1 m/s off): a controller raises
:class:`MeasurementError`; the generated step reports status 1, a bad input, and holds its
references, as for a non-finite one."""


def check_rotation(name: str, value: Any, tol: float = ATTITUDE_TOLERANCE) -> np.ndarray:
    """Return ``value`` as a (3, 3) rotation matrix, or raise :class:`MeasurementError`: not
    finite, not 3x3, ``R R' - I`` above ``tol`` in an entry (:data:`ATTITUDE_TOLERANCE` by
    default, as the controllers and the generated steps check an attitude), or a reflection
    (``det R < 0``)."""
    R = check_finite(name, value, (3, 3))
    off = float(np.max(np.abs(R @ R.T - _EYE)))
    if not off <= tol or _det3(R) < 0:
        raise MeasurementError(
            name,
            R,
            f"is not a rotation matrix: R R' - I is {off:.1e} in an entry (at most "
            f"{tol:g}), det R = {_det3(R):.3g} (expected 1)",
        )
    return R


_EYE = np.eye(3)


def _det3(R: np.ndarray) -> float:
    """The determinant of a 3x3 matrix, by its cofactors (cheaper than ``np.linalg.det``)."""
    return float(
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )


def check_finite(name: str, value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float array, raising :class:`MeasurementError` if it is not finite.

    Args:
        name: the name of the input, used in the message.
        value: array-like input.
        shape: the required shape, if any.

    Raises:
        MeasurementError: the value has NaN/inf entries or the wrong shape.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise MeasurementError(name, value, "is not numeric") from err
    if shape is not None and arr.shape != shape:
        raise MeasurementError(name, value, f"has shape {arr.shape}, expected {shape}")
    if not np.isfinite(arr).all():
        raise MeasurementError(name, arr)
    return arr


def is_number(value: object) -> TypeGuard[int | float]:
    """``value`` is an ``int`` or ``float``, finite or not (a ``bool`` is not a number here):
    a TOML number."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def is_real(value: object) -> bool:
    """``value`` is a finite ``int`` or ``float`` (a ``bool`` is not a number here): the test
    of a scalar setting before its range is checked."""
    return is_number(value) and bool(np.isfinite(value))
