"""Dynamically consistent null-space posture: pulls the elbow toward a rest posture without
disturbing the tool (the torque is projected through N^T = I - J^T (J M^-1 J^T)^-1 J M^-1)."""

from __future__ import annotations

import numpy as np

from ..config import ControllerConfig


class NullSpacePosture:
    def __init__(self, cfg: ControllerConfig, q_rest_rad: np.ndarray) -> None:
        self.k = cfg.k_null_nm_rad
        self.d = cfg.d_null_nms_rad
        self.q_rest = np.asarray(q_rest_rad, dtype=float)

    def torque(self, q: np.ndarray, dq: np.ndarray, jac: np.ndarray, mass: np.ndarray) -> np.ndarray:
        m_inv = np.linalg.inv(mass)
        lam = np.linalg.inv(jac @ m_inv @ jac.T + 1e-6 * np.eye(jac.shape[0]))
        projector_t = np.eye(len(q)) - jac.T @ lam @ jac @ m_inv
        return projector_t @ (self.k * (self.q_rest - q) - self.d * dq)
