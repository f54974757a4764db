"""Surface lock: turn the tool until it presses along the surface normal.

Still (at first contact, holding a light constant force): the normal reaction N n of a
rounded tip passes near the tip's centre of curvature, a lever L (m) from the F/T sensor
along the tool axis a, so its moment about the sensor is m = L a x N n, and
m_perp / (L N) = a x n is the small rotation that takes a onto n: nulling Mx, My aligns the
tool with the surface normal. (Static friction can carry any tangential load, e.g. from
joint friction while the arm moves, and then shifts this zero: so the tool aligns only while
nothing moves, and afterwards holds its orientation when still.)

Sliding: Coulomb friction adds mu N along the sliding direction v_hat and would tilt the
tool by atan(mu); the normal is then the force with that component removed,
f_c = f - (f . v_hat) v_hat (exact for isotropic Coulomb friction), at its own gain
(0 = hold). This follows a curved surface under the sweep.

The reference axis a_ref turns toward the measured normal n_hat at the rate
omega = gain * asin|a_ref x n_hat| (rad/s), with a deadband and a rate limit, and n_hat is
low-pass filtered. Rotating a_ref about an axis across it keeps the tool's yaw.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..config import AlignConfig
from .filters import LowPass


class SurfaceAlignment:
    """Holds the tool orientation reference; its z axis is the task frame's pressing direction."""

    def __init__(self, cfg: AlignConfig, lever_m: float, dt_s: float, rot_ref: np.ndarray) -> None:
        if lever_m <= 0.0:
            raise ValueError("alignment needs a positive sensor-to-curvature-centre lever")
        self.cfg = cfg
        self.lever_m = lever_m
        self.dt_s = dt_s
        self.rot_ref = np.array(rot_ref, dtype=float)
        self._normal = LowPass(cfg.filter_time_constant_s, dt_s)
        self.tilt_rad = 0.0
        self.sliding = False

    @property
    def axis(self) -> np.ndarray:
        """Pressing direction e_n (world): the reference tool axis."""
        return self.rot_ref[:, 2]

    def reset(self, rot_ref: np.ndarray) -> None:
        self.rot_ref = np.array(rot_ref, dtype=float)
        self._normal.y = None
        self.tilt_rad = 0.0

    def measured_normal(self, force_w: np.ndarray, moment_w: np.ndarray, tool_axis: np.ndarray,
                        tangential_velocity_w: np.ndarray) -> np.ndarray:
        """Unit pressing direction the wrench indicates (world), friction-free when sliding."""
        speed = float(np.linalg.norm(tangential_velocity_w))
        self.sliding = speed > self.cfg.still_speed_m_s
        if self.sliding:
            v_hat = tangential_velocity_w / speed
            f_c = force_w - np.dot(force_w, v_hat) * v_hat
            return f_c / np.linalg.norm(f_c)
        f_n = max(float(np.dot(force_w, tool_axis)), 1e-9)
        m_perp = moment_w - np.dot(moment_w, tool_axis) * tool_axis
        tilt = m_perp / (self.lever_m * f_n)  # rotation vector taking the axis onto f
        n = tool_axis + np.cross(tilt, tool_axis)
        return n / np.linalg.norm(n)

    def update(self, force_w: np.ndarray, moment_w: np.ndarray, tool_axis: np.ndarray,
               tangential_velocity_w: np.ndarray, still_allowed: bool) -> float:
        """One period of alignment; returns the filtered tilt error (rad) of the reference.

        Forces in N, moment in N m about the sensor, velocity in m/s, all world frame. With
        ``still_allowed`` False the reference only moves while sliding (held when still).
        """
        c = self.cfg
        if float(np.dot(force_w, tool_axis)) < c.min_force_n:
            return self.tilt_rad
        sliding = float(np.linalg.norm(tangential_velocity_w)) > c.still_speed_m_s
        if not (sliding or still_allowed):
            self._normal.y = None
            return self.tilt_rad
        n_hat = self._normal(self.measured_normal(force_w, moment_w, tool_axis, tangential_velocity_w))
        n_hat = n_hat / np.linalg.norm(n_hat)
        cross = np.cross(self.axis, n_hat)
        sin_tilt = float(np.linalg.norm(cross))
        self.tilt_rad = math.asin(min(sin_tilt, 1.0))
        gain = c.sliding_gain_1_s if self.sliding else c.rate_gain_1_s
        if self.tilt_rad <= math.radians(c.deadband_deg) or gain == 0.0:
            return self.tilt_rad
        rate = min(gain * self.tilt_rad, math.radians(c.rate_max_deg_s))
        omega = cross / sin_tilt * rate
        self.rot_ref = pin.exp3(omega * self.dt_s) @ self.rot_ref
        return self.tilt_rad
