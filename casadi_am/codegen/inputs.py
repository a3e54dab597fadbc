"""The input sets a generated step is checked on (``casadi-am codegen --check``).

- :func:`random_inputs`: the stress set of the difference check, as a controller meets it
  in flight at its busiest: attitudes within 0.4 rad of level, joints anywhere in the arm
  box, commands up to 3 m/s (saturating), states inside and just outside their limits;
- :func:`flight_inputs`: what a flight can also produce and the random set never reaches,
  one kind per input set in turn (:data:`FLIGHT_KINDS`): attitudes at the flight
  controller's tilt limit and past it, attitudes near the pitch singularity, a previous
  command outside its velocity box, saturating commands, huge finite values. On these the
  check asks for the model's answer *and* for every command inside its physical limits,
  whatever the step's status (:func:`limit_violation`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..model.platform import FLIGHT_CONTROLLER_TILT
from ..native.generate import nominal_inputs
from ..native.options import GeneratedCode

FLIGHT_KINDS = ("tilt", "near-singular", "previous outside its box", "saturating", "huge")
"""The kinds of :func:`flight_inputs`, cycled through in this order."""
PREVIOUS_OUTSIDE = 1.3
"""How far outside its velocity box a previous command goes (times the limit): a command
held from a faster mode, or a state restored from another controller."""
HUGE = 1e6
"""A huge but finite value [m/s, m] (a corrupted or unscaled measurement)."""
LIMIT_TOLERANCE = 1e-9
"""Rounding allowed on the velocity limit in the property check [m/s]."""


def random_inputs(gen: GeneratedCode, n: int, seed: int = 0) -> list[list[np.ndarray]]:
    """``n`` random input sets (see the module docstring)."""
    rng = np.random.default_rng(seed)
    robot, limits = gen.robot, gen.limits
    names = gen.function.name_in()
    base = nominal_inputs(gen.function, robot, limits)
    sets = []
    for _ in range(n):
        vals = {nm: v.copy() for nm, v in zip(names, base, strict=True)}
        vals["R_B"] = Rotation.from_rotvec(rng.uniform(-0.23, 0.23, 3)).as_matrix()
        vals["omega"] = rng.normal(scale=0.3, size=3)
        arm = rng.uniform(limits.arm_lower, limits.arm_upper)
        vals["q"] = robot.arm.ik(arm)
        s = np.concatenate([rng.uniform(-3, 3, 3) * [1, 1, 0] + [0, 0, -2.4], arm])
        # The measured base near its reference, sometimes outside the anchoring band.
        vals["p_B"] = s[:3] + rng.normal(scale=0.05, size=3)
        if rng.uniform() < 0.2:
            s[3 + int(rng.integers(3))] += 0.01  # outside the arm box: conflict resolution
        vals["s"] = s
        vals["sdot_prev"] = rng.uniform(-1, 1, 6) * 0.4
        if "pdot_Ed" in vals:
            vals["pdot_Ed"] = rng.normal(scale=1.0, size=3)
        if "p_E" in vals:
            vals["t"] = np.array([rng.uniform(0, 8)])
            vals["p_E"] = rng.normal(scale=0.5, size=3) + np.array([0.0, 0.0, -2.0])
            vals["p_O"] = rng.normal(scale=0.5, size=3) + np.array([0.0, 0.0, -2.0])
            vals["z_int"] = rng.normal(scale=0.01, size=3)
            vals["e0"] = rng.normal(scale=0.5, size=3)
            vals["decay"] = np.array([rng.uniform(0.5, 2.0)])
            vals["b"] = vals["decay"][0] * vals["e0"]
            vals["c"] = rng.uniform(0.5, 3.0, 3)
        if "eso" in vals:  # the controller's observer: near the error, a small estimate
            e = vals["p_E"] - vals["p_O"]
            vals["eso"] = np.concatenate([e + rng.normal(0, 0.01, 3), rng.normal(0, 0.05, 3)])
        sets.append([vals[nm] for nm in names])
    return sets


def _push(
    vals: dict[str, np.ndarray], kind: str, rng: np.random.Generator, v_max: np.ndarray
) -> None:
    """Make one input set ``vals`` of :func:`random_inputs` one of :data:`FLIGHT_KINDS`
    (``v_max`` (6,) the step's velocity limits [m/s])."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    if kind == "tilt":  # 0.8 to 1.3 times the flight controller's limit
        angle = rng.uniform(0.8, 1.3) * FLIGHT_CONTROLLER_TILT
        vals["R_B"] = Rotation.from_rotvec(axis * angle).as_matrix()
    elif kind == "near-singular":  # pitch within 1e-3 rad of 90 deg, either way
        pitch = np.sign(rng.uniform(-1, 1)) * (np.pi / 2 - rng.uniform(0, 1e-3))
        yaw, roll = rng.uniform(-np.pi, np.pi), rng.uniform(-0.3, 0.3)
        vals["R_B"] = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    elif kind == "previous outside its box":
        vals["sdot_prev"] = rng.uniform(-1, 1, 6) * PREVIOUS_OUTSIDE * v_max
    elif kind == "saturating":  # far beyond every speed, and the previous command at a limit
        if "pdot_Ed" in vals:
            vals["pdot_Ed"] = axis * rng.uniform(5, 30)
        if "p_O" in vals:
            vals["p_O"] = vals["p_E"] + axis * rng.uniform(5, 30)
        vals["sdot_prev"] = np.sign(rng.uniform(-1, 1, 6)) * v_max
    else:  # huge
        if "pdot_Ed" in vals:
            vals["pdot_Ed"] = axis * HUGE
        if "p_O" in vals:
            vals["p_O"] = axis * HUGE
        vals["omega"] = axis * rng.uniform(1, 10)


def flight_inputs(gen: GeneratedCode, n: int, seed: int = 0) -> list[list[np.ndarray]]:
    """``n`` input sets of the kinds :data:`FLIGHT_KINDS` (see the module docstring); half of
    them also with the previous command outside its box."""
    rng = np.random.default_rng(seed + 1000)
    names = gen.function.name_in()
    sets = []
    for k, args in enumerate(random_inputs(gen, n, seed)):
        vals = dict(zip(names, args, strict=True))
        kind = FLIGHT_KINDS[k % len(FLIGHT_KINDS)]
        _push(vals, kind, rng, gen.limits.v_max)
        if kind != "saturating" and rng.uniform() < 0.5:
            _push(vals, "previous outside its box", rng, gen.limits.v_max)
        sets.append([vals[nm] for nm in names])
    return sets


def limit_violation(gen: GeneratedCode, outputs: list[list[np.ndarray]]) -> float:
    """The largest excess of a command over its velocity limit, ``max(|sdot| - v_max, 0)``
    over every output set ``outputs`` (of :func:`~casadi_am.codegen.check.run_compiled`)
    [m/s]; NaN where a command is not finite."""
    i = gen.function.name_out().index("sdot")
    v_max = gen.limits.v_max
    worst = 0.0
    for out in outputs:
        sdot = np.asarray(out[i], dtype=float)
        if not np.all(np.isfinite(sdot)):
            return float("nan")
        worst = max(worst, float(np.max(np.abs(sdot) - v_max)))
    return worst


__all__ = [
    "FLIGHT_KINDS",
    "HUGE",
    "LIMIT_TOLERANCE",
    "PREVIOUS_OUTSIDE",
    "flight_inputs",
    "limit_violation",
    "random_inputs",
]
