"""The torque law: tau = J^T F_imp + tau_null + g(q) + c(q, dq), then torque limits.

First form: the tool tip follows the operator's x-y reference at a hover height above the
surface, pointing straight down. The normal direction is one term of the wrench so that the
force-controlled normal (admittance) replaces it without touching the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..sim.robot import RobotState
from .impedance import CartesianImpedance
from .limits import TorqueLimiter
from .model import ArmModel
from .nullspace import NullSpacePosture

TOOL_DOWN = np.diag([1.0, -1.0, -1.0])  # tool z along world -z, hand x along world x


@dataclass
class ControlOutput:
    tau_nm: np.ndarray
    tip_pos_m: np.ndarray
    tip_rot: np.ndarray
    ref_pos_m: np.ndarray


class Controller:
    """Numbers in (joint state, x-y reference), torques out; no MuJoCo, no HTTP."""

    def __init__(self, cfg: Config, model: ArmModel, q0_rad: np.ndarray) -> None:
        self.cfg = cfg
        self.model = model
        self.impedance = CartesianImpedance(cfg.controller)
        self.posture = NullSpacePosture(cfg.controller, q0_rad)
        arm = model.compute(q0_rad, np.zeros(model.nq))
        self.limiter = TorqueLimiter(cfg.controller, cfg.sim.timestep_s, arm.gravity_nm)
        self.hover_z_m = cfg.surface.height_m + cfg.controller.hover_height_m

    def step(self, state: RobotState, ref_xy_m: np.ndarray) -> ControlOutput:
        q, dq = state.q_rad, state.dq_rad_s
        arm = self.model.compute(q, dq)
        twist = arm.jacobian @ dq
        ref = np.array([ref_xy_m[0], ref_xy_m[1], self.hover_z_m])
        wrench = self.impedance.wrench(arm.tip_pos_m, arm.tip_rot, twist, ref, TOOL_DOWN)
        tau = (
            arm.jacobian.T @ wrench
            + self.posture.torque(q, dq, arm.jacobian, arm.mass_matrix)
            + arm.gravity_nm
            + arm.coriolis_nm
        )
        return ControlOutput(self.limiter.apply(tau), arm.tip_pos_m, arm.tip_rot, ref)


def home_configuration(cfg: Config, model: ArmModel) -> np.ndarray:
    """Joint angles that put the tool at the hover height over the workspace centre."""
    ws = cfg.workspace
    target = np.array([(ws.x_min_m + ws.x_max_m) / 2, (ws.y_min_m + ws.y_max_m) / 2,
                       cfg.surface.height_m + cfg.controller.hover_height_m])
    return model.solve_ik(target, TOOL_DOWN, np.asarray(cfg.sim.q_home_rad))
