"""Curve governor: the tangential reference slows, and speeds up and turns round gently, where the surface curves.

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

Where a curve is learnt the reference's acceleration is held too, to
``curve_turn_accel_max_deg_s2`` / kappa: where the sweep turns round on a curve, the tool's turn
reverses with it, the orientation loop falls behind the reversal and the tool trails its
reference, then overshoots it to catch up (on the 0.1 m cylinder at 10 kN/m and 50 mm/s the
centre reached 76 mm/s after the turn-round, against 54 mm/s on a 25 deg incline, where the tool
does not turn), and the force dips while it does. Not from the unknown curve: held to it, every
contact's start would be gentle, and on flat ground (what the console mostly serves) that cost
every operator (the worst flat row at 0.1 m/s 0.139 -> 0.217 N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import ControllerConfig


@dataclass(frozen=True)
class CurveLimit:
    """The reference's limits on this curve; None where the configured limit alone holds."""

    speed_m_s: float | None = None
    accel_m_s2: float | None = None


class CurveGovernor:
    """The reference's speed and acceleration limits on a curve; ``start`` at each contact, then ``step``
    once per period."""

    def __init__(self, cfg: ControllerConfig) -> None:
        self.turn_max_rad_s = math.radians(cfg.curve_turn_max_deg_s)
        self.turn_accel_max_rad_s2 = math.radians(cfg.curve_turn_accel_max_deg_s2)
        self.speed_max_m_s = cfg.ref_speed_max_m_s
        self.accel_max_m_s2 = cfg.ref_accel_max_m_s2
        rate = cfg.align.sliding_integral_1_s2
        self.learn_s = 4.0 / math.sqrt(rate) if rate > 0.0 else math.inf  # the learning's settling time
        self.unknown_curvature_per_m = 1.0 / cfg.curve_radius_min_m
        self.curvature_per_m = 0.0  # the largest learnt in this contact (1/m)
        self._sliding_at_start_s = 0.0

    def start(self, sliding_s: float) -> None:
        """A new contact, on a surface not yet known; ``sliding_s`` is the lock's sliding time so far."""
        self.curvature_per_m = 0.0
        self._sliding_at_start_s = sliding_s

    def unknown(self, sliding_s: float) -> bool:
        """The contact's curve is still taken to be the tightest: the lock's learning has not settled in it."""
        return sliding_s - self._sliding_at_start_s < self.learn_s

    def step(self, turn_per_m: np.ndarray, heading_xy: np.ndarray, sliding_s: float) -> CurveLimit:
        """Limits for a reference heading along ``heading_xy`` (unit, x-y), from the lock's learnt turn rate per
        velocity ``turn_per_m`` (rad/m, world) and its sliding time ``sliding_s``."""
        self.curvature_per_m = max(self.curvature_per_m, float(np.linalg.norm(turn_per_m[:, :2] @ heading_xy)))
        learnt = self.curvature_per_m
        curvature = max(learnt, self.unknown_curvature_per_m) if self.unknown(sliding_s) else learnt
        return CurveLimit(_limit(self.turn_max_rad_s, curvature, self.speed_max_m_s),
                          _limit(self.turn_accel_max_rad_s2, learnt, self.accel_max_m_s2))


def _limit(turn_max: float, curvature_per_m: float, configured: float) -> float | None:
    """turn_max / curvature where that is below the configured limit (None otherwise, or with turn_max 0: off)."""
    if turn_max == 0.0 or curvature_per_m * configured <= turn_max:
        return None
    return turn_max / curvature_per_m
