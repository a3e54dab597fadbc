"""Shared problem factories for the test suite."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from casadi_am.codegen.mcu import mcu_tools_available
from casadi_am.sim.scenario import Scenario, parse_scenario

STATIC_POINT_FILE = Path(__file__).parents[1] / "casadi_am" / "scenarios" / "static-point.toml"

MCU = pytest.mark.skipif(
    not mcu_tools_available(),
    reason="arm-none-eabi-gcc, newlib and qemu-system-arm are system tools, not Python "
    "dependencies (.ci/run installs them)",
)
"""Marks a test that builds for the Cortex-M7 and runs on QEMU."""


def random_rotation(rng: np.random.Generator, max_angle: float = 0.5) -> np.ndarray:
    """A random attitude within ``max_angle`` [rad] of level."""
    return Rotation.from_rotvec(rng.uniform(-1, 1, 3) * max_angle / np.sqrt(3)).as_matrix()


def fd_jacobian(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central finite-difference Jacobian of ``f`` at ``x``."""
    fx = np.asarray(f(x), dtype=float)
    J = np.zeros((fx.size, x.size))
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        J[:, i] = (np.asarray(f(x + e)) - np.asarray(f(x - e))).ravel() / (2 * h)
    return J


def allocation_problems(n: int = 40, seed: int = 0):
    """``n`` allocation QPs (with their kinds) from the benchmark's case generator."""
    from casadi_am.allocation import ReferenceAllocator
    from casadi_am.bench.cases import allocation_cases

    al = ReferenceAllocator(backend="quadprog")
    out = []
    for case in allocation_cases(n, al.limits, al.robot.arm.ik, seed=seed, dt=al.dt):
        al.s_d, al.sdot_prev = case.s, case.sdot_prev
        out.append((case, al.build_qp(case.R_B, case.omega, case.q, case.pdot_Ed)))
    return out


def move_task(dx: float, t_p: float):
    """Static point with a target ``dx`` [m] along x from the start, ``rho0 = 2 |e0|`` (at
    least ``|e0| + 2 rho_inf``), at preset time ``t_p``, simulated for ``t_p + 7`` s."""
    from dataclasses import replace

    from casadi_am.sim import load_scenario

    sc = load_scenario("static-point")
    target = sc.start + np.array([dx, 0.0, 0.0])
    e = np.abs(sc.start - target)
    rho0 = np.maximum(2 * e, e + 2 * sc.rho_inf)
    return replace(sc, target=target, t_p=t_p, rho0=rho0, duration=t_p + 7.0)


def static_point_with(**tables: Any) -> Scenario:
    """static-point's file with ``tables`` added or replaced whole (``None`` removes one),
    as a scenario file named ``mine.toml``."""
    data = tomllib.loads(STATIC_POINT_FILE.read_text())
    data.update(tables)
    return parse_scenario(data, "mine.toml")
