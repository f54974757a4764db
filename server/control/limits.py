"""Torque magnitude and torque-rate limits, applied last so no term can exceed them."""

from __future__ import annotations

import numpy as np

from ..config import ControllerConfig


class TorqueLimiter:
    def __init__(self, cfg: ControllerConfig, dt_s: float, tau0_nm: np.ndarray) -> None:
        self.tau_max = np.asarray(cfg.tau_max_nm, dtype=float)
        self.max_step = cfg.tau_rate_max_nm_s * dt_s
        self.prev = np.clip(np.asarray(tau0_nm, dtype=float), -self.tau_max, self.tau_max)

    def apply(self, tau_nm: np.ndarray) -> np.ndarray:
        step = np.clip(tau_nm - self.prev, -self.max_step, self.max_step)
        self.prev = np.clip(self.prev + step, -self.tau_max, self.tau_max)
        return self.prev.copy()
