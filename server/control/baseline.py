"""The plain-impedance baseline: Cartesian impedance pressing a fixed depth into the surface as modelled.

What one would program from the CAD geometry with no force loop; ``check control`` and
``bench control`` score it beside the force controller (``--controller impedance``).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..config import Config
from .controller import TOOL_DOWN, ControlOutput
from .hybrid import HybridTorque
from .limits import TorqueLimiter
from .model import ArmModel
from .reference import TangentialReference

IMPEDANCE_TILT_S = 1.0  # the baseline turns onto the modelled normal over this time
UP = np.array([0.0, 0.0, 1.0])


class ModelledSurface(Protocol):
    """The surface as the baseline's programmer modelled it (world frame, metres)."""

    def height_at(self, xy_m: np.ndarray) -> float: ...

    def point_at(self, xy_m: np.ndarray) -> np.ndarray: ...

    def normal_at(self, point_m: np.ndarray) -> np.ndarray: ...


class DepthImpedance:
    """Cartesian impedance pressing a fixed depth into the surface as modelled (a baseline).

    The tool pose reference is the modelled surface point under the x-y reference (limited and
    filtered as the controller's, ``reference``), ``depth_m`` in along the modelled normal, tool
    axis along that normal: what one would program from the CAD geometry with no force loop.
    Stiffness, damping, null space, joint guard, gravity and the torque limits are the
    controller's own (``controller.k_pos_n_m`` ... in the config). The depth is chosen as the adaptive
    controller's prior would: F* at the nominal stiffness, with the impedance spring in
    series, depth = F* (1 / K + 1 / k_nominal). Before pressing it turns the tool onto the
    modelled normal; it descends at the controller's approach speed once the controller
    would have engaged.
    """

    def __init__(self, cfg: Config, model: ArmModel, q0_rad: np.ndarray, geometry: ModelledSurface) -> None:
        c = cfg.controller
        self.cfg = cfg
        self.dt_s = cfg.sim.timestep_s
        self.model = model
        self.geometry = geometry
        self.torque_law = HybridTorque(c, q0_rad, model.q_lower, model.q_upper)
        arm = model.compute(q0_rad, np.zeros(model.nq))
        self.limiter = TorqueLimiter(c, self.dt_s, arm.gravity_nm)
        self.target_n = c.force.target_n
        self.depth_m = self.target_n * (1.0 / c.k_pos_n_m + 1.0 / c.force.nominal_stiffness_n_per_m)
        self.radius_m = cfg.tool.contact_radius_m  # the impedance drives the tip sphere's centre, r above
        self.offset_m = float(arm.tip_pos_m[2] - geometry.height_at(arm.tip_pos_m[:2]))  # of the lowest point
        self.start_s = c.contact.tare_s + c.contact.engage_delay_s
        self.reference = TangentialReference(c, arm.tip_pos_m[:2], self.dt_s)
        self.mode, self.phase = "free", "none"

    def step(self, state, ref_xy_m: np.ndarray) -> ControlOutput:
        c = self.cfg.controller
        t, q, dq = state.t_s, state.q_rad, state.dq_rad_s
        arm = self.model.compute(q, dq)
        twist = arm.jacobian @ dq
        if self.mode == "estop" or self.torque_law.guard.must_stop(q, dq):
            self.mode, self.phase = "estop", "none"
            tau = self.limiter.apply(self.torque_law.stop_torque(arm, dq, c.dq_damping_nms_rad))
            return ControlOutput(tau, arm.tip_pos_m, arm.tip_rot, arm.tip_pos_m, mode=self.mode)
        xy = self.reference.step(ref_xy_m)
        point = self.geometry.point_at(xy)
        s = _min_jerk(t / IMPEDANCE_TILT_S)
        normal = _slerp_unit(UP, self.geometry.normal_at(point), s)
        if t >= self.start_s and self.offset_m > -self.depth_m:
            self.offset_m = max(self.offset_m - c.contact.approach_speed_m_s * self.dt_s, -self.depth_m)
            self.mode, self.phase = "approach", "none"
        elif self.offset_m <= -self.depth_m:
            self.mode, self.phase = "contact", "regulate"
        tip_ref = point + self.offset_m * normal
        pos_ref = tip_ref + self.radius_m * normal  # the centre's
        rot_ref = _rotation_between(-UP, -normal) @ TOOL_DOWN
        wrench = self.torque_law.impedance.wrench(arm.centre_pos_m, arm.tip_rot, twist, pos_ref, rot_ref)
        tau = self.limiter.apply(self.torque_law.torque(arm, q, dq, wrench))
        return ControlOutput(
            tau_nm=tau, tip_pos_m=arm.tip_pos_m, tip_rot=arm.tip_rot, ref_pos_m=tip_ref, mode=self.mode,
            phase=self.phase, target_force_n=self.target_n if self.phase == "regulate" else 0.0,
            in_contact=self.phase == "regulate", pressing_axis=-normal,
        )


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking unit vector a onto unit vector b."""
    cross = np.cross(a, b)
    sin = float(np.linalg.norm(cross))
    if sin < 1e-12:
        return np.eye(3)
    return pin.exp3(cross / sin * math.atan2(sin, float(np.dot(a, b))))


def _slerp_unit(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Unit vector a fraction s of the way from a to b along the great circle."""
    if s <= 0.0:
        return a.copy()
    rot = _rotation_between(a, b)
    if s < 1.0:
        rot = pin.exp3(pin.log3(rot) * s)
    return rot @ a
