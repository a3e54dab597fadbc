"""Shared problem factories for the test suite."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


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
