"""The stability bound of the normal force loop: sensing delay against surface stiffness.

The normal loop is the admittance (``admittance``) turning the filtered force reading into a
depth reference, the inner PD pressing the tool after it, and the surface pushing back. The
reading is late: the F/T chain's own delay T (transport, filtering outside the controller),
one control period for sampling, and the controller's wrench filter. Against a surface of
stiffness k the loop gain is, above the inner PD's corner, about k / (B_a s): the force loop
crosses over at w_c ~ k / B_a, and a reading T_eff late costs w T_eff of phase there, so the
admittance damping has to grow with the stiffness times the delay, B_a >~ k T_eff / phi. Stiffer
surfaces and slower sensors need a slower (more damped) admittance; nothing else in the loop
(the inner PD is on the encoders, with no delay) relaxes that.

The controller does not use the approximation: it computes the bound on its own loop, one
control period at a time, exactly as ``NormalAdmittance`` and the wrench filter run it, with the
tool and arm as the apparent mass M along the normal, the surface as a spring k (its own
damping, which helps, is not counted on) and the reading ``delay_steps`` + 1 periods late. The
loop is stable when the closed-loop map's spectral radius is below 1; it has a gain margin G
when it stays stable with its force feedback scaled by G. ``damping_at_bound`` finds, by
bisection, the smallest B_a (with M_a and the drift integral's T_i scaled with it, as the gain
rule sets them) that keeps margin G for every stiffness of a range and every apparent mass
from M to ``mass_margin`` M (the model lacks the motors' rotor inertia and the surface's moving
mass). Before the stiffness is known the range is everything the controller accepts, so the
first touch respects the bound on the stiffest surface with the slowest sensor; once k is
estimated it is k_est within the estimate's error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .admittance import NormalGains

BISECTION_STEPS = 14  # log-bisection on B_a over [B_A_MIN, B_A_MAX]: 0.06 % resolution
B_A_MIN_NS_PER_M = 1.0
B_A_MAX_NS_PER_M = 1e4
POINTS_PER_DECADE = 6  # stiffness grid over a range


@dataclass(frozen=True)
class LoopTiming:
    """What makes the force reading late, and the period the loop runs at."""

    dt_s: float  # control period
    delay_steps: int  # whole periods of sensing delay the loop is designed for (beyond the sampling period)
    wrench_filter_s: float  # time constant of the controller's first-order wrench filter

    @classmethod
    def from_seconds(cls, dt_s: float, delay_s: float, wrench_filter_s: float) -> LoopTiming:
        return cls(dt_s, int(math.ceil(delay_s / dt_s - 1e-9)), wrench_filter_s)


def closed_loop_matrix(g: NormalGains, stiffness_n_per_m: float, mass_kg: float, timing: LoopTiming,
                       loop_gain: float = 1.0, surface_damping_ratio: float = 0.0) -> np.ndarray:
    """One control period of the linearised normal loop as a matrix (about a steady press).

    State: tool depth x and rate, depth reference z_d and rate, drift estimate v_ff, filtered
    force, and the readings still in the delay line (oldest first). The order of the updates is
    the controller's: read, filter, admittance (``NormalAdmittance.step_force``), inner PD
    (``pd_force``), then the plant moves one period (semi-implicit Euler) and the sensor
    samples the force at the start of that period. ``loop_gain`` scales the force feedback; the
    surface is a spring k with a damper of ``surface_damping_ratio`` times 2 sqrt(k m).
    """
    dt, k, m = timing.dt_s, stiffness_n_per_m, mass_kg
    c = 2.0 * surface_damping_ratio * math.sqrt(k * m)
    nb = timing.delay_steps + 1
    n = 6 + nb
    a_f = 1.0 - math.exp(-dt / timing.wrench_filter_s) if timing.wrench_filter_s > 0.0 else 1.0
    x, xd, zd, zdd, vff, ff, buf0 = 0, 1, 2, 3, 4, 5, 6
    rows = np.zeros((n, n))
    f_new = np.zeros(n)  # filtered force after this period's reading
    f_new[ff] = 1.0 - a_f
    f_new[buf0] = a_f * loop_gain
    err = -f_new  # force error (perturbation about F*)
    integral = dt / (g.ba_ns_per_m * g.integral_time_s) if g.integral_time_s > 0.0 else 0.0
    vff_new = np.zeros(n)
    vff_new[vff] = 1.0
    vff_new += integral * err
    push = err + g.ba_ns_per_m * vff_new
    push[zd] -= g.ka_n_per_m
    zdd_new = np.zeros(n)
    if g.ma_kg > 0.0:
        zdd_new[zdd] = g.ma_kg / (g.ma_kg + dt * g.ba_ns_per_m)
        zdd_new += dt / (g.ma_kg + dt * g.ba_ns_per_m) * push
    else:
        zdd_new = push / g.ba_ns_per_m
    zd_new = zdd_new * dt
    zd_new[zd] += 1.0
    f_pd = g.kp_n_per_m * zd_new + g.kd_ns_per_m * zdd_new
    f_pd[x] -= g.kp_n_per_m
    f_pd[xd] -= g.kd_ns_per_m
    xd_new = dt / m * f_pd
    xd_new[xd] += 1.0
    xd_new[x] -= dt * k / m
    xd_new[xd] -= dt * c / m
    x_new = dt * xd_new
    x_new[x] += 1.0
    rows[x], rows[xd], rows[zd], rows[zdd], rows[vff], rows[ff] = x_new, xd_new, zd_new, zdd_new, vff_new, f_new
    for i in range(nb - 1):  # the delay line moves on; the newest slot takes the force of the period's start
        rows[buf0 + i, buf0 + i + 1] = 1.0
    rows[buf0 + nb - 1, x] = k
    rows[buf0 + nb - 1, xd] = c
    return rows


def spectral_radius(a: np.ndarray) -> float:
    return float(np.abs(np.linalg.eigvals(a)).max())


@dataclass(frozen=True)
class Margin:
    """The loop must stay stable with its force feedback ``gain`` times stronger on a surface damped at
    ``surface_damping_ratio`` (of 2 sqrt(k M)), and at its own gain there too."""

    gain: float
    surface_damping_ratio: float


def holds_margin(g: NormalGains, stiffnesses: np.ndarray, masses: tuple[float, ...], timing: LoopTiming,
                 margins: tuple[Margin, ...]) -> bool:
    """Every margin holds at every stiffness and mass."""
    for k in stiffnesses:
        for m in masses:
            for margin in margins:
                for scale in (margin.gain, 1.0):
                    a = closed_loop_matrix(g, float(k), m, timing, scale, margin.surface_damping_ratio)
                    if spectral_radius(a) >= 1.0:
                        return False
    return True


def stiffness_grid(lo_n_per_m: float, hi_n_per_m: float, per_decade: int = POINTS_PER_DECADE) -> np.ndarray:
    """Log-spaced stiffnesses covering [lo, hi] (both ends included)."""
    if not 0.0 < lo_n_per_m <= hi_n_per_m:
        raise ValueError("a stiffness range needs 0 < lo <= hi")
    n = max(2, int(math.ceil(per_decade * math.log10(hi_n_per_m / lo_n_per_m))) + 1)
    return np.geomspace(lo_n_per_m, hi_n_per_m, n)


def damping_at_bound(design: Callable[[float], NormalGains], stiffnesses: np.ndarray, masses: tuple[float, ...],
                     timing: LoopTiming, margins: tuple[Margin, ...]) -> float:
    """The smallest admittance damping B_a (N s/m) for which ``design(B_a)`` keeps the margins."""
    lo, hi = math.log(B_A_MIN_NS_PER_M), math.log(B_A_MAX_NS_PER_M)
    if not holds_margin(design(B_A_MAX_NS_PER_M), stiffnesses, masses, timing, margins):
        raise ValueError("no admittance damping keeps the force loop stable over this stiffness range")
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if holds_margin(design(math.exp(mid)), stiffnesses, masses, timing, margins):
            hi = mid
        else:
            lo = mid
    return math.exp(hi)
