"""How the normal loop's gains follow the surface: the paper's rule with the admittance at the bound.

For a design stiffness k and the range of stiffnesses [k_lo, k_hi] the gains must hold:

    K_p = alpha k (clamped),  K_d = 2 zeta sqrt(M (K_p + k_hi)),
    B_a = the smallest damping that keeps the loop's margins over [k_lo, k_hi] (``bound``),
    M_a = tau_filter B_a,     T_i = ratio B_a / k.

K_d damps the contact mode of the arm's apparent mass M on K_p in parallel with the stiffest
surface of the range, so the first touch rings on none (with K_d for K_p alone, the first touch
on stiff surfaces overshot 10 % and lost contact once). B_a is where the sensing delay puts it:
on the range's stiffest surface the loop runs at its margin, on softer ones it is slower (its
crossover is ~k / B_a; the drift integral's T_i keeps pace with it). Before the stiffness is
known the range is every stiffness the controller accepts (``prior``), which is also what the
fixed-gain baseline keeps. Once k_est is known the range shrinks to k_est within the
estimate's error (``for_stiffness``), and the loop runs as fast as the delay allows on that
surface: on a soft one some 40 times faster than the prior.

The bounds for estimated stiffnesses are tabulated once, at start-up, over the whole accepted
range, so switching gains after the estimation ramp costs a look-up, not a search in a 1 kHz
tick. They are cached by their inputs (the force config, the mass and the timing), once
per process.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import ForceConfig
from .admittance import NormalGains
from .bound import LoopTiming, Margin, damping_at_bound, stiffness_grid


def design(stiffness_n_per_m: float, damped_stiffness_n_per_m: float, apparent_mass_kg: float,
           cfg: ForceConfig, ba_ns_per_m: float) -> NormalGains:
    """The gains for a design stiffness with a given admittance damping (the rest follows the rule)."""
    if stiffness_n_per_m <= 0.0 or apparent_mass_kg <= 0.0 or ba_ns_per_m <= 0.0:
        raise ValueError("gains need a positive stiffness, apparent mass and admittance damping")
    kp = min(max(cfg.alpha * stiffness_n_per_m, cfg.kp_min_n_per_m), cfg.kp_max_n_per_m)
    kd = 2.0 * cfg.zeta * math.sqrt(apparent_mass_kg * (kp + damped_stiffness_n_per_m))
    return NormalGains(stiffness_n_per_m, kp, kd, ba_ns_per_m, cfg.filter_time_constant_s * ba_ns_per_m,
                       cfg.k_a_n_per_m, cfg.drift_integral_ratio * ba_ns_per_m / stiffness_n_per_m)


def _masses(apparent_mass_kg: float, cfg: ForceConfig) -> tuple[float, ...]:
    return (apparent_mass_kg, cfg.mass_margin * apparent_mass_kg)


def margins(cfg: ForceConfig) -> tuple[Margin, ...]:
    """The configured gain margin on a lightly damped surface, and a smaller one on an undamped one."""
    return (Margin(cfg.gain_margin, cfg.surface_damping_ratio), Margin(cfg.undamped_gain_margin, 0.0))


def at_bound(stiffness_n_per_m: float, lo_n_per_m: float, hi_n_per_m: float, apparent_mass_kg: float,
             cfg: ForceConfig, timing: LoopTiming) -> NormalGains:
    """Gains for a design stiffness whose admittance holds the gain margin on all of [lo, hi]."""
    ba = damping_at_bound(lambda b: design(stiffness_n_per_m, hi_n_per_m, apparent_mass_kg, cfg, b),
                          stiffness_grid(lo_n_per_m, hi_n_per_m), _masses(apparent_mass_kg, cfg), timing,
                          margins(cfg))
    return design(stiffness_n_per_m, hi_n_per_m, apparent_mass_kg, cfg, ba)


class GainSchedule:
    """The prior gains and the table of gains for estimated stiffnesses, for one arm and sensor."""

    def __init__(self, cfg: ForceConfig, apparent_mass_kg: float, timing: LoopTiming) -> None:
        lo, k, hi = cfg.prior_stiffness_min_n_per_m, cfg.nominal_stiffness_n_per_m, cfg.prior_stiffness_max_n_per_m
        if not 0.0 < lo <= k <= hi:
            raise ValueError("force gains need prior_stiffness_min <= nominal_stiffness <= prior_stiffness_max")
        self.cfg = cfg
        self.apparent_mass_kg = apparent_mass_kg
        self.timing = timing
        key = (cfg.model_dump_json(), round(apparent_mass_kg, 3), timing)
        if key not in _CACHE:
            _CACHE[key] = (_prior(cfg, apparent_mass_kg, timing), *_table(cfg, apparent_mass_kg, timing))
        self.prior, self._table_k, self._table_ba = _CACHE[key]

    def for_stiffness(self, stiffness_n_per_m: float, apparent_mass_kg: float) -> NormalGains:
        """Gains for an estimated stiffness, from the start-up table: the damping of the next stiffer
        grid point (the bound grows with the stiffness, so it is never undercut between points)."""
        c = self.cfg
        k = min(max(stiffness_n_per_m, c.prior_stiffness_min_n_per_m), c.prior_stiffness_max_n_per_m)
        i = min(int(np.searchsorted(self._table_k, k * (1.0 - 1e-9))), len(self._table_k) - 1)
        hi = min(k * (1.0 + c.estimate_error), c.prior_stiffness_max_n_per_m)
        return design(k, hi, apparent_mass_kg, c, float(self._table_ba[i]))


TABLE_POINTS_PER_DECADE = 12  # the table's grid: neighbours 21 % apart

_CACHE: dict[tuple, tuple[NormalGains, np.ndarray, np.ndarray]] = {}  # by config, mass, timing


def _prior(cfg: ForceConfig, apparent_mass_kg: float, timing: LoopTiming) -> NormalGains:
    return at_bound(cfg.nominal_stiffness_n_per_m, cfg.prior_stiffness_min_n_per_m, cfg.prior_stiffness_max_n_per_m,
                    apparent_mass_kg, cfg, timing)


def _table(cfg: ForceConfig, apparent_mass_kg: float, timing: LoopTiming) -> tuple[np.ndarray, np.ndarray]:
    """B_a at the bound for design stiffnesses across the accepted range, each held over k (1 +- error)."""
    ks = stiffness_grid(cfg.prior_stiffness_min_n_per_m, cfg.prior_stiffness_max_n_per_m, TABLE_POINTS_PER_DECADE)
    e = cfg.estimate_error
    ba = []
    for k in ks:
        lo, hi = k / (1.0 + e), min(k * (1.0 + e), cfg.prior_stiffness_max_n_per_m)
        ba.append(at_bound(float(k), lo, hi, apparent_mass_kg, cfg, timing).ba_ns_per_m)
    return ks, np.asarray(ba)
