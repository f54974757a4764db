"""Cartesian impedance at the tool tip: a spring-damper on position and orientation error.

Wrench F = [K_p (p* - p) + D_p (v* - v) ;  K_r log(R* R^T) + D_r (w* - w)] in the world frame, with
the damping set from the stiffness and an apparent mass so the response is near critical. The
orientation damps the rate error against a feed-forward turn rate w* of the reference, the
position against the reference's velocity v* (0 when none is given): damping the absolute rate
of a turning reference holds the tool back by w D_r / K_r (0.8 deg behind a reference turning
14 deg/s with K_r 60 N m/rad, D_r 3.5 N m s), and of a moving one by v D / K (3.9 mm and a
7.7 N drag at 50 mm/s with K 2000 N/m, D 155 N s/m).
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
               pos_ref_m: np.ndarray, rot_ref: np.ndarray, omega_ref_rad_s: np.ndarray | None = None,
               vel_ref_m_s: np.ndarray | None = None) -> np.ndarray:
        """World-frame wrench (force; torque) that pulls the tip toward the reference pose.

        ``omega_ref_rad_s`` and ``vel_ref_m_s`` are the reference's feed-forward angular (rad/s) and
        linear (m/s) velocities, world frame; without them the damping acts on the absolute rates.
        """
        vel_err = -twist[:3] if vel_ref_m_s is None else vel_ref_m_s - twist[:3]
        force = self.k_pos * (pos_ref_m - pos_m) + self.d_pos * vel_err
        rate_err = -twist[3:] if omega_ref_rad_s is None else omega_ref_rad_s - twist[3:]
        torque = self.k_rot * pin.log3(rot_ref @ rot.T) + self.d_rot * rate_err
        return np.concatenate([force, torque])
