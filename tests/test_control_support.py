"""A headless controller + simulator episode shared by the control tests (no tests here)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from touchteleop.config import Config
from touchteleop.control.controller import Controller, home_configuration
from touchteleop.control.model import ArmModel
from touchteleop.sim.robot import SimRobot


@dataclass
class Episode:
    cfg: Config
    robot: SimRobot
    controller: Controller
    ref_xy: np.ndarray
    modes: list[str] = field(default_factory=list)
    true_force_n: list[float] = field(default_factory=list)
    tip_z_m: list[float] = field(default_factory=list)
    max_torque_nm: np.ndarray = field(default_factory=lambda: np.zeros(7))
    max_torque_rate_nm_s: float = 0.0
    _prev_tau: np.ndarray | None = None

    def step(self) -> None:
        state = self.robot.read()
        out = self.controller.step(state, self.ref_xy)
        self.robot.command(out.tau_nm)
        self.robot.advance()
        applied = self.robot.applied_torque_nm()
        self.max_torque_nm = np.maximum(self.max_torque_nm, np.abs(applied))
        if self._prev_tau is not None:
            rate = float(np.abs(applied - self._prev_tau).max()) / self.cfg.sim.timestep_s
            self.max_torque_rate_nm_s = max(self.max_torque_rate_nm_s, rate)
        self._prev_tau = applied
        self.modes.append(f"{out.mode}/{out.phase}")
        self.true_force_n.append(self.robot.true_contact_force_n())
        self.tip_z_m.append(float(self.robot.true_tip_pos()[2]))

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.cfg.sim.timestep_s))):
            self.step()


def new_episode(cfg: Config) -> Episode:
    arm = ArmModel(cfg)
    q0 = home_configuration(cfg, arm)
    robot = SimRobot(cfg, q0)
    return Episode(cfg, robot, Controller(cfg, arm, q0), arm.tip_pose(q0).translation[:2].copy())


def run_until_regulate(cfg: Config, timeout_s: float) -> Episode:
    ep = new_episode(cfg)
    while ep.controller.phase.value != "regulate":
        ep.step()
        if ep.robot.data.time > timeout_s:
            raise AssertionError(f"no regulated contact within {timeout_s} s (mode {ep.modes[-1]})")
    return ep
