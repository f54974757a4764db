"""``SimRobot``: the simulated Panda behind the small robot interface the runtime drives.

It implements ``robot.interface.Robot`` (read the joint state and wrench, write torques,
advance one control period), so the controller and runtime never see MuJoCo.

With ``sim.plant_mismatch`` every arm joint also has Coulomb friction loss, applied here as
tau_f = -F_c tanh(dq / dq_s). (MuJoCo's own ``frictionloss`` constraint, pressing on a
near-rigid contact, leaves the split of the push between joint friction and contact
statically undetermined, and the solver flipped it from step to step: measured one-step
0 N / 2 N spikes of the contact force at a steady 1 N press.) The tip's friction on the
surface is applied here too, for the same kind of reason (``friction``).

The wrench it reports is a sensor's, not the simulator's: a constant bias, seeded white
noise and a transport delay of whole timesteps (``sensor`` config) sit between MuJoCo's
force/torque site and the caller. The ground-truth helpers below are for tests, checks and
metrics only.
"""

from __future__ import annotations

from collections import deque

import mujoco
import numpy as np

from ..config import Config
from ..robot.interface import LinkStats, RobotState
from ..robot.limits import robot_limits
from .friction import TipFriction
from .scene import Scene, build_scene


class SimRobot:
    """MuJoCo plant: torques in, joint state and F/T reading out, 1 ms per ``advance``."""

    n_joints = 7
    adds_gravity = False  # its motors apply exactly the commanded torque

    def __init__(self, cfg: Config, q0_rad: np.ndarray, scene: Scene | None = None) -> None:
        self.limits = robot_limits(cfg, "sim")
        self.stats = LinkStats()
        self.scene = scene or build_scene(cfg)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.data.qpos[self.scene.arm_qpos_adr] = q0_rad
        mujoco.mj_forward(self.model, self.data)
        self._tau_lo = self.model.actuator_ctrlrange[:, 0].copy()
        self._tau_hi = self.model.actuator_ctrlrange[:, 1].copy()
        mismatch = cfg.sim.plant_mismatch
        self._friction_nm = np.asarray(cfg.sim.joint_frictionloss_nm if mismatch else [0.0] * 7, dtype=float)
        self._friction_speed = cfg.sim.friction_smoothing_rad_s
        self.tip_friction = TipFriction(self.model, self.scene.tip_geom, self.scene.surface_geom,
                                        cfg.surface.friction, cfg.surface.friction_slip_speed_m_s)
        sensor = cfg.sensor
        self._rng = np.random.default_rng(sensor.seed)
        self._noise_std = np.array([sensor.noise_force_n] * 3 + [sensor.noise_torque_nm] * 3)
        self._bias = np.asarray(sensor.bias, dtype=float)
        delay_steps = int(round(sensor.delay_ms * 1e-3 / cfg.sim.timestep_s))
        self._wrench_line: deque[np.ndarray] = deque(maxlen=delay_steps + 1)
        self._push_wrench()

    def read(self) -> RobotState:
        d, s = self.data, self.scene
        wrench = self._wrench_line[0] + self._bias + self._rng.normal(0.0, 1.0, 6) * self._noise_std
        return RobotState(
            t_s=float(d.time),
            q_rad=d.qpos[s.arm_qpos_adr].copy(),
            dq_rad_s=d.qvel[s.arm_dof_adr].copy(),
            wrench_sensor=wrench,
        )

    def command(self, tau_nm: np.ndarray) -> None:
        self.data.ctrl[:] = np.clip(tau_nm, self._tau_lo, self._tau_hi)

    def advance(self) -> None:
        dq = self.data.qvel[self.scene.arm_dof_adr]
        self.data.qfrc_applied[self.scene.arm_dof_adr] = -self._friction_nm * np.tanh(dq / self._friction_speed)
        self.tip_friction.apply(self.data)
        mujoco.mj_step(self.model, self.data)
        self._push_wrench()

    def recover(self) -> None:
        """Nothing to recover: the simulated arm never stops itself."""

    def close(self) -> None:
        """Nothing to release: the plant lives in this process."""

    def _push_wrench(self) -> None:
        """Queue the site's true wrench; ``read`` returns the one ``delay_ms`` old.

        ``mj_step`` evaluates sensors before it integrates, so even with no delay the reading
        is one timestep old, as a sampled sensor's would be.
        """
        d, s = self.data, self.scene
        self._wrench_line.append(np.concatenate([d.sensordata[s.force_adr:s.force_adr + 3],
                                                 d.sensordata[s.torque_adr:s.torque_adr + 3]]))

    # Ground truth, for tests, metrics and the renderer only; the controller never calls these.
    def qpos(self) -> np.ndarray:
        return self.data.qpos.copy()

    @property
    def nq(self) -> int:
        """Length of the simulator's position vector (the arm's joints and the surface's slide)."""
        return self.model.nq

    def copy_qpos(self, out: np.ndarray) -> None:
        """The simulator's positions into ``out`` (the render feed: no allocation per snapshot)."""
        out[:] = self.data.qpos

    def true_tip_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.scene.tool_tip_site].copy()

    def true_contact_force_n(self) -> float:
        """Normal force between the swab tip and the surface, from MuJoCo's contacts."""
        return float(self.true_contact()[0])

    def true_contact(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(normal force N, total force on the surface (3,) N, contact point (3,) m), world frame.

        The total force includes the friction (``TipFriction``, applied beside MuJoCo's
        frictionless contact); the point is the force-weighted mean of the contact points
        (the tip position when there is no contact).
        """
        d, s = self.data, self.scene
        normal, total, point = 0.0, np.zeros(3), np.zeros(3)
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            if {c.geom1, c.geom2} == {s.tip_geom, s.surface_geom}:
                mujoco.mj_contactForce(self.model, d, i, f6)
                frame = c.frame.reshape(3, 3)  # rows: normal (geom1 -> geom2), two tangents
                force = frame.T @ f6[:3]
                toward_surface = 1.0 if c.geom2 == s.surface_geom else -1.0
                normal += f6[0]
                total += toward_surface * force
                point += f6[0] * c.pos
        total = total - self.tip_friction.force_w  # the tip drags the surface along its slip
        if normal <= 0.0:
            return 0.0, total, self.true_tip_pos()
        return normal, total, point / normal

    def true_tool_axis(self) -> np.ndarray:
        """World direction of the tool axis (from the F/T site toward the tip)."""
        return self.data.site_xmat[self.scene.tool_tip_site].reshape(3, 3)[:, 2].copy()

    def true_surface_displacement_m(self) -> float:
        """How far the surface body has been pushed in along its spring joint (m, >= 0 when pressed)."""
        return -float(self.data.qpos[self.scene.surface_qpos_adr])

    def true_inward_normal(self, contact_point_m: np.ndarray | None = None) -> np.ndarray:
        """Analytic inward surface normal at a contact point (default: the current contact).

        The surface body has moved in along its spring; the point is moved back by that
        displacement so the normal is the one of the surface where it is now.
        """
        point = self.true_contact()[2] if contact_point_m is None else contact_point_m
        geo = self.scene.surface
        return -geo.normal_at(point + self.true_surface_displacement_m() * geo.slide_axis)

    def applied_torque_nm(self) -> np.ndarray:
        """The joint torques the motors are applying now (after the actuator limits)."""
        return self.data.actuator_force.copy()

    def set_surface_enabled(self, enabled: bool) -> None:
        """Make the surface solid or let the tool pass through it (contact-loss tests)."""
        g = self.scene.surface_geom
        self.model.geom_contype[g] = 1 if enabled else 0
        self.model.geom_conaffinity[g] = 1 if enabled else 0
