r"""Theorem 1's ``Delta`` made visible: where the effector's velocity error comes from.

The paper's model is ``pdot_E = pdot_E,d + Delta`` and Theorem 1 assumes ``||Delta|| <=
delta_E`` (0.01 m/s). Over one control period ``k`` (from step ``k`` to ``k + 1``, true
states, ``dt``), with ``r = R_D^B a + p_C^B`` the effector in the body frame and ``a`` the
arm's effector in the Delta frame, the measured ``Delta_k = (p_E,k+1 - p_E,k)/dt -
pdot_E,d,k`` splits **exactly** (to round-off) into:

============  ========================================================================
base          ``(p_B,k+1 - p_B,k)/dt - sdot_B,k``: the base not following its command
rotation      ``(R_B,k+1 - R_B,k) r_k+1 / dt``: the base's rotation swinging the arm
servo         ``R_B,k R_D^B [(a_k+1 - a_k) - (ref_k - ref_k-1)]/dt``: the arm not following
              its reference (servo lag, rate limit)
qp            ``sdot_B,k + R_B,k R_D^B sdot_A,k - pdot_E,d,k``: what the allocation QP
              did not deliver (limits, effort weights, the rotation term when it is on)
correction    ``R_B,k R_D^B [c_k - c_k-1]/dt``, ``c`` the effector-centric correction
              ``unclipped - plan``: the arm absorbing base error and tilt (it should
              cancel much of ``base`` and ``rotation``)
clamp         ``-R_B,k R_D^B [d_k - d_k-1]/dt``, ``d = unclipped - ref``: the arm box
              cutting the corrected reference
============  ========================================================================

Because the preset law is linear in ``Delta`` (``zdot = -Lambda z - K sigma + Delta``,
``sigma = z + Lambda int z``), each source filtered through it gives its share of ``z = e -
alpha``; the shares add up to the response to the whole ``Delta`` (:func:`z_shares`).

The law that runs is not only that: it reads a measured effector, its integral gives up what
the speed limit and the anchor take (``docs/anti-windup.md``), and it may compensate an
estimate of ``Delta``. Those enter ``z`` beside ``Delta`` (:func:`law_terms`), and with them the
shares add up to the true ``z`` exactly (to round-off):

============  ========================================================================
sensor        ``n = z_law - z``, the law's own ``z`` (from its measurement: noise, biases,
              latency) against the true one: ``-(Lambda + K) n`` on ``z``, ``dt n`` on
              the integral, and the true ``z``'s start, ``-n_0`` (the law starts at 0)
observer      ``-hat Delta``, the estimate the command compensated
reference     ``f - (Delta p_O + Delta alpha)/dt``, ``f = pdot_O + alpha_dot`` the law's
              feed-forward: the preset trajectory's and the target's steps against their
              rates (forward Euler's error)
anti_windup   ``-dt d / K`` on the integral, ``d`` the request beyond the speed limit
anchor        ``-a m / K`` on the integral, ``m`` what the anchor moved the base reference
============  ========================================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import solve_banded

DELTA_SOURCES = ("base", "rotation", "servo", "qp", "correction", "clamp")
"""The sources of ``Delta``, in the order of the table above."""
LAW_TERMS = ("sensor", "observer", "reference", "anti_windup", "anchor")
"""What the law adds to ``z`` beside ``Delta`` (:func:`law_terms`)."""


@dataclass(frozen=True)
class DeltaInputs:
    """What the decomposition needs, one row per control step (``n`` steps).

    Attributes:
        dt: control period [s].
        p_B: (n + 1, 3) true base position [m], inertial frame, at steps 0..n.
        R_B: (n + 1, 3, 3) true attitude at steps 0..n.
        r: (n + 1, 3) true effector position from the body origin [m], body frame.
        a: (n + 1, 3) true arm effector position [m], Delta frame (``r = R_D^B a + p_C^B``).
        R_D_B: (3, 3) Delta-to-body rotation.
        pdot_Ed: (n, 3) desired effector velocity [m/s].
        sdot: (n, 6) allocation command [m/s].
        plan, unclipped, reference: (n, 3) the arm's plan, plan plus correction, and the
            clipped reference sent [m], Delta frame.
        arm_before: (3,) the arm reference in force before step 0 [m] (the measured arm at
            reset).
    """

    dt: float
    p_B: np.ndarray
    R_B: np.ndarray
    r: np.ndarray
    a: np.ndarray
    R_D_B: np.ndarray
    pdot_Ed: np.ndarray
    sdot: np.ndarray
    plan: np.ndarray
    unclipped: np.ndarray
    reference: np.ndarray
    arm_before: np.ndarray


def _prev(x: np.ndarray, first: np.ndarray) -> np.ndarray:
    return np.vstack([first[None, :], x[:-1]])


def decompose(d: DeltaInputs) -> dict[str, np.ndarray]:
    """The six sources of ``Delta``, each (n, 3) [m/s], inertial frame (module docstring)."""
    dt = d.dt
    R_now = d.R_B[:-1]
    M = R_now @ d.R_D_B  # (n, 3, 3): Delta frame to inertial
    corr = d.unclipped - d.plan
    cut = d.unclipped - d.reference
    ref_prev = _prev(d.reference, d.arm_before)
    corr_prev = _prev(corr, np.zeros(3))
    cut_prev = _prev(cut, np.zeros(3))
    da = d.a[1:] - d.a[:-1]
    sdot_B, sdot_A = d.sdot[:, :3], d.sdot[:, 3:]

    def apply(v: np.ndarray) -> np.ndarray:
        """``v`` (n, 3) in the Delta frame, rotated into the inertial frame."""
        rotated: np.ndarray = np.einsum("nij,nj->ni", M, v)
        return rotated

    out = {
        "base": (d.p_B[1:] - d.p_B[:-1]) / dt - sdot_B,
        "rotation": np.einsum("nij,nj->ni", d.R_B[1:] - R_now, d.r[1:]) / dt,
        "servo": apply(da - (d.reference - ref_prev)) / dt,
        "qp": sdot_B + apply(sdot_A) - d.pdot_Ed,
        "correction": apply(corr - corr_prev) / dt,
        "clamp": -apply(cut - cut_prev) / dt,
    }
    return out


@dataclass(frozen=True)
class LawInputs:
    """What :func:`law_terms` needs of a preset-law run, one row per control step.

    Attributes:
        dt: control period [s].
        z: (n, 3) the true ``z = e - alpha`` [m] (``e`` from the true effector).
        z_law, sigma_law: (n, 3) the law's own ``z`` and ``sigma`` [m], from its measurement.
        p_O: (n, 3) the target [m]; ``alpha``: (n, 3) the preset trajectory [m].
        pdot_Ed: (n, 3) the law's command [m/s]; ``delta_hat``: (n, 3) the estimate it
            compensated [m/s].
        Lambda, K: (3,) the law's gains [1/s]; ``v_sat``: (3,) its anti-windup's speed limit
            [m/s] (``inf``: off); ``share``: (3,) the anchor's share (zeros: off).
        p_B_d: (n, 3) the base reference sent [m]; ``sdot_B``: (n, 3) the base's command [m/s].
    """

    dt: float
    z: np.ndarray
    z_law: np.ndarray
    sigma_law: np.ndarray
    p_O: np.ndarray
    alpha: np.ndarray
    pdot_Ed: np.ndarray
    delta_hat: np.ndarray
    Lambda: np.ndarray
    K: np.ndarray
    v_sat: np.ndarray
    share: np.ndarray
    p_B_d: np.ndarray
    sdot_B: np.ndarray


def law_terms(
    d: LawInputs,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The law's terms of the module docstring's second table: ``(on_z, on_integral,
    initial)``, each name's (n, 3) input to ``z`` [m/s] (added to ``Delta``) and to the
    integral [m s] (added to ``w_k+1``), and the true ``z``'s start (3,) [m], for
    :func:`z_shares`'s ``sources``, ``integral`` and ``initial``.

    The first period's anchor term is 0 (the reference before it is not recorded: it starts
    at the measured base, within its band), and the last period's reference term is 0 (no
    share depends on it).
    """
    dt, lam, k = d.dt, d.Lambda, d.K
    noise = d.z_law - d.z
    feed = d.pdot_Ed + lam * d.z_law + k * d.sigma_law + d.delta_hat  # pdot_O + alpha_dot
    steps = np.zeros_like(d.z)
    steps[:-1] = np.diff(d.p_O + d.alpha, axis=0) / dt
    reference = feed - steps
    reference[-1] = 0.0
    undelivered = np.clip(d.pdot_Ed, -d.v_sat, d.v_sat) - d.pdot_Ed
    moved = np.zeros_like(d.z)
    moved[1:] = d.p_B_d[1:] - d.p_B_d[:-1] - dt * d.sdot_B[1:]
    on_z = {"sensor": -(lam + k) * noise, "observer": -d.delta_hat, "reference": reference}
    on_integral = {
        "sensor": dt * noise,
        "anti_windup": -dt * undelivered / k,
        "anchor": -d.share * moved / k,
    }
    return on_z, on_integral, {"sensor": d.z[0]}


def z_shares(
    sources: dict[str, np.ndarray],
    Lambda: np.ndarray,
    K: np.ndarray,
    dt: float,
    integral: dict[str, np.ndarray] | None = None,
    initial: dict[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """Each source's share of ``z`` (n, 3) [m]: the source filtered through the preset law's
    error dynamics ``zdot = -Lambda z - K (z + Lambda w) + Delta``, ``wdot = z``, from rest
    (forward Euler at ``dt``, as the law is discretised; ``z_k`` is the value before the
    step's ``Delta_k`` acts). ``integral`` adds, by name, inputs to the integral
    (``w_k+1 = w_k + dt z_k + j_k``, [m s]; :func:`law_terms`), and ``initial`` a start
    ``z_0`` (3,) [m] (the response from rest otherwise); a name may have all three.

    Per axis that recursion is the linear filter ``z/Delta = dt (q^-1 - q^-2) / (1 - (a + 1)
    q^-1 + (a + dt^2 K Lambda) q^-2)``, ``a = 1 - dt (Lambda + K)``: ``z`` solves the lower
    triangular banded system ``z_k - (a + 1) z_{k-1} + (a + dt^2 K Lambda) z_{k-2} = dt
    (Delta_{k-1} - Delta_{k-2}) - dt K Lambda j_{k-2}``, solved for every source at once by
    :func:`scipy.linalg.solve_banded` (the same values as ``scipy.signal.lfilter`` to 1e-13
    relative, without the 1.5-2.8 s that importing ``scipy.signal`` cost every process here).
    """
    integral, initial = integral or {}, initial or {}
    names = list(dict.fromkeys([*sources, *integral, *initial]))
    if not sources and not integral:  # no input gives the run's length
        return {}
    lam, k = np.broadcast_to(Lambda, (3,)), np.broadcast_to(K, (3,))
    first = next(iter({**sources, **integral}.values()))
    none = np.zeros_like(first, dtype=float)
    stack = np.stack([sources.get(n, none) for n in names], axis=-1)  # (n, 3, S)
    jumps = np.stack([integral.get(n, none) for n in names], axis=-1)
    rhs = np.zeros_like(stack)
    rhs[1:] = dt * stack[:-1]
    rhs[2:] -= dt * stack[:-2] + (dt * k * lam)[None, :, None] * jumps[:-2]
    for i, name in enumerate(names):  # z_0 = c, z_1 = a c + dt u_0: rows 0 and 1
        if name in initial:
            rhs[0, :, i] += initial[name]
            rhs[1, :, i] -= initial[name]
    out = np.empty_like(stack)
    for ax in range(3):
        a = 1.0 - dt * (lam[ax] + k[ax])
        bands = np.ones((3, stack.shape[0]))  # the diagonal, then the two below it
        bands[1], bands[2] = -(a + 1.0), a + dt * dt * k[ax] * lam[ax]
        out[:, ax, :] = solve_banded((2, 0), bands, rhs[:, ax, :])
    return {n: out[:, :, i] for i, n in enumerate(names)}


def summarize(
    t: np.ndarray,
    sources: dict[str, np.ndarray],
    shares: dict[str, np.ndarray] | None,
    t_p: float,
) -> dict[str, Any]:
    """Per source over ``0 <= t <= t_p``: RMS and peak of ``||Delta_source||`` [m/s] and,
    where ``shares`` is given, the peak of ``||z_source||`` [m]; plus the same for the whole
    ``Delta`` (``total``: its share the sum of every share, the law's terms' too), and the
    peak share of each of the law's terms (:data:`LAW_TERMS`) in ``shares``."""
    window = t <= t_p
    total = np.sum(list(sources.values()), axis=0)
    result: dict[str, Any] = {}
    for name, z in (shares or {}).items():  # the law's terms: a share, no Delta
        if name not in sources:
            result[name] = {"z_peak_m": float(np.max(np.linalg.norm(z[window], axis=1)))}
    for name, v in [*sources.items(), ("total", total)]:
        norm = np.linalg.norm(v[window], axis=1)
        entry: dict[str, Any] = {
            "rms_m_s": float(np.sqrt(np.mean(norm**2))),
            "peak_m_s": float(np.max(norm)),
            "mean_m_s": float(np.mean(norm)),
        }
        if shares is not None:
            z = np.sum(list(shares.values()), axis=0) if name == "total" else shares[name]
            entry["z_peak_m"] = float(np.max(np.linalg.norm(z[window], axis=1)))
        result[name] = entry
    return result


__all__ = [
    "DELTA_SOURCES",
    "LAW_TERMS",
    "DeltaInputs",
    "LawInputs",
    "decompose",
    "law_terms",
    "summarize",
    "z_shares",
]
