"""Plane curves for the tasks: blended polylines parametrised by true arc length.

Every path is held as one dense polyline (points a fraction of a millimetre apart) with its
cumulative length, so ``point_at(s)`` is a linear interpolation in arc length and a point
moving at a constant ``ds/dt`` moves at that speed in the plane. Sharp corners are replaced
by circular fillets before sampling; a curve that is smooth already (the sinusoid) is
sampled as it is. All lengths are metres, in whatever plane frame the caller works in.
"""

from __future__ import annotations

import math

import numpy as np


class PathGeometryError(ValueError):
    """A path that cannot be built (too few points, zero length, bad radius)."""


class ArcPath:
    """A planar polyline parametrised by arc length s in [0, length_m]."""

    def __init__(self, points_m: np.ndarray) -> None:
        pts = np.asarray(points_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise PathGeometryError("a path needs at least two 2-D points")
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate([[True], seg > 1e-12])  # drop repeated points
        self.points_m = pts[keep]
        if len(self.points_m) < 2:
            raise PathGeometryError("a path needs a non-zero length")
        self.s_m = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.points_m, axis=0), axis=1))])

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    @property
    def start_m(self) -> np.ndarray:
        return self.points_m[0].copy()

    def point_at(self, s_m: float) -> np.ndarray:
        """Point at arc length s (clamped to the ends)."""
        s = min(max(s_m, 0.0), self.length_m)
        return self.points_at(np.array([s]))[0]

    def points_at(self, s_m: np.ndarray) -> np.ndarray:
        """Points at many arc lengths, shape (n, 2)."""
        s = np.clip(np.asarray(s_m, dtype=float), 0.0, self.length_m)
        x, y = self.points_m.T
        return np.column_stack([np.interp(s, self.s_m, x), np.interp(s, self.s_m, y)])

    def distance_m(self, p_m: np.ndarray) -> float:
        """Shortest distance from a point to the path (exact for the polyline)."""
        a, b = self.points_m[:-1], self.points_m[1:]
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", np.asarray(p_m) - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        closest = a + t[:, None] * ab
        return float(np.min(np.linalg.norm(closest - np.asarray(p_m), axis=1)))

    def tangent_at(self, s_m: float) -> np.ndarray:
        """Unit direction of travel at arc length s (that of the segment holding s)."""
        i = int(np.clip(np.searchsorted(self.s_m, s_m, side="right") - 1, 0, len(self.s_m) - 2))
        d = self.points_m[i + 1] - self.points_m[i]
        return d / np.linalg.norm(d)

    def nearest_s_m(self, p_m: np.ndarray, s_min_m: float = 0.0, s_max_m: float = math.inf) -> float:
        """Arc length of the path point nearest to p, searched within [s_min, s_max].

        The window lets a follower keep to its own stretch where the path passes close to
        itself (neighbouring passes of a lawnmower, lobes of a sinusoid).
        """
        lo = int(np.clip(np.searchsorted(self.s_m, s_min_m, side="right") - 1, 0, len(self.s_m) - 2))
        hi = int(np.clip(np.searchsorted(self.s_m, s_max_m, side="left"), lo + 1, len(self.s_m) - 1))
        a, b = self.points_m[lo:hi], self.points_m[lo + 1:hi + 1]
        ab = b - a
        seg_len = np.sqrt(np.einsum("ij,ij->i", ab, ab))
        t = np.clip(np.einsum("ij,ij->i", np.asarray(p_m) - a, ab) / seg_len**2, 0.0, 1.0)
        d = np.linalg.norm(a + t[:, None] * ab - np.asarray(p_m), axis=1)
        i = int(np.argmin(d))
        return float(np.clip(self.s_m[lo + i] + t[i] * seg_len[i], s_min_m, s_max_m))

    def resampled(self, spacing_m: float) -> np.ndarray:
        """Points about ``spacing_m`` apart along the path, both ends included."""
        n = max(1, math.ceil(self.length_m / spacing_m))
        return self.points_at(np.linspace(0.0, self.length_m, n + 1))


def sample_curve(fn, t0: float, t1: float, spacing_m: float) -> np.ndarray:
    """Sample a smooth parametric curve ``fn(t) -> (n, 2)`` so neighbours are ~spacing_m apart.

    A coarse pass estimates the length per unit t; the fine pass then picks the count.
    """
    coarse = fn(np.linspace(t0, t1, 1001))
    length = float(np.sum(np.linalg.norm(np.diff(coarse, axis=0), axis=1)))
    n = max(2, math.ceil(length / spacing_m) + 1)
    return fn(np.linspace(t0, t1, n))


def blend_corners(points_m: np.ndarray, radius_m: float, spacing_m: float) -> np.ndarray:
    """Replace each interior corner of a polyline by a circular fillet of ``radius_m``.

    The radius shrinks where a segment is too short to hold both tangent lengths (each
    fillet may use at most half of a neighbouring segment), so the result stays a
    continuous-tangent curve through every segment's middle. Arcs are sampled at
    ``spacing_m``; straight parts keep their end points only.
    """
    pts = np.asarray(points_m, dtype=float)
    if radius_m < 0:
        raise PathGeometryError("blend radius must be >= 0")
    if len(pts) < 3 or radius_m == 0:
        return pts.copy()
    out = [pts[0]]
    for i in range(1, len(pts) - 1):
        p_prev, p, p_next = pts[i - 1], pts[i], pts[i + 1]
        d_in, d_out = p - p_prev, p_next - p
        l_in, l_out = float(np.linalg.norm(d_in)), float(np.linalg.norm(d_out))
        u_in, u_out = d_in / l_in, d_out / l_out
        turn = math.atan2(u_in[0] * u_out[1] - u_in[1] * u_out[0], float(u_in @ u_out))
        if abs(turn) < 1e-9:
            continue  # collinear: no corner
        if abs(abs(turn) - math.pi) < 1e-9:
            raise PathGeometryError("a path may not reverse on itself (180 degree corner)")
        half_tan = math.tan(abs(turn) / 2)
        r = min(radius_m, 0.5 * min(l_in, l_out) / half_tan)
        tangent_len = r * half_tan
        a = p - u_in * tangent_len
        normal = np.array([-u_in[1], u_in[0]]) * math.copysign(1.0, turn)  # toward the centre
        centre = a + normal * r
        n_arc = max(2, math.ceil(r * abs(turn) / spacing_m) + 1)
        phi0 = math.atan2(a[1] - centre[1], a[0] - centre[0])
        phis = phi0 + np.linspace(0.0, turn, n_arc)
        out.extend(np.column_stack([centre[0] + r * np.cos(phis), centre[1] + r * np.sin(phis)]))
    out.append(pts[-1])
    return np.array(out)
