"""Sensor noise and wind, drawn from one seeded generator so every run is reproducible.

Noise (zero-mean Gaussian, the paper's Section V): GPS / motion capture 0.01 cm on the
positions the controllers measure (base and end-effector), gyroscope 0.02 rad/s on the
angular velocity, accelerometer 0.04 m/s^2. The accelerometer enters through the flight
controller's velocity estimate: a first-order filter with time constant ``tau_v`` driven by
white acceleration noise of density ``sigma_a`` [m/s^2 per sqrt(Hz)] has the steady-state
deviation ``sigma_v = sigma_a * sqrt(tau_v / 2)``, which is the velocity noise used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the measurement noise.

    Attributes:
        position: GPS / motion-capture position [m] (paper: 0.01 cm).
        gyro: gyroscope [rad/s] (paper: 0.02).
        accel: accelerometer [m/s^2] (paper: 0.04).
        velocity_filter: time constant of the flight controller's velocity filter [s].
        joint: servo encoder [rad].
    """

    position: float = 1e-4
    gyro: float = 0.02
    accel: float = 0.04
    velocity_filter: float = 0.1
    joint: float = 0.0

    def scaled(self, factor: float) -> SensorNoise:
        """Every standard deviation multiplied by ``factor`` (>= 0)."""
        if not (np.isfinite(factor) and factor >= 0.0):
            raise ConfigurationError(f"noise factor {factor!r}: expected a number >= 0")
        return SensorNoise(
            self.position * factor,
            self.gyro * factor,
            self.accel * factor,
            self.velocity_filter,
            self.joint * factor,
        )

    @property
    def velocity(self) -> float:
        """Standard deviation of the velocity estimate [m/s] (module docstring)."""
        return self.accel * float(np.sqrt(self.velocity_filter / 2.0))


@dataclass(frozen=True)
class Wind:
    """Wind: a constant part plus gusts (Ornstein-Uhlenbeck, per axis).

    Attributes:
        mean: (3,) constant wind velocity [m/s], inertial frame.
        gust_std: stationary standard deviation of the gusts [m/s].
        gust_time: correlation time of the gusts [s].
    """

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std: float = 0.0
    gust_time: float = 2.0

    def series(self, n: int, dt: float, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) the wind over ``n`` periods of ``dt`` [s], from a zero gust: the mean plus
        the gust after each :meth:`step`, drawn from ``rng`` in the Python loop's order
        (without gusts no draw: the mean repeated)."""
        mean = np.asarray(self.mean, dtype=float)
        if self.gust_std == 0.0:
            return np.tile(mean, (n, 1))
        out, gust = np.empty((n, 3)), np.zeros(3)
        for k in range(n):
            gust = self.step(gust, dt, rng)
            out[k] = mean + gust
        return out

    def step(self, gust: np.ndarray, dt: float, rng: np.random.Generator) -> np.ndarray:
        """Advance the gust state by ``dt`` [s] (exact discretisation of the OU process)."""
        if self.gust_std == 0.0:
            return gust
        a = np.exp(-dt / self.gust_time)
        nxt: np.ndarray = a * gust + self.gust_std * np.sqrt(1.0 - a * a) * rng.standard_normal(3)
        return nxt


__all__ = ["SensorNoise", "Wind"]
