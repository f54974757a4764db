"""Surface locks that read the simulator's truth: what bounds the accuracy on a curve.

A diagnostic for ``touchteleop check control --lock``, never a controller a robot runs: each
replaces one part of the surface lock (``control.alignment``) with the simulator's ground truth,
so an episode shows what is left of an error when that part is perfect.

* ``true-normal``: the lock reads the analytic inward normal at the true contact point in place
  of the wrench's estimate (no noise, no filter lag); its own loop (gains, curvature learning,
  rate limits) runs as it is;
* ``true-reference``: while sliding, the reference axis is the true normal every period and its
  feed-forward turn rate the true normal's (and the curvature the curve governor reads, the true
  one along the sliding), so what is left is the arm following the reference and the force loop
  under a curved path.

With ``wrench`` the controller's own lock runs.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..control.alignment import SurfaceAlignment
from ..control.baseline import DepthImpedance
from ..control.controller import Controller
from ..control.vec import cross3, rotation_onto
from ..sim.robot import SimRobot


class TrueNormalLock(SurfaceAlignment):
    """The controller's lock, reading the true normal (unfiltered, so no lead for a filter's lag, and
    nothing taken from the tip's path)."""

    def __init__(self, base: SurfaceAlignment, robot: SimRobot) -> None:
        cfg = base.cfg.model_copy(update={"lead_filter_lag": False, "path_normal": False})
        super().__init__(cfg, base.lever_m, base.radius_m, base.dt_s, base.rot_ref, base.curvature_max_per_m)
        self.robot = robot

    def measured_normal(self, force_w: np.ndarray, moment_centre_w: np.ndarray) -> np.ndarray:
        return self.robot.true_inward_normal()


class TrueReferenceLock(SurfaceAlignment):
    """The controller's lock when still; while sliding the reference is the true normal."""

    def __init__(self, base: SurfaceAlignment, robot: SimRobot) -> None:
        super().__init__(base.cfg, base.lever_m, base.radius_m, base.dt_s, base.rot_ref,
                         base.curvature_max_per_m)
        self.robot = robot
        self._normal_prev: np.ndarray | None = None

    def update(self, force_w: np.ndarray, moment_w: np.ndarray, tool_axis: np.ndarray,
               velocity_w: np.ndarray, still_gain_1_s: float, may_slide: bool = True,
               stiffness_n_per_m: float | None = None, curve_learnt: bool = True) -> float:
        tilt = super().update(force_w, moment_w, tool_axis, velocity_w, still_gain_1_s, may_slide, stiffness_n_per_m,
                              curve_learnt)
        if not self.sliding:
            self._normal_prev = None
            return tilt
        n = self.robot.true_inward_normal()
        self.rot_ref = pin.exp3(rotation_onto(self.axis, n)[0]) @ self.rot_ref
        prev, self._normal_prev = self._normal_prev, n
        self.omega_ref_rad_s[:] = 0.0 if prev is None else cross3(prev, n) / self.dt_s
        v = velocity_w - float(velocity_w @ self.axis) * self.axis
        # the curve governor reads the learnt curvature: give it the true one (the wrench's would be
        # learnt against a reference it no longer sets, and held the tool to a crawl)
        self.turn_per_m = np.outer(self.omega_ref_rad_s, v) / float(v @ v)
        return tilt


def install_lock(controller: Controller | DepthImpedance, robot: SimRobot, lock: str) -> None:
    """Replace the controller's surface lock by a truth-reading one (``wrench`` keeps its own); the
    scenario has checked the name and that the driver has a lock (``Scenario.overrides``)."""
    if lock != "wrench":
        controller.alignment = TRUTH_LOCKS[lock](controller.alignment, robot)


TRUTH_LOCKS = {"true-normal": TrueNormalLock, "true-reference": TrueReferenceLock}
