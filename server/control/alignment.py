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
(``lead_filter_lag``); at a contact's first sweep, while K is still being learnt and leads
nothing, the filter is the shorter ``unknown_curve_filter_s``. The torque law feeds the
reference's turn rate ``omega_ref_rad_s`` forward (the tool's orientation damps against it,
filtered). Rotating a_ref about an axis across it keeps the tool's yaw.

While sliding on a surface whose stiffness is known, the normal's component along the tip's path
is read from the path too: a tip in contact moves across the normal, so the tip centre's velocity
(the encoders and the model, net of the surface's give dF/dt / k) says where the normal leans along
the sweep, and it is this component whose error is a depth drift v sin(tilt) under the sweep. The
two readings are blended by their variances (``path_weight``): on a 0.1 m cylinder at 50 mm/s the
path read the along-path normal to 0.3 deg on 50 kN/m where the wrench read 0.8, and 4.8 deg on
500 N/m, where the surface's give moves the contact point along the normal, against the wrench's
0.5. The sliding gain's quiet zone, which is about the normal's noise, shrinks with the blend's
noise, sqrt(1 - weight). Across the path, where the wrench's noise is all there is to read on most
surfaces, the tilt error and the curvature feed-forward act at ``sliding_cross_gain`` (each turn
of the tool is a disturbance the force loop sees at the surface's stiffness). The learnt curvature
is held to the tightest specified (its learning goes as 1 / v^2 near still).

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
                 rot_ref: np.ndarray, curvature_max_per_m: float) -> None:
        if lever_m <= 0.0 or radius_m <= 0.0:
            raise ValueError("alignment needs a positive sensor-to-tip-centre lever and tip radius")
        self.cfg = cfg
        self.lever_m = lever_m
        self.radius_m = radius_m
        self.dt_s = dt_s
        self.curvature_max_per_m = curvature_max_per_m  # the tightest curve the lock is specified for (1/m)
        self.rot_ref = np.array(rot_ref, dtype=float)
        self._reading = LowPass(cfg.filter_time_constant_s, dt_s)  # (force, moment, tip velocity), world
        self._force_prev: float | None = None  # the filtered normal force of the last period (N)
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

    def path_weight(self, speed_m_s: float, force_n: float, stiffness_n_per_m: float) -> float:
        """How much of the normal's along-path component to take from the tip's path rather than the
        wrench: their variances' ratio. The path's error is ``path_speed_noise_m_s`` over the speed,
        plus the surface's sink under the force times the tightest curvature (a surface that gives
        moves the contact point along the normal as the normal turns: on a 0.1 m cylinder at 500 N/m
        the path read the normal 4.8 deg off, the wrench 0.5)."""
        c = self.cfg
        path_rad = c.path_speed_noise_m_s / speed_m_s + force_n / stiffness_n_per_m * self.curvature_max_per_m
        wrench_rad = math.radians(c.wrench_normal_noise_deg)
        return wrench_rad**2 / (wrench_rad**2 + path_rad**2)

    def rate_limit_rad_s(self, force_n: float) -> float:
        """Turn-rate limit (rad/s) at a normal force (N): proportional to it above the reference."""
        c = self.cfg
        scale = max(force_n / c.rate_force_ref_n, 1.0)
        return math.radians(min(c.rate_max_deg_s * scale, max(c.rate_cap_deg_s, c.rate_max_deg_s)))

    def sliding_gain(self, tilt_rad: float, noise_scale: float = 1.0) -> float:
        """Sliding gain (1/s) at a tilt error: ``sliding_quiet_gain`` up to ``sliding_quiet_deg``, the full
        ``sliding_gain`` from ``sliding_full_deg``, linear between, both times ``noise_scale`` (the
        normal's noise against the wrench's alone). The estimate's noise is a fraction of a degree and
        a curve's lag is degrees: a quiet reference on flat ground (its noise, times the sweep speed,
        reads as depth rate in the pressing axis, which the inner damping pushes against) and a quick
        one where the surface turns away."""
        c = self.cfg
        lo, hi = math.radians(c.sliding_quiet_deg) * noise_scale, math.radians(c.sliding_full_deg) * noise_scale
        s = min(max((tilt_rad - lo) / (hi - lo), 0.0), 1.0) if hi > lo else float(tilt_rad >= hi)
        return c.sliding_quiet_gain_1_s + s * (c.sliding_gain_1_s - c.sliding_quiet_gain_1_s)

    def begin_period(self) -> None:
        """Start a control period: the reference stands still unless ``update`` turns it."""
        self.omega_ref_rad_s[:] = 0.0

    def update(self, force_w: np.ndarray, moment_w: np.ndarray, tool_axis: np.ndarray,
               velocity_w: np.ndarray, still_gain_1_s: float, may_slide: bool = True,
               stiffness_n_per_m: float | None = None, curve_learnt: bool = True) -> float:
        """One period of alignment; returns the filtered tilt error (rad) of the reference.

        Forces in N, moment in N m about the sensor, the tip centre's velocity in m/s, all world
        frame; ``stiffness_n_per_m`` the surface's once estimated (None: the path is not read);
        ``curve_learnt`` False while the contact's curvature is still being learnt (sliding, the wrench
        is then read through ``unknown_curve_filter_s``: nothing learnt leads the filter's lag). While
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
            self._reading.y = self._force_prev = None  # stale, it would be read as the next contact's
            return self.tilt_rad
        tangential_velocity_w = velocity_w - float(velocity_w @ self.axis) * self.axis
        self.sliding = may_slide and float(np.linalg.norm(tangential_velocity_w)) > c.still_speed_m_s
        moment_centre_w = moment_w - self.lever_m * cross3(tool_axis, force_w)
        lag_s = c.filter_time_constant_s if curve_learnt or not self.sliding else c.unknown_curve_filter_s
        self._reading.retune(lag_s)
        reading = self._reading(np.concatenate([force_w, moment_centre_w, velocity_w]))
        n_hat = self.measured_normal(reading[:3], reading[3:6])
        force_f = float(reading[:3] @ n_hat)
        force_rate = 0.0 if self._force_prev is None else (force_f - self._force_prev) / self.dt_s
        self._force_prev = force_f
        weight = 0.0  # the path's share in the along-path normal
        if self.sliding and c.path_normal and stiffness_n_per_m is not None:
            path_w = reading[6:] - (force_rate / stiffness_n_per_m) * n_hat  # net of the surface's give
            speed = float(np.linalg.norm(path_w))
            if speed > c.still_speed_m_s:  # a tip in contact moves across the normal: take n . path out
                path_hat = path_w / speed
                weight = self.path_weight(speed, force_f, stiffness_n_per_m)
                n_hat = n_hat - weight * float(n_hat @ path_hat) * path_hat
                n_hat /= np.linalg.norm(n_hat)
        if self.sliding and c.lead_filter_lag:  # the filtered normal is tau old: turn it on by K v_t tau
            n_hat = pin.exp3(self.turn_per_m @ tangential_velocity_w * lag_s) @ n_hat
        self.normal_w = n_hat
        turn, self.tilt_rad = rotation_onto(self.axis, n_hat)
        gain = self.sliding_gain(self.tilt_rad, math.sqrt(1.0 - weight)) if self.sliding else still_gain_1_s
        if gain == 0.0:
            return self.tilt_rad
        error = turn if self.tilt_rad > math.radians(c.deadband_deg) else np.zeros(3)
        limit = self.rate_limit_rad_s(f_n) if self.sliding else math.radians(c.rate_max_deg_s)
        omega = gain * error
        if self.sliding:  # adaptive curvature: the turn rate a curve asks for is K v_t, learnt from the error
            v = tangential_velocity_w
            self.sliding_s += self.dt_s
            tilting = cross3(self.axis, v)  # the turn that tilts the tool along its path
            tilting /= np.linalg.norm(tilting)
            along = float(error @ tilting) * tilting
            cross_gain = min(gain, c.sliding_cross_gain_1_s)
            omega = gain * along + cross_gain * (error - along)
            # each part learnt at its gain's critically damped rate, sliding_integral (gain / sliding_gain)^2
            full = c.sliding_gain_1_s**2 if c.sliding_gain_1_s > 0.0 else math.inf
            learnt = (c.sliding_integral_1_s2 / full) * (gain**2 * along + cross_gain**2 * (error - along))
            self.turn_per_m += (self.dt_s / float(v @ v)) * np.outer(learnt, v)
            curvature = float(np.linalg.norm(self.turn_per_m))
            if curvature > self.curvature_max_per_m:  # no tighter than specified: the learning's 1 / v^2 near still
                self.turn_per_m *= self.curvature_max_per_m / curvature
            feedforward = self.turn_per_m @ v
            norm = float(np.linalg.norm(feedforward))
            if norm > limit:
                self.turn_per_m *= limit / norm
                feedforward *= limit / norm
            ff_along = float(feedforward @ tilting) * tilting
            omega = omega + ff_along + (cross_gain / gain) * (feedforward - ff_along)
        omega -= float(omega @ self.axis) * self.axis  # about an axis across the tool: no yaw
        rate = float(np.linalg.norm(omega))
        if rate == 0.0:
            return self.tilt_rad
        if rate > limit:
            omega *= limit / rate
        self.omega_ref_rad_s[:] = omega
        self.rot_ref = pin.exp3(omega * self.dt_s) @ self.rot_ref
        return self.tilt_rad
