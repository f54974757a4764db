"""Curve governor: the tangential reference slows, and speeds up and turns round gently, where the surface curves.

Sliding at v over a surface of curvature kappa (rad/m along the path) turns its normal under the
tool at kappa v. The surface lock follows a turn of ``curve_turn_max_deg_s`` to about its alignment
target (the 0.1 m cylinder at 50 mm/s, 29 deg/s: 4.4-5.5 deg); much faster, it falls behind, the
tool presses across the surface and the contact goes (at 0.1 m/s, 57 deg/s, from 30 kN/m). So
the reference's speed is held to turn_max / kappa, kappa from the lock's learnt curvature along
the heading. At the start of a contact the curvature is unknown: until the lock has slid as far as
it would while its learning settles at the speed the tightest curve allows (4 / omega_n, omega_n =
sqrt(``sliding_integral_1_s2``): 0.53 s at 52 mm/s, 28 mm; never, with the learning off) it is
taken to be the tightest the controller is specified for (``curve_radius_min_m``). Distance, not
time: the lock learns from the normal's turn, which a slow start does not show (counted in time,
a start held to the gentler acceleration below left the 0.1 m cylinder learnt at 5.4 /m of its
8.9). The learnt curvature dips when the lock falls behind (its error then reads as a straighter
surface), and a limit that followed it would speed up into the loss, so the governor keeps the
largest curvature learnt in the contact.

The turn's acceleration is held the same way, to ``curve_turn_accel_max_deg_s2`` / kappa: where the
sweep turns round on a curve, the tool's turn reverses with it, the orientation loop falls behind
the reversal and the tool trails its reference, then overshoots it to catch up (on the 0.1 m
cylinder at 10 kN/m and 50 mm/s the centre reached 76 mm/s after the turn-round, against 54 mm/s
on a 25 deg incline, where the tool does not turn), and the force dips while it does.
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
        self.unknown_curvature_per_m = 1.0 / cfg.curve_radius_min_m
        rate = cfg.align.sliding_integral_1_s2
        learn_s = 4.0 / math.sqrt(rate) if rate > 0.0 else math.inf  # the learning's settling time
        unknown_speed = _limit(self.turn_max_rad_s, self.unknown_curvature_per_m, self.speed_max_m_s)
        self.learn_m = learn_s * (unknown_speed or self.speed_max_m_s)  # slid in that time on the unknown curve
        self.curvature_per_m = 0.0  # the largest learnt in this contact (1/m)
        self._sliding_at_start_m = 0.0

    def start(self, sliding_m: float) -> None:
        """A new contact, on a surface not yet known; ``sliding_m`` is the distance the lock has slid so far."""
        self.curvature_per_m = 0.0
        self._sliding_at_start_m = sliding_m

    def unknown(self, sliding_m: float) -> bool:
        """The contact's curve is still taken to be the tightest: the lock has not slid ``learn_m`` in it yet."""
        return sliding_m - self._sliding_at_start_m < self.learn_m

    def step(self, turn_per_m: np.ndarray, heading_xy: np.ndarray, sliding_m: float) -> CurveLimit:
        """Limits for a reference heading along ``heading_xy`` (unit, x-y), from the lock's learnt turn rate per
        velocity ``turn_per_m`` (rad/m, world) and the distance it has slid, ``sliding_m``."""
        self.curvature_per_m = max(self.curvature_per_m, float(np.linalg.norm(turn_per_m[:, :2] @ heading_xy)))
        curvature = self.curvature_per_m
        if self.unknown(sliding_m):
            curvature = max(curvature, self.unknown_curvature_per_m)
        return CurveLimit(_limit(self.turn_max_rad_s, curvature, self.speed_max_m_s),
                          _limit(self.turn_accel_max_rad_s2, curvature, self.accel_max_m_s2))


def _limit(turn_max: float, curvature_per_m: float, configured: float) -> float | None:
    """turn_max / curvature where that is below the configured limit (None otherwise, or with turn_max 0: off)."""
    if turn_max == 0.0 or curvature_per_m * configured <= turn_max:
        return None
    return turn_max / curvature_per_m
