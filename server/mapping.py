"""Finger position on the picture -> tool reference on the surface.

Pipeline: normalised image point (u right, v down, both in [0, 1]) -> world x-y (camera ray
onto the surface, or the paper's PPM screen formula) -> workspace clamp -> jump guard
against the current tool position -> speed/acceleration-limited reference (stepped by the
control loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import Config, MappingConfig, WorkspaceConfig
from .sim.scene import camera_pos, camera_xmat


class CameraModel:
    """Pinhole model of the overhead camera, MuJoCo convention (looks along its -z, up is +y)."""

    def __init__(self, cfg: Config) -> None:
        self.width = cfg.camera.width
        self.height = cfg.camera.height
        self.pos = camera_pos(cfg)
        self.rot = camera_xmat(cfg)  # columns: camera axes in world
        self.tan_half_y = math.tan(math.radians(cfg.camera.fovy_deg) / 2)
        self.tan_half_x = self.tan_half_y * self.width / self.height

    def ray(self, u: float, v: float) -> np.ndarray:
        """World direction of the ray through normalised image point (u, v)."""
        d_cam = np.array([(2 * u - 1) * self.tan_half_x, (1 - 2 * v) * self.tan_half_y, -1.0])
        return self.rot @ d_cam

    def to_plane(self, u: float, v: float, plane_z_m: float) -> np.ndarray:
        """Where the ray through (u, v) meets the horizontal plane z = plane_z_m."""
        d = self.ray(u, v)
        if d[2] >= 0:
            raise ValueError("the camera ray does not reach the surface")
        s = (plane_z_m - self.pos[2]) / d[2]
        return self.pos + s * d

    def project(self, p_world: np.ndarray) -> tuple[float, float]:
        """Normalised image point of a world point (inverse of ``to_plane``)."""
        p_cam = self.rot.T @ (np.asarray(p_world) - self.pos)
        depth = -p_cam[2]
        return (
            0.5 * (1 + p_cam[0] / (depth * self.tan_half_x)),
            0.5 * (1 - p_cam[1] / (depth * self.tan_half_y)),
        )


def clamp_to_workspace(xy: np.ndarray, ws: WorkspaceConfig) -> np.ndarray:
    return np.array([np.clip(xy[0], ws.x_min_m, ws.x_max_m), np.clip(xy[1], ws.y_min_m, ws.y_max_m)])


@dataclass(frozen=True)
class MappedInput:
    """Outcome of mapping one input: the clamped point and whether it may move the reference."""

    point_xy_m: np.ndarray
    accepted: bool
    reason: str = ""


class InputMapper:
    """Turns finger coordinates into accepted surface targets (stateless apart from config)."""

    def __init__(self, cfg: Config) -> None:
        self.cfg: MappingConfig = cfg.mapping
        self.workspace = cfg.workspace
        self.camera = CameraModel(cfg)
        self.surface_z_m = cfg.surface.height_m

    def to_world(self, u: float, v: float) -> np.ndarray:
        """Surface point (x, y) for a normalised image point, before clamping."""
        if self.cfg.mode == "collocated":
            return self.camera.to_plane(u, v, self.surface_z_m)[:2]
        s = self.cfg.screen
        x_mm = (v * s.height_px / s.ppm + s.c1_mm) * s.k
        y_mm = (u * s.width_px / s.ppm + s.c2_mm) * s.k
        return np.array(s.origin_xy_m) + np.array([x_mm, y_mm]) / 1000.0

    def map(self, u: float, v: float, tool_xy_m: np.ndarray) -> MappedInput:
        point = clamp_to_workspace(self.to_world(u, v), self.workspace)
        if np.linalg.norm(point - np.asarray(tool_xy_m)[:2]) > self.cfg.d_max_m:
            return MappedInput(point, False, "farther than d_max from the tool")
        return MappedInput(point, True)


class ReferenceLimiter:
    """Moves the reference toward the target with bounded speed and acceleration.

    Stepped once per control tick; it brakes so as to stop on the target, never overshoot.
    """

    def __init__(self, cfg: MappingConfig, start_xy_m: np.ndarray) -> None:
        self.v_max = cfg.v_max_m_s
        self.a_max = cfg.a_max_m_s2
        self.pos = np.array(start_xy_m, dtype=float)[:2]
        self.vel = np.zeros(2)

    def step(self, target_xy_m: np.ndarray, dt_s: float) -> np.ndarray:
        err = np.asarray(target_xy_m) - self.pos
        dist = float(np.linalg.norm(err))
        if dist < 1e-7 and float(np.linalg.norm(self.vel)) < self.a_max * dt_s:
            self.pos = np.array(target_xy_m, dtype=float)
            self.vel[:] = 0.0
            return self.pos
        # Fastest speed from which braking at a_max in whole ticks of dt_s still stops on the
        # target: n ticks of a_max*dt_s velocity decrements cover a*dt^2*n(n+1)/2. (The
        # continuous-time sqrt(2*a*dist) allows a little more, which near the target left a
        # velocity the last tick could only kill with a jump of ~10 x a_max.)
        a_dt = self.a_max * dt_s
        n_ticks = math.sqrt(0.25 + 2 * dist / (a_dt * dt_s)) - 0.5
        speed = min(self.v_max, a_dt * n_ticks)
        v_des = err / dist * speed if dist > 0 else np.zeros(2)
        dv = v_des - self.vel
        dv_norm = float(np.linalg.norm(dv))
        if dv_norm > self.a_max * dt_s:
            dv *= self.a_max * dt_s / dv_norm
        self.vel += dv
        step = self.vel * dt_s
        if float(np.linalg.norm(step)) >= dist:  # arrive exactly
            self.pos = np.array(target_xy_m, dtype=float)
            self.vel[:] = 0.0
        else:
            self.pos = self.pos + step
        return self.pos
