"""Work surfaces of known geometry and known normal stiffness: flat, incline, cylinder, sphere.

Each surface is a body on a slide joint with a linear spring ``k`` (``surface.stiffness_n_per_m``)
and a stiff contact (the surface geom has ``priority`` so its contact parameters win), and its
weight is compensated, so pressing with F moves it by F / k along the joint:

* flat, incline: the joint runs along the surface normal, so the normal stiffness is k
  everywhere;
* cylinder, sphere: the joint runs along world z through the crest, so at the crest the
  normal stiffness is k and at a point whose normal is tilted by phi from vertical it is
  k / cos^2(phi) (only the vertical part of the push compresses the spring).

The contact's impedance rises from ``contact_impedance_at_touch`` at zero penetration to
``contact_impedance`` at ``contact_width_m``: at the full impedance from the first nanometre the
tip sat nanometres deep, and one step of straight-line motion over a curve (v^2 dt^2 / 2R, 11 nm
at 50 mm/s on R 0.1 m) left it exactly touching: a step without contact, a double force the next.

``SurfaceGeometry`` gives the analytic height and outward normal at the rest position; the
simulator uses it to build the body, and tests, checks and benchmarks use it as ground
truth. The controller never sees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ..config import SurfaceConfig

SURFACE_BODY = "surface"
SURFACE_JOINT = "surface_slide"
SURFACE_GEOM = "work_surface"
UP = np.array([0.0, 0.0, 1.0])


def _rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues: rotation by ``angle_rad`` about the unit vector ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1 - math.cos(angle_rad)) * k @ k


def _quat(rot: np.ndarray) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot.reshape(-1))
    return q.tolist()


@dataclass(frozen=True)
class SurfaceGeometry:
    """Analytic shape of the surface at rest (world frame, metres)."""

    kind: str
    crest_m: np.ndarray  # (3,) world point of the top face at the centre / the crest
    axis: np.ndarray  # (3,) horizontal unit vector: incline tilt axis or cylinder axis
    rot: np.ndarray  # (3, 3) surface body frame in world (z = outward normal at the crest)
    radius_m: float

    @classmethod
    def from_config(cls, s: SurfaceConfig) -> SurfaceGeometry:
        a = math.radians(s.axis_deg)
        axis = np.array([math.cos(a), math.sin(a), 0.0])
        tilt = math.radians(s.incline_deg) if s.type == "incline" else 0.0
        crest = np.array([s.center_xy_m[0], s.center_xy_m[1], s.height_m])
        return cls(s.type, crest, axis, _rotation_about(axis, tilt), s.radius_m)

    @property
    def slide_axis(self) -> np.ndarray:
        """World direction of the spring joint (outward)."""
        return self.rot[:, 2].copy() if self.kind in ("flat", "incline") else UP.copy()

    def _centre_of_curvature(self, p: np.ndarray) -> np.ndarray:
        c = self.crest_m - self.radius_m * UP
        if self.kind == "cylinder":
            c = c + np.dot(p - c, self.axis) * self.axis
        return c

    def normal_at(self, p_m: np.ndarray) -> np.ndarray:
        """Outward unit normal of the surface at (or nearest to) the world point ``p_m``."""
        if self.kind in ("flat", "incline"):
            return self.rot[:, 2].copy()
        d = np.asarray(p_m, dtype=float) - self._centre_of_curvature(p_m)
        return d / np.linalg.norm(d)

    def height_at(self, xy_m: np.ndarray) -> float:
        """World z of the surface above the world point (x, y)."""
        dxy = np.array([xy_m[0] - self.crest_m[0], xy_m[1] - self.crest_m[1], 0.0])
        if self.kind in ("flat", "incline"):
            n = self.rot[:, 2]
            return float(self.crest_m[2] - np.dot(n, dxy) / n[2])
        if self.kind == "cylinder":
            dxy = dxy - np.dot(dxy, self.axis) * self.axis
        w2 = float(np.dot(dxy, dxy))
        return float(self.crest_m[2] - self.radius_m + math.sqrt(max(self.radius_m**2 - w2, 0.0)))

    def point_at(self, xy_m: np.ndarray) -> np.ndarray:
        """The surface point above the world point (x, y)."""
        return np.array([xy_m[0], xy_m[1], self.height_at(xy_m)])


def contact_solref(s: SurfaceConfig) -> list[float]:
    """MuJoCo solref of the surface contact: its time constant, critically damped."""
    return [s.contact_timeconst_s, 1.0]


def contact_solimp(s: SurfaceConfig) -> list[float]:
    """MuJoCo solimp of the surface contact: the impedance rising over ``contact_width_m`` (see above)."""
    return [s.contact_impedance_at_touch, s.contact_impedance, s.contact_width_m, 0.5, 2.0]


def add_surface(spec: mujoco.MjSpec, s: SurfaceConfig, material: str) -> SurfaceGeometry:
    """Add the surface body, its spring joint and its contact geom; returns its geometry."""
    geo = SurfaceGeometry.from_config(s)
    body = spec.worldbody.add_body(name=SURFACE_BODY, pos=geo.crest_m.tolist(), quat=_quat(geo.rot))
    body.explicitinertial = True
    body.mass = s.mass_kg
    body.inertia = [s.mass_kg * 0.01] * 3
    body.gravcomp = 1.0
    k = s.stiffness_n_per_m
    axis_local = geo.rot.T @ geo.slide_axis
    joint = body.add_joint(name=SURFACE_JOINT, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis_local.tolist())
    joint.stiffness = [k, 0.0, 0.0]
    joint.damping = [2.0 * s.damping_ratio * math.sqrt(k * s.mass_kg), 0.0, 0.0]
    common = dict(
        name=SURFACE_GEOM, material=material, contype=1, conaffinity=1, condim=1, priority=1,
        solref=contact_solref(s), solimp=contact_solimp(s), density=0,
    )
    half_t = s.thickness_m / 2
    if s.type in ("flat", "incline"):
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0, 0, -half_t],
                      size=[s.size_xy_m[0] / 2, s.size_xy_m[1] / 2, half_t], **common)
    elif s.type == "cylinder":
        along = _rotation_about(np.array([0.0, 1.0, 0.0]), math.pi / 2)  # local z -> x
        spin = _rotation_about(UP, math.radians(s.axis_deg))
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[0, 0, -s.radius_m], quat=_quat(spin @ along),
                      size=[s.radius_m, s.size_xy_m[0] / 2, 0], **common)
    else:
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[0, 0, -s.radius_m], size=[s.radius_m, 0, 0],
                      **common)
    return geo
