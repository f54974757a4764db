"""Surface lock: turn the tool until it presses along the surface normal.

The tip is a sphere of radius R whose centre c lies a lever L (m) from the F/T sensor along
the tool axis a. Whatever the friction, the contact wrench is a single force f through the
contact point p on that sphere (its moment about the sensor is m = p x f), and the inward
surface normal there is the sphere's radius n = (p - c) / R. The wrench gives the line of
action, p0 + lambda f_hat with p0 = f x m / |f|^2; the contact point is where the line leaves
the sphere along f (the larger root of |p0 + lambda f_hat - c| = R). This is intrinsic
contact sensing: unlike nulling Mx, My, which aligns the tool with the total force and so
is off by atan(f_t / N) under a tangential friction load f_t (up to atan(mu) while sliding,
and any locked-in static load while still), it reads the normal with friction in it. Its
noise is larger by about L / R, so the wrench is low-pass filtered before the (nonlinear)
estimate, and about the sphere's centre: that moment, R n x f, stays put while the tool turns
about its tip, where the moment about the sensor turns with the tool and a filtered one would
lag it by L times the turn (measured: the estimate followed the turning reference by 8 deg).

The reference axis a_ref turns toward n_hat at the rate omega = gain * asin|a_ref x n_hat|
(rad/s), with a deadband and a rate limit. Still at first contact it runs at ``rate_gain``
and at most ``rate_max_deg_s`` (turning about the tip rolls the contact and kicks the force);
afterwards at ``still_gain`` when still (it keeps the still tool on the normal while the
estimate's noise averages out: the first alignment ends 1 deg or so off) and at
``sliding_gain`` while sliding (0 = hold), which follows a curved surface under the sweep (a
quieter ``sliding_quiet_gain`` while the tilt error is within the estimate's noise, see
``sliding_gain``), with
a limit that grows with the normal force F: the estimate's noise falls as 1 / F, so it is
``rate_max_deg_s`` up to ``rate_force_ref_n`` and in proportion to F above, at most
``rate_cap_deg_s`` (the noise-driven turn stays the same, and at 5 N the tool can follow a
cylinder's normal turning at ~14 deg/s under a 50 mm/s sweep). While sliding the reference also
turns at K v_t, with K (rad/m, the surface's curvature as seen along the path) learnt from the
tilt error, K' = ``sliding_integral`` e v_t^T / |v_t|^2, which is an integral of the error (gain
``sliding_integral``, 1/s^2) under a steady sweep: the reference follows a curve without the
proportional loop's lag rate / gain, and since the feed-forward scales with v_t it turns round
with the sweep instead of having to be unlearnt. K is kept when still. The filtered estimate,
which is ``filter_time_constant_s`` old, is turned on by K v_t over that time
(``lead_filter_lag``). The torque law feeds the reference's turn rate ``omega_ref_rad_s``
forward (the tool's orientation damps against it, filtered). Rotating a_ref about an axis
across it keeps the tool's yaw.

The wrench filter runs on every period in contact, whether or not the reference moves:
restarted from a single noisy sample when a sweep began or turned round, it read the normal up
to 7 deg off and turned the reference the wrong way (measured on R 0.2 m at 50 mm/s).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..config import AlignConfig
from .filters import LowPass
from .vec import cross3, rotation_onto


class SurfaceAlignment:
    """Holds the tool orientation reference; its z axis is the task frame's pressing direction."""

    def __init__(self, cfg: AlignConfig, lever_m: float, radius_m: float, dt_s: float,
                 rot_ref: np.ndarray) -> None:
        if lever_m <= 0.0 or radius_m <= 0.0:
            raise ValueError("alignment needs a positive sensor-to-tip-centre lever and tip radius")
        self.cfg = cfg
        self.lever_m = lever_m
        self.radius_m = radius_m
        self.dt_s = dt_s
        self.rot_ref = np.array(rot_ref, dtype=float)
        self._wrench = LowPass(cfg.filter_time_constant_s, dt_s)  # (force, moment), world
        self.tilt_rad = 0.0
        self.sliding = False
        self.sliding_s = 0.0  # time slid in contact: the evidence behind turn_per_m
        self.turn_per_m = np.zeros((3, 3))  # learnt turn rate per sliding velocity (rad/m, world): curvature
        self.omega_ref_rad_s = np.zeros(3)  # the reference's turn rate this period (world)
        self.normal_w: np.ndarray | None = None  # the last contact normal read from the wrench (world, inward)

    @property
    def axis(self) -> np.ndarray:
        """Pressing direction e_n (world): the reference tool axis."""
        return self.rot_ref[:, 2]

    def measured_normal(self, force_w: np.ndarray, moment_centre_w: np.ndarray) -> np.ndarray:
        """Unit inward surface normal at the contact point the wrench indicates (world).

        ``moment_centre_w`` is the contact moment about the tip sphere's centre, (p - c) x f.
        """
        f2 = float(force_w @ force_w)
        f_hat = force_w / math.sqrt(f2)
        d = cross3(force_w, moment_centre_w) / f2  # foot of the line of action, from the centre
        along = float(d @ f_hat)
        root = math.sqrt(max(along * along - float(d @ d) + self.radius_m**2, 0.0))  # 0: line misses
        n = d + (root - along) * f_hat
        return n / np.linalg.norm(n)

    def rate_limit_rad_s(self, force_n: float) -> float:
        """Turn-rate limit (rad/s) at a normal force (N): proportional to it above the reference."""
        c = self.cfg
        scale = max(force_n / c.rate_force_ref_n, 1.0)
        return math.radians(min(c.rate_max_deg_s * scale, max(c.rate_cap_deg_s, c.rate_max_deg_s)))

    def sliding_gain(self, tilt_rad: float) -> float:
        """Sliding gain (1/s) at a tilt error: ``sliding_quiet_gain`` up to ``sliding_quiet_deg``, the full
        ``sliding_gain`` from ``sliding_full_deg``, linear between. The estimate's noise is a fraction
        of a degree and a curve's lag is degrees: a quiet reference on flat ground (its noise, times
        the sweep speed, reads as depth rate in the pressing axis, which the inner damping pushes
        against) and a quick one where the surface turns away."""
        c = self.cfg
        lo, hi = math.radians(c.sliding_quiet_deg), math.radians(c.sliding_full_deg)
        s = min(max((tilt_rad - lo) / (hi - lo), 0.0), 1.0) if hi > lo else float(tilt_rad >= hi)
        return c.sliding_quiet_gain_1_s + s * (c.sliding_gain_1_s - c.sliding_quiet_gain_1_s)

    def begin_period(self) -> None:
        """Start a control period: the reference stands still unless ``update`` turns it."""
        self.omega_ref_rad_s[:] = 0.0

    def update(self, force_w: np.ndarray, moment_w: np.ndarray, tool_axis: np.ndarray,
               tangential_velocity_w: np.ndarray, still_gain_1_s: float, may_slide: bool = True) -> float:
        """One period of alignment; returns the filtered tilt error (rad) of the reference.

        Forces in N, moment in N m about the sensor, velocity in m/s, all world frame. While
        still the reference turns at ``still_gain_1_s`` per radian of tilt (0 = held). With
        ``may_slide`` False (the first alignment, the touch point held) the tool counts as still
        however fast the tip moves: turning about the tip rolls the contact point along the
        surface at the turn rate times the tip radius, and taking that for a sweep had raised
        the rate limit and so the roll (measured: 30 deg/s on a 15 deg incline, the force
        chattering 0..6 N at 10 kN/m).
        """
        c = self.cfg
        f_n = float(np.dot(force_w, tool_axis))
        if f_n < c.min_force_n:
            self._wrench.y = None  # a stale state would be read as the contact's when it comes back
            return self.tilt_rad
        self.sliding = may_slide and float(np.linalg.norm(tangential_velocity_w)) > c.still_speed_m_s
        moment_centre_w = moment_w - self.lever_m * cross3(tool_axis, force_w)
        wrench = self._wrench(np.concatenate([force_w, moment_centre_w]))
        n_hat = self.measured_normal(wrench[:3], wrench[3:])
        if self.sliding and c.lead_filter_lag:  # the filtered normal is tau old: turn it on by K v_t tau
            n_hat = pin.exp3(self.turn_per_m @ tangential_velocity_w * c.filter_time_constant_s) @ n_hat
        self.normal_w = n_hat
        turn, self.tilt_rad = rotation_onto(self.axis, n_hat)
        gain = self.sliding_gain(self.tilt_rad) if self.sliding else still_gain_1_s
        if gain == 0.0:
            return self.tilt_rad
        error = turn if self.tilt_rad > math.radians(c.deadband_deg) else np.zeros(3)
        limit = self.rate_limit_rad_s(f_n) if self.sliding else math.radians(c.rate_max_deg_s)
        feedforward = np.zeros(3)
        if self.sliding:  # adaptive curvature: the turn rate a curve asks for is K v_t, learnt from the error
            v = tangential_velocity_w
            self.sliding_s += self.dt_s
            share = gain / c.sliding_gain_1_s if c.sliding_gain_1_s > 0.0 else 0.0
            learn = c.sliding_integral_1_s2 * share**2  # stays critically damped with the gain
            self.turn_per_m += (learn * self.dt_s / float(v @ v)) * np.outer(error, v)
            feedforward = self.turn_per_m @ v
            norm = float(np.linalg.norm(feedforward))
            if norm > limit:
                self.turn_per_m *= limit / norm
                feedforward *= limit / norm
        omega = gain * error + feedforward
        omega -= float(omega @ self.axis) * self.axis  # about an axis across the tool: no yaw
        rate = float(np.linalg.norm(omega))
        if rate == 0.0:
            return self.tilt_rad
        if rate > limit:
            omega *= limit / rate
        self.omega_ref_rad_s[:] = omega
        self.rot_ref = pin.exp3(omega * self.dt_s) @ self.rot_ref
        return self.tilt_rad
