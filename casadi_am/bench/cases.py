"""A reproducible set of allocation problems for benchmarks and tests.

Each case is one allocator state (reference ``s_d``, previous command) and one set of
measurements and command. The mix covers what the controller meets: ordinary tracking,
commands large enough to saturate the velocity bounds, states near a position limit while
moving towards it (acceleration and position conflict), and states outside the position box
(position-velocity conflict).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..allocation.limits import Limits
from ..model.platform import CONTROL_PERIOD

KINDS = ("nominal", "saturating", "near_limit", "outside_box")


@dataclass(frozen=True)
class AllocationCase:
    """Inputs of one allocation step (see :func:`casadi_am.allocation_qp_function`)."""

    kind: str
    R_B: np.ndarray
    omega: np.ndarray
    q: np.ndarray
    s: np.ndarray
    sdot_prev: np.ndarray
    pdot_Ed: np.ndarray


def allocation_cases(
    n: int,
    limits: Limits,
    q_of: Callable[[np.ndarray], np.ndarray],
    seed: int = 0,
    dt: float = CONTROL_PERIOD,
) -> list[AllocationCase]:
    """``n`` cases, a quarter of each kind, reproducible from ``seed``.

    Args:
        n: number of cases.
        limits: the physical limits the cases are drawn against.
        q_of: callable mapping an arm position (3,) [m] to joint angles (3,) [rad].
        seed: random seed.
        dt: control period used to place "near limit" states [s].
    """
    rng = np.random.default_rng(seed)
    lo, hi = limits.s_min, limits.s_max
    base_lo, base_hi = np.maximum(lo[:3], -3.0), np.minimum(hi[:3], -0.5)
    cases = []
    for i in range(n):
        kind = KINDS[i % len(KINDS)]
        R = Rotation.from_rotvec(rng.uniform(-0.25, 0.25, 3)).as_matrix()
        omega = rng.normal(scale=0.3, size=3)
        s = np.concatenate([rng.uniform(base_lo, base_hi), rng.uniform(lo[3:], hi[3:])])
        sdot_prev = rng.uniform(-0.5, 0.5, 6) * limits.v_max
        pdot = rng.normal(scale=0.3, size=3)
        if kind == "saturating":
            pdot = rng.normal(scale=3.0, size=3)
        elif kind == "near_limit":
            axes = rng.choice(6, size=2, replace=False)
            for ax in axes:
                upper = rng.uniform() < 0.5
                s[ax] = (
                    (hi[ax] - 0.3 * dt * limits.v_max[ax])
                    if upper
                    else (lo[ax] + 0.3 * dt * limits.v_max[ax])
                )
                sdot_prev[ax] = (1 if upper else -1) * limits.v_max[ax]
            pdot = rng.normal(scale=1.0, size=3)
        elif kind == "outside_box":
            ax = int(rng.integers(3, 6))
            s[ax] = hi[ax] + rng.uniform(0.01, 0.02)
        q = np.asarray(q_of(np.clip(s[3:], lo[3:], hi[3:])), dtype=float)
        cases.append(AllocationCase(kind, R, omega, q, s, sdot_prev, pdot))
    return cases


__all__ = ["KINDS", "AllocationCase", "allocation_cases"]
