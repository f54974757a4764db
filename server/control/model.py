"""The controller's own model of the arm: Pinocchio on the same URDF, plus the swab.

The controller never reads simulator internals; it gets joint positions and velocities and
computes kinematics and dynamics here, exactly as it would on a real Panda. An FR3 has the
same kinematics (its link masses differ: the model's mass matrix is then an approximation the
controller tolerates, as it tolerates the simulator's plant mismatch).

The controller's tool centre point is the centre of the tip's contact sphere, not its lowest
point: turning the tool about the centre leaves the sphere where it is on the surface, where
turning it about the lowest point lifts the centre by r (1 - cos tilt) and rolls the contact
(at 30 kN/m a 2 deg tilt is 0.2 N), so every turn of the surface lock would kick the force.

A real Franka adds gravity to the commanded torque itself (``Robot.adds_gravity``): built with
``robot_adds_gravity``, the model's ``gravity_nm`` is zero, so neither the torque law nor the
e-stop's hold torque carries it and the torque-rate limiter starts from zero torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..config import Config
from ..robot.panda_description import ARM_JOINTS, HAND_BODY, panda_urdf_xml

TOOL_TIP_FRAME = "tool_tip"  # the tip's lowest point: what touches, what the console shows
TOOL_CENTRE_FRAME = "tool_centre"  # the tip sphere's centre: the point the controller drives


@dataclass
class ArmState:
    """Model quantities at one joint state (world frame, tool tip)."""

    centre_pos_m: np.ndarray  # (3,) the tool centre point: the centre of the tip's contact sphere
    tip_pos_m: np.ndarray  # (3,) the tip's lowest point, r further along the tool axis
    tip_rot: np.ndarray  # (3, 3) tool frame in world
    jacobian: np.ndarray  # (6, 7) linear; angular, world-aligned at the tool centre point
    mass_matrix: np.ndarray  # (7, 7)
    gravity_nm: np.ndarray  # (7,) the gravity torque the command carries (zero where the robot adds it)
    coriolis_nm: np.ndarray  # (7,) C(q, dq) dq
    sensor_rot: np.ndarray  # (3, 3) F/T sensor frame in world

    def apparent_mass_kg(self, direction: np.ndarray) -> float:
        """Mass the tip shows along a unit world direction u: 1 / (u^T J_v M^-1 J_v^T u) (kg)."""
        jv = self.jacobian[:3]
        mobility = jv @ np.linalg.solve(self.mass_matrix, jv.T)
        return float(1.0 / (direction @ mobility @ direction))


class ArmModel:
    """Pinocchio model of the Panda with the swab rigidly attached to the hand."""

    def __init__(self, cfg: Config, robot_adds_gravity: bool = False) -> None:
        self.robot_adds_gravity = robot_adds_gravity
        model = pin.buildModelFromXML(panda_urdf_xml())
        if tuple(model.names[1:]) != ARM_JOINTS:
            raise ValueError(f"unexpected joints in the Panda model: {list(model.names[1:])}")
        hand = model.frames[model.getFrameId(HAND_BODY)]
        t = cfg.tool
        mount = hand.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, t.sensor_offset_m]))
        from ..sim.scene import tool_centre_offset_m, tool_inertia_diag, tool_tip_offset_m

        inertia = pin.Inertia(t.mass_kg, np.array([0, 0, 0.5 * t.shaft_length_m]), np.diag(tool_inertia_diag(cfg)))
        model.appendBodyToJoint(hand.parentJoint, inertia, mount)
        self.centre_offset_m = tool_centre_offset_m(cfg)  # F/T sensor to the tool centre point, along the tool axis
        centre = mount * pin.SE3(np.eye(3), np.array([0.0, 0.0, self.centre_offset_m]))
        tip = mount * pin.SE3(np.eye(3), np.array([0.0, 0.0, tool_tip_offset_m(cfg)]))
        self.centre_frame = model.addFrame(
            pin.Frame(TOOL_CENTRE_FRAME, hand.parentJoint, hand.parentFrame, centre, pin.FrameType.OP_FRAME)
        )
        self.tip_frame = model.addFrame(
            pin.Frame(TOOL_TIP_FRAME, hand.parentJoint, hand.parentFrame, tip, pin.FrameType.OP_FRAME)
        )
        self.sensor_frame = model.addFrame(
            pin.Frame("ft_sensor", hand.parentJoint, hand.parentFrame, mount, pin.FrameType.OP_FRAME)
        )
        self.model = model
        self.data = model.createData()
        self.q_lower = model.lowerPositionLimit.copy()
        self.q_upper = model.upperPositionLimit.copy()

    @property
    def nq(self) -> int:
        return self.model.nq

    def compute(self, q: np.ndarray, dq: np.ndarray) -> ArmState:
        """Kinematics and dynamics for the torque law (one call per control tick)."""
        m, d = self.model, self.data
        pin.computeAllTerms(m, d, q, dq)
        pin.updateFramePlacements(m, d)
        jac = pin.getFrameJacobian(m, d, self.centre_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        centre = d.oMf[self.centre_frame]
        mass = np.triu(d.M) + np.triu(d.M, 1).T
        gravity = pin.computeGeneralizedGravity(m, d, q)
        coriolis = d.nle - gravity
        if self.robot_adds_gravity:
            gravity = np.zeros_like(gravity)
        return ArmState(
            centre_pos_m=centre.translation.copy(),
            tip_pos_m=d.oMf[self.tip_frame].translation.copy(),
            tip_rot=centre.rotation.copy(),
            jacobian=jac.copy(),
            mass_matrix=mass,
            gravity_nm=gravity.copy(),
            coriolis_nm=coriolis,
            sensor_rot=d.oMf[self.sensor_frame].rotation.copy(),
        )

    def tip_pose(self, q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tip_frame].copy()

    def sensor_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotation and position (m) of the F/T sensor frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        pose = self.data.oMf[self.sensor_frame]
        return pose.rotation.copy(), pose.translation.copy()

    def sensor_rotation(self, q: np.ndarray) -> np.ndarray:
        """World rotation of the F/T sensor frame (for gravity compensation of the tool)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.sensor_frame].rotation.copy()

    def solve_ik(self, target_pos_m: np.ndarray, target_rot: np.ndarray, q_seed: np.ndarray,
                 iters: int = 200, tol: float = 1e-6) -> np.ndarray:
        """Damped least-squares IK for the tool tip (used at start-up to place the arm)."""
        q = np.array(q_seed, dtype=float)
        target = pin.SE3(target_rot, np.asarray(target_pos_m, dtype=float))
        for _ in range(iters):
            pose = self.tip_pose(q)
            err = pin.log6(pose.actInv(target)).vector
            if np.linalg.norm(err) < tol:
                break
            jac = pin.computeFrameJacobian(self.model, self.data, q, self.tip_frame, pin.ReferenceFrame.LOCAL)
            dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), err)
            q = np.clip(pin.integrate(self.model, q, dq), self.q_lower, self.q_upper)
        return q
