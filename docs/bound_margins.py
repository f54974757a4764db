"""The gain margins of the default config's normal loop (README, Force control), from bound.py's loop model.

Run ``python docs/bound_margins.py``: per stiffness and sensor delay, the factor the force feedback may
grow by before the loop goes unstable, for the prior gains and for the gains after estimation (k_est = k),
on a surface damped at 0.1 of critical with the model's apparent mass M and 1.5 M, and the worse of the
two on an undamped one.
"""

from __future__ import annotations

import math

import numpy as np

from touchteleop.config import load_config
from touchteleop.control.admittance import NormalGains
from touchteleop.control.bound import LoopTiming, closed_loop_matrix, spectral_radius
from touchteleop.control.controller import TOOL_DOWN, home_configuration
from touchteleop.control.gains import GainSchedule
from touchteleop.control.model import ArmModel

STIFFNESSES_N_PER_M = (300.0, 3000.0, 10000.0, 30000.0, 50000.0)
DELAYS_S = (0.0, 0.002, 0.005)
BISECTION_STEPS = 30


def gain_margin(g: NormalGains, k: float, mass_kg: float, timing: LoopTiming, damping_ratio: float) -> float:
    """The largest loop-gain factor that keeps the spectral radius below 1 (log bisection up to 1e4)."""
    def stable(scale: float) -> bool:
        return spectral_radius(closed_loop_matrix(g, k, mass_kg, timing, scale, damping_ratio)) < 1.0

    if not stable(1.0):
        return 0.0
    lo, hi = 0.0, math.log(1e4)
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(math.exp(mid)) else (lo, mid)
    return math.exp(lo)


def main() -> None:
    cfg = load_config()
    f = cfg.controller.force
    dt = cfg.sim.timestep_s
    wrench_filter_s = 1.0 / (2 * math.pi * f.wrench_filter_hz)
    arm = ArmModel(cfg)
    mass = arm.compute(home_configuration(cfg, arm), np.zeros(arm.nq)).apparent_mass_kg(TOOL_DOWN[:, 2])
    schedule = GainSchedule(f, mass, LoopTiming.from_seconds(dt, f.sensing_delay_max_s, wrench_filter_s))
    p = schedule.prior
    print(f"apparent mass M {mass:.2f} kg; designed for a {f.sensing_delay_max_s * 1e3:g} ms delay; required: "
          f"{f.gain_margin} at damping {f.surface_damping_ratio}, {f.undamped_gain_margin} undamped, up to "
          f"{f.mass_margin} M")
    print(f"prior: Kp {p.kp_n_per_m:.0f} N/m, Kd {p.kd_ns_per_m:.0f} N s/m, B_a {p.ba_ns_per_m:.0f} N s/m")
    for label, prior in (("prior gains", True), ("after estimation, k_est = k", False)):
        print(f"\n{label}: margin at delay (M / 1.5 M / undamped)")
        print("   k N/m   B_a N s/m " + "".join(f"{d * 1e3:>20g} ms" for d in DELAYS_S))
        for k in STIFFNESSES_N_PER_M:
            g = p if prior else schedule.for_stiffness(k, mass)
            row = f"{k:8.0f} {g.ba_ns_per_m:11.1f} "
            for d in DELAYS_S:
                t = LoopTiming.from_seconds(dt, d, wrench_filter_s)
                undamped = min(gain_margin(g, k, mass, t, 0.0), gain_margin(g, k, 1.5 * mass, t, 0.0))
                row += (f"  {gain_margin(g, k, mass, t, 0.1):7.2f} /{gain_margin(g, k, 1.5 * mass, t, 0.1):7.2f}"
                        f" /{undamped:6.2f}")
            print(row)


if __name__ == "__main__":
    main()
