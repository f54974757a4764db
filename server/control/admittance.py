"""Normal admittance and its inner position loop, along the task-frame normal.

The depth coordinate z is the tip position along the pressing direction e_n (into the
surface), so indentation and pressing force are both positive. The outer admittance turns
the force error into a depth reference,

    M_a zdd_d + B_a zd_d + K_a (z_d - z0) = F* - F        (N; M_a kg, B_a N s/m, K_a N/m),

and an inner PD tracks it with a virtual normal force

    F_pd = K_p (z_d - z) + K_d (zd_d - zd)                  (N; K_p N/m, K_d N s/m),

which the torque law maps through J^T along e_n. While the tool sweeps, the surface depth
along e_n drifts at v_s = v_t sin(tilt) (a residual tilt of the pressing axis, a slope, a
curve), and this type-1 loop would leave a force error B_a v_s (0.5 N at 50 mm/s and 1.2 deg
on a 30 kN/m plate). So the damping acts relative to a drift-rate estimate,
B_a (zd_d - v_ff), with v_ff' = (F* - F) / (B_a T_i): integral action that tracks a drifting
surface with no steady error. With T_i = 4 tau_force the force loop stays critically damped.
Saturations keep it safe: |zd_d|, |v_ff| <=
zd_speed_max and |F_pd| <= pd_force_max (z_d is pulled back so the stored deflection never
exceeds it), so losing the surface cannot wind up a lunge.

Gains follow the surface (``gains``): K_p = alpha k, K_d = 2 zeta sqrt(M (K_p + k_hi)) with M the
arm's apparent mass along the normal, B_a at the stability bound the sensing delay sets
(``bound``), M_a = tau_filter B_a adds a short low-pass on the force error.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config import ForceConfig


@dataclass(frozen=True)
class NormalGains:
    """Gains of the normal loop for one surface stiffness."""

    stiffness_n_per_m: float  # the surface stiffness they were chosen for
    kp_n_per_m: float
    kd_ns_per_m: float
    ba_ns_per_m: float
    ma_kg: float
    ka_n_per_m: float
    integral_time_s: float  # T_i of the drift-rate integral (0 = off)


class NormalAdmittance:
    """State (z_d, zd_d) of the depth reference and the inner PD that tracks it."""

    def __init__(self, gains: NormalGains, cfg: ForceConfig) -> None:
        self.gains = gains
        self.zd_max = cfg.zd_speed_max_m_s
        self.f_max = cfg.pd_force_max_n
        self.z_d = 0.0
        self.zd_d = 0.0
        self.z0 = 0.0
        self.drift_m_s = 0.0  # v_ff, the surface's depth drift rate the integral has learnt

    def reset(self, z_d_m: float, zd_d_m_s: float = 0.0) -> None:
        """Start from a depth reference (bumpless switches choose it); z0 is set there too."""
        self.z_d, self.zd_d, self.z0 = z_d_m, zd_d_m_s, z_d_m
        self.drift_m_s = 0.0

    def shift(self, dz_m: float) -> None:
        """Re-anchor after the normal rotated: the depth coordinate of the same point moved."""
        self.z_d += dz_m
        self.z0 += dz_m

    def step_force(self, force_error_n: float, dt_s: float, depth_rate_ff_m_s: float = 0.0) -> None:
        """Integrate M_a zdd_d = (F* - F) - B_a (zd_d - v_ff - v_F) - K_a (z_d - z0) and v_ff over one period.

        ``depth_rate_ff_m_s`` (v_F) is the depth rate a moving target asks for, fed forward (the controller's
        ``_target_depth_rate``); it is an input, not feedback, so the loop's stability bound is untouched.
        """
        g = self.gains
        if g.integral_time_s > 0.0:
            self.drift_m_s += dt_s * force_error_n / (g.ba_ns_per_m * g.integral_time_s)
            self.drift_m_s = min(max(self.drift_m_s, -self.zd_max), self.zd_max)
        push = (force_error_n - g.ka_n_per_m * (self.z_d - self.z0)
                + g.ba_ns_per_m * (self.drift_m_s + depth_rate_ff_m_s))
        if g.ma_kg > 0.0:  # semi-implicit in the damping, stable for any dt
            self.zd_d = (self.zd_d * g.ma_kg + dt_s * push) / (g.ma_kg + dt_s * g.ba_ns_per_m)
        else:
            self.zd_d = push / g.ba_ns_per_m
        self.zd_d = min(max(self.zd_d, -self.zd_max), self.zd_max)
        self.z_d += self.zd_d * dt_s

    def move(self, speed_m_s: float, dt_s: float) -> None:
        """Drive the reference at a set speed (approach, retract)."""
        self.zd_d, self.drift_m_s = speed_m_s, 0.0
        self.z_d += speed_m_s * dt_s

    def pause(self) -> None:
        """Stop the reference where it is for a period, keeping what the drift integral has learnt."""
        self.zd_d = 0.0

    def hold(self, z_d_m: float) -> None:
        """Stop the reference at a depth."""
        self.z_d, self.zd_d, self.drift_m_s = z_d_m, 0.0, 0.0

    def pd_force(self, z_m: float, zd_m_s: float) -> float:
        """F_pd = K_p (z_d - z) + K_d (zd_d - zd), saturated, with z_d pulled back to match."""
        g = self.gains
        limit = self.f_max / g.kp_n_per_m
        self.z_d = min(max(self.z_d, z_m - limit), z_m + limit)
        force = g.kp_n_per_m * (self.z_d - z_m) + g.kd_ns_per_m * (self.zd_d - zd_m_s)
        return min(max(force, -self.f_max), self.f_max)

    def set_gains(self, gains: NormalGains, z_m: float) -> None:
        """Swap gains bumplessly: keep the spring force K_p (z_d - z) by re-placing z_d."""
        spring_n = self.gains.kp_n_per_m * (self.z_d - z_m)
        self.gains = gains
        self.z_d = z_m + spring_n / gains.kp_n_per_m
