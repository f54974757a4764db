"""Cartesian impedance at the tool tip: a spring-damper on position and orientation error.

Wrench F = [K_p (p* - p) - D_p v ;  K_r log(R* R^T) - D_r w] in the world frame, with the
damping set from the stiffness and an apparent mass so the response is near critical.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..config import ControllerConfig


class CartesianImpedance:
    def __init__(self, cfg: ControllerConfig) -> None:
        zeta = cfg.damping_ratio
        self.k_pos = np.full(3, cfg.k_pos_n_m)
        self.d_pos = np.full(3, 2.0 * zeta * math.sqrt(cfg.k_pos_n_m * cfg.apparent_mass_kg))
        self.k_rot = cfg.k_rot_nm_rad
        self.d_rot = 2.0 * zeta * math.sqrt(cfg.k_rot_nm_rad * cfg.apparent_inertia_kgm2)

    def wrench(self, pos_m: np.ndarray, rot: np.ndarray, twist: np.ndarray,
               pos_ref_m: np.ndarray, rot_ref: np.ndarray) -> np.ndarray:
        """World-frame wrench (force; torque) that pulls the tip toward the reference pose."""
        force = self.k_pos * (pos_ref_m - pos_m) - self.d_pos * twist[:3]
        torque = self.k_rot * pin.log3(rot_ref @ rot.T) - self.d_rot * twist[3:]
        return np.concatenate([force, torque])
