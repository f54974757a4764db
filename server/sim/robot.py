"""``SimRobot``: the simulated Panda behind the small robot interface the runtime drives.

A real arm would implement the same three calls (read the joint state and wrench, write
torques, advance one control period), so the controller and runtime never see MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from ..config import Config
from .scene import Scene, build_scene


@dataclass
class RobotState:
    """What a torque-controlled arm reports each period."""

    t_s: float
    q_rad: np.ndarray
    dq_rad_s: np.ndarray
    wrench_sensor: np.ndarray  # (6,) force N, torque N m the flange exerts on the tool, sensor frame (z toward the tip)


class Robot(Protocol):
    n_joints: int

    def read(self) -> RobotState: ...

    def command(self, tau_nm: np.ndarray) -> None: ...

    def advance(self) -> None: ...


class SimRobot:
    """MuJoCo plant: torques in, joint state and F/T reading out, 1 ms per ``advance``."""

    n_joints = 7

    def __init__(self, cfg: Config, q0_rad: np.ndarray, scene: Scene | None = None) -> None:
        self.scene = scene or build_scene(cfg)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.data.qpos[self.scene.arm_qpos_adr] = q0_rad
        mujoco.mj_forward(self.model, self.data)
        self._tau_lo = self.model.actuator_ctrlrange[:, 0].copy()
        self._tau_hi = self.model.actuator_ctrlrange[:, 1].copy()

    def read(self) -> RobotState:
        d, s = self.data, self.scene
        wrench = np.concatenate([d.sensordata[s.force_adr:s.force_adr + 3], d.sensordata[s.torque_adr:s.torque_adr + 3]])
        return RobotState(
            t_s=float(d.time),
            q_rad=d.qpos[s.arm_qpos_adr].copy(),
            dq_rad_s=d.qvel[s.arm_dof_adr].copy(),
            wrench_sensor=wrench,
        )

    def command(self, tau_nm: np.ndarray) -> None:
        self.data.ctrl[:] = np.clip(tau_nm, self._tau_lo, self._tau_hi)

    def advance(self) -> None:
        mujoco.mj_step(self.model, self.data)

    # Ground truth, for tests, metrics and the renderer only; the controller never calls these.
    def qpos(self) -> np.ndarray:
        return self.data.qpos.copy()

    def true_tip_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.scene.tool_tip_site].copy()

    def true_contact_force_n(self) -> float:
        """Normal force between the swab tip and the surface, from MuJoCo's contacts."""
        d, s = self.data, self.scene
        total = 0.0
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            if {c.geom1, c.geom2} == {s.tip_geom, s.surface_geom}:
                mujoco.mj_contactForce(self.model, d, i, f6)
                total += f6[0]
        return total
