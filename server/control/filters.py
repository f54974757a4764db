"""Small discrete filters used on the control path (allocated once, updated every tick)."""

from __future__ import annotations

import math

import numpy as np


class LowPass:
    """First-order low-pass y += a (x - y), a = 1 - exp(-dt / tau); tau = 0 passes x through.

    Works on scalars or arrays; the first sample initialises the state (no start-up ramp).
    """

    def __init__(self, time_constant_s: float, dt_s: float) -> None:
        if dt_s <= 0.0:
            raise ValueError("LowPass needs dt_s > 0")
        self.dt_s = dt_s
        self.time_constant_s: float | None = None
        self.retune(time_constant_s)
        self.y: np.ndarray | None = None

    def retune(self, time_constant_s: float) -> None:
        """A new time constant; the state is kept (called every tick: the coefficient is worked out only on a
        change)."""
        if time_constant_s == self.time_constant_s:
            return
        if time_constant_s < 0.0:
            raise ValueError("LowPass needs time_constant_s >= 0")
        self.time_constant_s = time_constant_s
        self.a = 1.0 if time_constant_s == 0.0 else 1.0 - math.exp(-self.dt_s / time_constant_s)

    def __call__(self, x: np.ndarray | float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        self.y = x.copy() if self.y is None else self.y + self.a * (x - self.y)
        return self.y

    def reset(self, x: np.ndarray | float) -> None:
        self.y = np.asarray(x, dtype=float).copy()


class RunningStats:
    """Welford's running mean and standard deviation of a vector signal."""

    def __init__(self, n: int) -> None:
        self.count = 0
        self.mean = np.zeros(n)
        self._m2 = np.zeros(n)

    def add(self, x: np.ndarray) -> None:
        self.count += 1
        delta = x - self.mean
        self.mean += delta / self.count
        self._m2 += delta * (x - self.mean)

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(self._m2 / max(self.count - 1, 1))
