"""The one reference limiter: the tangential reference, bounded in speed and acceleration, then filtered.

The operator's target reaches the controller at the pace of the network and can jump (a new
touch, an input lost on the way, the reference frozen when the operator goes silent); the tool
must not. ``ReferenceLimiter`` moves the reference toward the target with bounded speed and
acceleration and brakes so as to stop on it, never past it; a first-order filter
(``ref_filter_tau_s``, Franka practice) then takes the corners off. The force controller and the
fixed-depth baseline both take their x-y reference through ``TangentialReference``, so the limit
lives in one place, beside the force loop that runs at the robot.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import ControllerConfig
from .filters import LowPass

ARRIVED_M = 1e-7  # closer than this, at a speed one tick of braking can kill, counts as there


class ReferenceLimiter:
    """Moves a point toward its target with bounded speed and acceleration; stepped once per tick."""

    def __init__(self, speed_max_m_s: float, accel_max_m_s2: float, start_xy_m: np.ndarray) -> None:
        if speed_max_m_s <= 0.0 or accel_max_m_s2 <= 0.0:
            raise ValueError("the reference limiter needs positive speed and acceleration limits")
        self.v_max = speed_max_m_s
        self.a_max = accel_max_m_s2
        self.pos = np.array(start_xy_m, dtype=float)[:2]
        self.vel = np.zeros(2)

    def step(self, target_xy_m: np.ndarray, dt_s: float, speed_max_m_s: float | None = None,
             accel_max_m_s2: float | None = None) -> np.ndarray:
        """One tick toward the target, at most ``speed_max_m_s`` and ``accel_max_m_s2`` if given (never above
        ``v_max`` and ``a_max``)."""
        v_max = self.v_max if speed_max_m_s is None else min(speed_max_m_s, self.v_max)
        a_max = self.a_max if accel_max_m_s2 is None else min(accel_max_m_s2, self.a_max)
        err = np.asarray(target_xy_m) - self.pos
        dist = float(np.linalg.norm(err))
        if dist < ARRIVED_M and float(np.linalg.norm(self.vel)) < a_max * dt_s:
            self.pos = np.array(target_xy_m, dtype=float)
            self.vel[:] = 0.0
            return self.pos
        # Fastest speed from which braking at a_max in whole ticks of dt_s still stops on the
        # target: n ticks of a_max*dt_s velocity decrements cover a*dt^2*n(n+1)/2. (The
        # continuous-time sqrt(2*a*dist) allows a little more, which near the target leaves a
        # velocity the last tick can only kill with a jump of ~10 x a_max.)
        a_dt = a_max * dt_s
        n_ticks = math.sqrt(0.25 + 2 * dist / (a_dt * dt_s)) - 0.5
        speed = min(v_max, a_dt * n_ticks)
        v_des = err / dist * speed if dist > 0 else np.zeros(2)
        dv = v_des - self.vel
        dv_norm = float(np.linalg.norm(dv))
        if dv_norm > a_dt:
            dv *= a_dt / dv_norm
        self.vel += dv
        step = self.vel * dt_s
        if float(np.linalg.norm(step)) >= dist:  # arrive exactly
            self.pos = np.array(target_xy_m, dtype=float)
            self.vel[:] = 0.0
        else:
            self.pos = self.pos + step
        return self.pos


class TangentialReference:
    """The controller's x-y reference: the limiter, then the first-order filter."""

    def __init__(self, cfg: ControllerConfig, start_xy_m: np.ndarray, dt_s: float) -> None:
        self.dt_s = dt_s
        self.limiter = ReferenceLimiter(cfg.ref_speed_max_m_s, cfg.ref_accel_max_m_s2, start_xy_m)
        self._filter = LowPass(cfg.ref_filter_tau_s, dt_s)

    @property
    def position_xy_m(self) -> np.ndarray:
        """Where the limited reference is now (before the filter): where a held reference stops."""
        return self.limiter.pos

    def step(self, goal_xy_m: np.ndarray, speed_max_m_s: float | None = None,
             accel_max_m_s2: float | None = None) -> np.ndarray:
        """One control period toward the goal (at most ``speed_max_m_s`` and ``accel_max_m_s2`` if given); returns
        the filtered reference."""
        return self._filter(self.limiter.step(goal_xy_m, self.dt_s, speed_max_m_s, accel_max_m_s2))

    @property
    def speed_m_s(self) -> float:
        """How fast the limited reference moves now."""
        return float(np.linalg.norm(self.limiter.vel))

    def arrived(self, goal_xy_m: np.ndarray) -> bool:
        """The limited reference stands on the goal."""
        return bool(np.array_equal(self.limiter.pos, goal_xy_m)) and not self.limiter.vel.any()

    def heading(self, goal_xy_m: np.ndarray) -> np.ndarray:
        """Unit x-y direction the reference moves in (toward the goal from rest); zero when there."""
        d = self.limiter.vel if self.limiter.vel.any() else np.asarray(goal_xy_m, dtype=float) - self.limiter.pos
        n = float(np.linalg.norm(d))
        return d / n if n > 0.0 else np.zeros(2)
