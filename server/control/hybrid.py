"""The hybrid torque law in the task frame whose z is the pressing direction e_n.

    tau = J^T [ S_t F_imp + e_n F_pd ; tau_rot ] + tau_null + tau_guard + tau_f(dq*) + g(q) + c(q, dq)

with S_t = I - e_n e_n^T selecting the tangential plane for the Cartesian impedance
F_imp = K (p* - p) - D v, S_n = e_n e_n^T selecting the normal for the admittance's inner PD
force F_pd (N, positive pressing), the orientation impedance tau_rot holding the tool on the
reference (and following its feed-forward turn rate), the dynamically consistent null-space
posture, the joint guard, the nominal joint friction tau_f along the desired joint motion, and
gravity and Coriolis from the controller's own model. The limiter is applied by the caller.
"""

from __future__ import annotations

import numpy as np

from ..config import ControllerConfig
from .friction import JointFrictionCompensation
from .impedance import CartesianImpedance
from .limits import JointGuard
from .model import ArmState
from .nullspace import NullSpacePosture


class HybridTorque:
    def __init__(self, cfg: ControllerConfig, q_rest_rad: np.ndarray, q_lower_rad: np.ndarray,
                 q_upper_rad: np.ndarray) -> None:
        self.impedance = CartesianImpedance(cfg)
        self.posture = NullSpacePosture(cfg, q_rest_rad)
        self.guard = JointGuard(cfg, q_lower_rad, q_upper_rad)
        self.friction = JointFrictionCompensation(cfg.friction, len(q_rest_rad))

    def wrench(self, arm: ArmState, twist: np.ndarray, axis: np.ndarray, pos_ref_m: np.ndarray,
               rot_ref: np.ndarray, force_normal_n: float, omega_ref_rad_s: np.ndarray | None = None,
               vel_ref_m_s: np.ndarray | None = None) -> np.ndarray:
        """Task wrench at the tool centre point (world frame): tangential impedance + normal force + orientation."""
        w = self.impedance.wrench(arm.centre_pos_m, arm.tip_rot, twist, pos_ref_m, rot_ref, omega_ref_rad_s,
                                  vel_ref_m_s)
        w[:3] = w[:3] - np.dot(w[:3], axis) * axis + force_normal_n * axis
        return w

    def torque(self, arm: ArmState, q: np.ndarray, dq: np.ndarray, wrench: np.ndarray,
               dq_desired: np.ndarray | None = None) -> np.ndarray:
        """Joint torques (N m) before the limiter; friction is compensated along ``dq_desired`` (rad/s)."""
        tau = (
            arm.jacobian.T @ wrench
            + self.posture.torque(q, dq, arm.jacobian, arm.mass_matrix)
            + self.guard.torque(q, dq)
            + arm.gravity_nm
            + arm.coriolis_nm
        )
        if dq_desired is not None:
            tau += self.friction.torque(dq_desired)
        return tau

    def stop_torque(self, arm: ArmState, dq: np.ndarray, damping_nms_rad: float) -> np.ndarray:
        """Emergency stop: hold the arm up and brake every joint."""
        return arm.gravity_nm - damping_nms_rad * dq
