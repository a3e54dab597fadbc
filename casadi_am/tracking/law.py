r"""The preset-performance tracking law (paper eq. for ``pdot_E,d``, Section III-C).

``z = e - alpha(t)``, ``sigma = z + Lambda int_0^t z``,
``pdot_E,d = pdot_O + alpha_dot(t) - Lambda z - K sigma``. The integral is a discrete state
advanced by forward Euler each control period, ``z_int <- z_int + dt z``; since
``alpha(0) = e(0)`` (erratum 6), ``z(0) = 0`` and ``sigma(0) = 0``. The paper calls the sliding
vector ``s``; here it is ``sigma``, and ``s`` stays the allocation state.

**Anti-windup** (not in the paper; ``TrackingGains.anti_windup``, on by default). The part
of the request beyond the base's speed limit ``v_sat`` (the allocation's ``base_velocity``),
``d = clip(pdot_E,d, -v_sat, v_sat) - pdot_E,d`` per axis, is what no allocation delivers
for longer than the arm's stroke lasts; it is taken back out of the integral by
back-calculation, ``z_int <- z_int + dt (z - d / K)``. The gain ``1/K`` keeps ``d`` out of
the law's slow mode: with ``zdot = -Lambda z - K sigma + Delta``, ``mu = z + K z_int`` obeys
``mudot = -Lambda mu + Delta - d``, so what the platform could not deliver leaves through
the fast mode (``e^{-K t}``, 0.83 s at the paper's gains) instead of winding up the slow one
(``e^{-Lambda t}``, 5 s). Only speed saturation is unwound: what the acceleration limits
hold back is delayed, not lost (measured on static-point at ``t_p`` = 3 s: of the 28.5 cm
the QP did not deliver on x, the base made up 18 cm afterwards), and unwinding it made the
loop slower. Where the request is within the speed limit, ``d = 0`` and the law is the
paper's to the last bit; ``v_sat = inf`` turns it off. ``docs/anti-windup.md`` gives the
argument, Theorem 1 for the modified law and the measurements.

**The anchor's share** (not in the paper; ``TrackingGains.anchor_unwind``, ``[0.4, 0.4, 1]`` by
default: one share for the horizontal axes, one for the vertical).
After the QP the allocation keeps the base reference within a band of the measured base
(:mod:`casadi_am.allocation.update`): where the base falls behind by more than the band
(an unmodelled payload, a hard start), the anchor takes ``p_B,d - (s_B + dt sdot_B)`` off
the base's command, and the plan moves with it. That is velocity requested and not
delivered, like the anti-windup's ``d``, but only partly lost: the base makes up some of it
through its own position loop. With ``a`` the share, ``z_int <- z_int - a (p_B,d - s_B -
dt sdot_B) / K`` after the allocation of the same period (:func:`anchor_unwind_function`):
``a`` = 1 keeps the whole anchored part out of the slow mode, 0 is the law above. The
same Function runs in the Python controller, the compiled loop and the generated C
controller step; ``docs/anti-windup.md`` gives the protocol that chose ``a``.

**Observer of ``Delta``** (not in the paper; ``TrackingGains.observer_bandwidth``, off by
default). An extended-state observer (:mod:`casadi_am.tracking.observer`) estimates ``Delta``
from the measured error and the command, and the law commands ``pdot_E,d - hat Delta``; its
state is part of the law's, advanced in the same period. Off, ``hat Delta = 0`` and the
command is the paper's to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from ..exceptions import ConfigurationError, MeasurementError, NotResetError, check_finite
from ..fastfn import FastFunction
from ..model.platform import CONTROL_PERIOD
from .gains import TrackingGains
from .observer import N_OBSERVER, observer_gains, observer_initial, observer_update_expr
from .preset import PresetTrajectory, alpha_terms


@cache
def preset_law_function() -> ca.Function:
    """``preset_law``: one control period of the tracking law, as a named CasADi Function.

    Inputs: ``t`` [s] (time since the task started), ``p_E`` (3) [m], ``p_O`` (3) [m],
    ``pdot_O`` (3) [m/s], ``z_int`` (3) [m s], and the parameters ``e0`` (3) [m], ``b`` (3)
    [m/s], ``c`` (3) [1/s], ``decay`` [1/s], ``Lambda`` (3) [1/s], ``K`` (3) [1/s], ``dt`` [s],
    ``v_sat`` (3) [m/s] (the anti-windup's speed limit, module docstring; ``inf``: off), then
    the observer's state ``eso`` (6) and gains ``l`` (2) (:mod:`casadi_am.tracking.observer`;
    ``l = 0``: no observer).
    Outputs: ``pdot_Ed`` (3) [m/s] (the command, ``hat Delta`` compensated), ``z_int_next``
    (3), ``z`` (3) [m], ``sigma`` (3) [m], ``alpha`` (3) [m], ``eso_next`` (6), ``delta_hat``
    (3) [m/s].
    """
    t = ca.SX.sym("t")
    p_E, p_O, pdot_O, z_int = (ca.SX.sym(n, 3) for n in ("p_E", "p_O", "pdot_O", "z_int"))
    e0, b, c = (ca.SX.sym(n, 3) for n in ("e0", "b", "c"))
    decay = ca.SX.sym("decay")
    lam, k = ca.SX.sym("Lambda", 3), ca.SX.sym("K", 3)
    dt, v_sat = ca.SX.sym("dt"), ca.SX.sym("v_sat", 3)
    eso, gains = ca.SX.sym("eso", N_OBSERVER), ca.SX.sym("l", 2)
    alpha, alpha_dot, _ = alpha_terms(t, e0, b, c, decay, m=ca)
    e = p_E - p_O
    z = e - alpha
    sigma = z + lam * z_int
    pdot_Ed = pdot_O + alpha_dot - lam * z - k * sigma - eso[3:6]  # hat Delta compensated
    eso_next, delta_hat = observer_update_expr(eso, gains, e, pdot_Ed, pdot_O, dt)
    undelivered = ca.fmin(ca.fmax(pdot_Ed, -v_sat), v_sat) - pdot_Ed  # 0 within the limit
    inputs = [t, p_E, p_O, pdot_O, z_int, e0, b, c, decay, lam, k, dt, v_sat, eso, gains]
    names = ["t", "p_E", "p_O", "pdot_O", "z_int", "e0", "b", "c", "decay", "Lambda", "K", "dt"]
    return ca.Function(
        "preset_law",
        inputs,
        [pdot_Ed, z_int + dt * (z - undelivered / k), z, sigma, alpha, eso_next, delta_hat],
        # the anti-windup's and the observer's inputs last: the paper's keep their places
        [*names, "v_sat", "eso", "l"],
        ["pdot_Ed", "z_int_next", "z", "sigma", "alpha", "eso_next", "delta_hat"],
    )


@cache
def anchor_unwind_function() -> ca.Function:
    """``anchor_unwind``: the integral state after the allocation gave up the anchor's share
    (module docstring), as a named CasADi Function.

    Inputs: ``z_int`` (3) [m s] (the law's next integral state), ``K`` (3) [1/s], ``share``
    (3) (``TrackingGains.anchor_unwind``, per axis; a scalar is broadcast), ``s_B`` (3) [m]
    (the base reference before the period), ``sdot_B`` (3) [m/s] (the base's command),
    ``p_B_d`` (3) [m] (the base reference sent: anchored, and kept in the flight volume, whose
    clip is a request not delivered as well), ``dt`` [s]. Output: ``z_int_next`` (3) [m s].
    """
    z_int, k = ca.SX.sym("z_int", 3), ca.SX.sym("K", 3)
    share, dt = ca.SX.sym("share", 3), ca.SX.sym("dt")
    s_B, sdot_B, p_B_d = (ca.SX.sym(n, 3) for n in ("s_B", "sdot_B", "p_B_d"))
    anchored = p_B_d - (s_B + dt * sdot_B)  # what the anchor moved the base reference [m]
    return ca.Function(
        "anchor_unwind",
        [z_int, k, share, s_B, sdot_B, p_B_d, dt],
        [z_int - share * anchored / k],
        ["z_int", "K", "share", "s_B", "sdot_B", "p_B_d", "dt"],
        ["z_int_next"],
    )


def anti_windup_speed(gains: TrackingGains, speed_limit: np.ndarray | None) -> np.ndarray:
    """The law's ``v_sat`` input (3,) [m/s]: ``speed_limit`` with ``gains.anti_windup``,
    else ``inf`` (the paper's law).

    Raises:
        ConfigurationError: a speed limit that is not 3 positive numbers.
    """
    if speed_limit is None or not gains.anti_windup:
        return np.full(3, np.inf)
    try:
        v = np.broadcast_to(np.asarray(speed_limit, dtype=float), (3,)).copy()
    except ValueError as err:
        raise ConfigurationError(
            f"speed_limit = {speed_limit!r}: expected one or 3 positive numbers [m/s]"
        ) from err
    if not np.all(v > 0):
        raise ConfigurationError(f"speed_limit = {v.tolist()} m/s: must be positive per axis")
    return v


@dataclass(frozen=True)
class TrackingStep:
    """Result of one period of the tracking law.

    Attributes:
        pdot_Ed: (3,) desired end-effector velocity [m/s].
        z: (3,) deviation from the preset trajectory ``e - alpha`` [m].
        sigma: (3,) sliding vector [m].
        alpha: (3,) preset error ``alpha(t)`` [m].
        delta_hat: (3,) the observer's ``hat Delta`` the command compensated [m/s] (zero
            without an observer).
    """

    pdot_Ed: np.ndarray
    z: np.ndarray
    sigma: np.ndarray
    alpha: np.ndarray
    delta_hat: np.ndarray


class PresetTrackingLaw:
    """The tracking law with its integrator state and, with
    ``gains.observer_bandwidth``, its observer of ``Delta`` (:mod:`casadi_am.tracking.observer`).

    Args:
        gains: ``Lambda``, ``K``, ``anti_windup``, ``observer_bandwidth`` (and ``delta_E``,
            used only by the designer).
        dt: control period [s].
        speed_limit: (3,) the base's speed limit [m/s] (the allocation's
            ``Limits.base_velocity``), the anti-windup's ``v_sat`` (module docstring);
            ``None``, or ``gains.anti_windup`` off: the paper's law.

    Raises:
        ConfigurationError: a period or speed limit that is not positive, an observer
            bandwidth at or beyond ``1 / dt``.
    """

    def __init__(
        self,
        gains: TrackingGains | None = None,
        dt: float = CONTROL_PERIOD,
        speed_limit: np.ndarray | None = None,
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ConfigurationError(f"dt = {dt!r} s: the control period must be positive")
        self.gains = gains or TrackingGains()
        self.dt = float(dt)
        self.v_sat = anti_windup_speed(self.gains, speed_limit)
        self.observer = observer_gains(self.gains.observer_bandwidth, self.dt)
        self._fn = FastFunction(preset_law_function())
        share = self.gains.anchor_share
        self._unwind = FastFunction(anchor_unwind_function()) if share.any() else None
        self.trajectory: PresetTrajectory | None = None
        self.z_int = np.zeros(3)
        self.eso = np.zeros(N_OBSERVER)

    def reset(self, trajectory: PresetTrajectory) -> None:
        """Start a task: take its preset trajectory, zero the integral of ``z`` and start the
        observer at the task's initial error."""
        self.trajectory = trajectory
        self.z_int = np.zeros(3)
        self.eso = observer_initial(trajectory.e0)

    def parameters(self) -> tuple[np.ndarray, ...]:
        """The Function's parameter inputs for the current task (e0, b, c, decay, ...,
        ``v_sat``; the observer's state and gains follow them)."""
        tr = self._require()
        return (
            tr.e0,
            tr.b,
            np.asarray(tr.c, dtype=float),
            np.array(tr.envelope.decay),
            self.gains.Lambda,
            self.gains.K,
            np.array(self.dt),
            self.v_sat,
        )

    def _require(self) -> PresetTrajectory:
        if self.trajectory is None:
            raise NotResetError("the tracking law has no task: call reset(trajectory) first")
        return self.trajectory

    def step(
        self, t: float, p_E: np.ndarray, p_O: np.ndarray, pdot_O: np.ndarray | None = None
    ) -> TrackingStep:
        """One control period.

        Args:
            t: time since the task started [s].
            p_E: (3,) measured end-effector position [m], inertial frame.
            p_O: (3,) target position [m].
            pdot_O: (3,) target velocity [m/s]; zero for a static target.

        Raises:
            MeasurementError: a non-finite input.
        """
        p_E = check_finite("p_E", p_E, (3,))
        p_O = check_finite("p_O", p_O, (3,))
        pdot_O = np.zeros(3) if pdot_O is None else check_finite("pdot_O", pdot_O, (3,))
        t = float(check_finite("t", t, ()))
        if t < 0:
            raise MeasurementError(
                "t", t, "is before the task started: t is the time since reset, t >= 0 [s]"
            )
        pdot_Ed, z_next, z, sigma, alpha, eso_next, delta_hat = self._fn(
            t, p_E, p_O, pdot_O, self.z_int, *self.parameters(), self.eso, self.observer
        )
        self.z_int, self.eso = z_next, eso_next
        return TrackingStep(pdot_Ed, z, sigma, alpha, delta_hat)

    def unwind_anchor(self, s_B: np.ndarray, sdot_B: np.ndarray, p_B_d: np.ndarray) -> None:
        """Give up ``gains.anchor_share`` of what the allocation's anchor took off the base's
        command this period (module docstring; nothing at 0, or without the anti-windup).

        Args:
            s_B: (3,) the base reference before the period [m]; ``sdot_B``: (3,) the base's
                command [m/s]; ``p_B_d``: (3,) the base reference sent [m].
        """
        if self._unwind is None:
            return
        share = self.gains.anchor_share
        (self.z_int,) = self._unwind(self.z_int, self.gains.K, share, s_B, sdot_B, p_B_d, self.dt)


__all__ = [
    "PresetTrackingLaw",
    "TrackingStep",
    "anchor_unwind_function",
    "anti_windup_speed",
    "preset_law_function",
]
