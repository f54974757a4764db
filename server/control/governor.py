"""Curve governor: the tangential reference slows where the surface curves faster than the lock follows.

Sliding at v over a surface of curvature kappa (rad/m along the path) turns its normal under the
tool at kappa v. The surface lock follows a turn of ``curve_turn_max_deg_s`` to about its alignment
target (the 0.1 m cylinder at 50 mm/s, 29 deg/s: 4.4-5.5 deg); much faster, it falls behind, the
tool presses across the surface and the contact goes (at 0.1 m/s, 57 deg/s, from 30 kN/m). So
the reference's speed is held to turn_max / kappa, kappa from the lock's learnt curvature along
the heading. At the start of a contact the curvature is unknown: until the lock's learning has
settled (4 / omega_n of sliding, omega_n = sqrt(``sliding_integral_1_s2``): 0.53 s; never, with
the learning off) it is taken to be the tightest the controller is specified for
(``curve_radius_min_m``). The learnt curvature dips when the lock falls behind (its error then
reads as a straighter surface), and a limit that followed it would speed up into the loss, so the
governor keeps the largest curvature learnt in the contact.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import ControllerConfig


class CurveGovernor:
    """The reference's speed limit on a curve; ``start`` at each contact, then stepped once per period."""

    def __init__(self, cfg: ControllerConfig) -> None:
        self.turn_max_rad_s = math.radians(cfg.curve_turn_max_deg_s)
        self.speed_max_m_s = cfg.ref_speed_max_m_s
        rate = cfg.align.sliding_integral_1_s2
        self.learn_s = 4.0 / math.sqrt(rate) if rate > 0.0 else math.inf  # the learning's settling time
        self.unknown_curvature_per_m = 1.0 / cfg.curve_radius_min_m
        self.curvature_per_m = 0.0  # the largest learnt in this contact (1/m)
        self._sliding_at_start_s = 0.0

    def start(self, sliding_s: float) -> None:
        """A new contact, on a surface not yet known; ``sliding_s`` is the lock's sliding time so far."""
        self.curvature_per_m = 0.0
        self._sliding_at_start_s = sliding_s

    def speed_limit_m_s(self, turn_per_m: np.ndarray, heading_xy: np.ndarray, sliding_s: float) -> float | None:
        """Speed limit (m/s) for a reference heading along ``heading_xy`` (unit, x-y), from the lock's learnt
        turn rate per velocity ``turn_per_m`` (rad/m, world) and its sliding time ``sliding_s``; None while the
        configured limit alone holds."""
        if self.turn_max_rad_s == 0.0:
            return None
        self.curvature_per_m = max(self.curvature_per_m, float(np.linalg.norm(turn_per_m[:, :2] @ heading_xy)))
        curvature = self.curvature_per_m
        if sliding_s - self._sliding_at_start_s < self.learn_s:
            curvature = max(curvature, self.unknown_curvature_per_m)
        if curvature * self.speed_max_m_s <= self.turn_max_rad_s:
            return None
        return self.turn_max_rad_s / curvature
