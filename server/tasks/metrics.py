"""Live task scoring on a fine grid in surface coordinates.

Only what the swab touched with adequate force counts: each control tick at which the
normal force is at least ``tasks.swab_force_share`` of the target force paints the swab
footprint (a disk of ``tasks.swab_diameter_m``) swept from the last painted point, so fast
moves leave no holes between ticks. The target is rasterised on the same grid: the
rectangle of a fill task, or the band the footprint sweeps along a path. Then

* coverage_pct = swabbed target cells / target cells,
* excess_pct = swabbed cells outside the target / target cells (can exceed 100),
* path_rms_mm = rms distance of the tool tip from the path over the task (path tasks),
* force statistics over the task's ticks, and contact losses (contact -> no contact, with
  the hysteresis ``tasks.contact_on_n`` / ``tasks.contact_off_n``).

A cell counts as inside a shape when its centre is.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..config import TasksConfig
from .geometry import ArcPath
from .paths import Task

CM2_PER_M2 = 1e4


@dataclass(frozen=True)
class TaskScore:
    """A task's figures so far (or final): times in s, areas in cm^2, forces in N."""

    completion_s: float
    coverage_pct: float
    excess_pct: float
    path_rms_mm: float | None
    force_rms_err_n: float | None
    force_min_n: float | None
    force_max_n: float | None
    contact_losses: int
    target_area_cm2: float
    swabbed_area_cm2: float

    def to_dict(self) -> dict:
        return asdict(self)


class CoverageGrid:
    """Boolean cells over the plate, centred on the surface origin; paints swept disks."""

    def __init__(self, size_m: tuple[float, float], cell_m: float) -> None:
        self.cell_m = cell_m
        self.n = (math.ceil(size_m[0] / cell_m), math.ceil(size_m[1] / cell_m))
        self.lo_m = -np.array(self.n) * cell_m / 2
        self.x_m = self.lo_m[0] + (np.arange(self.n[0]) + 0.5) * cell_m
        self.y_m = self.lo_m[1] + (np.arange(self.n[1]) + 0.5) * cell_m

    def empty(self) -> np.ndarray:
        return np.zeros(self.n, dtype=bool)

    def paint_capsule(self, mask: np.ndarray, a_m: np.ndarray, b_m: np.ndarray, radius_m: float) -> None:
        """Set every cell whose centre lies within radius of the segment a-b."""
        a, b = np.asarray(a_m, dtype=float), np.asarray(b_m, dtype=float)
        lo = np.minimum(a, b) - radius_m
        hi = np.maximum(a, b) + radius_m
        i0, j0 = np.maximum(np.floor((lo - self.lo_m) / self.cell_m).astype(int), 0)
        i1, j1 = np.minimum(np.ceil((hi - self.lo_m) / self.cell_m).astype(int), self.n)
        if i0 >= i1 or j0 >= j1:
            return
        px = self.x_m[i0:i1, None] - a[0]
        py = self.y_m[None, j0:j1] - a[1]
        ab = b - a
        ab2 = float(ab @ ab)
        t = np.clip((px * ab[0] + py * ab[1]) / ab2, 0.0, 1.0) if ab2 > 0 else 0.0
        dx, dy = px - t * ab[0], py - t * ab[1]
        mask[i0:i1, j0:j1] |= dx * dx + dy * dy <= radius_m * radius_m

    def polygon_mask(self, polygon_m: np.ndarray) -> np.ndarray:
        """Cells whose centre is inside a simple polygon (even-odd rule)."""
        x, y = np.meshgrid(self.x_m, self.y_m, indexing="ij")
        inside = np.zeros(self.n, dtype=bool)
        poly = np.asarray(polygon_m, dtype=float)
        for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0)):
            if y0 == y1:
                continue
            crosses = (y0 > y) != (y1 > y)
            x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            inside ^= crosses & (x < x_cross)
        return inside

    def band_mask(self, points_m: np.ndarray, radius_m: float) -> np.ndarray:
        """Cells within radius of a polyline: the area a disk sweeps along it."""
        mask = self.empty()
        for a, b in zip(points_m[:-1], points_m[1:]):
            self.paint_capsule(mask, a, b, radius_m)
        return mask


class TaskMetrics:
    """Scores one run of a task from the tool's tip position and normal force, tick by tick."""

    def __init__(self, task: Task, cfg: TasksConfig, target_force_n: float,
                 grid_size_m: tuple[float, float] | None = None) -> None:
        if target_force_n <= 0:
            raise ValueError("target_force_n must be > 0")
        self.task = task
        self.target_force_n = target_force_n
        self.swab_force_n = cfg.swab_force_share * target_force_n
        self.contact_on_n, self.contact_off_n = cfg.contact_on_n, cfg.contact_off_n
        self.radius_m = cfg.swab_diameter_m / 2
        self.grid = CoverageGrid(grid_size_m or task.frame.size_m, cfg.grid_cell_m)
        self.paint_step_m = cfg.grid_cell_m / 2  # a new capsule every half cell: no holes, few paints
        scoring_points = task.path.resampled(cfg.grid_cell_m)
        if task.kind == "fill":
            self.target = self.grid.polygon_mask(task.area_m)
        else:
            self.target = self.grid.band_mask(scoring_points, self.radius_m)
        # 2 mm chords stay < 0.1 mm off the sinusoid and keep the per-tick distance cheap
        self._scoring_path = ArcPath(scoring_points) if task.kind == "path" else None
        self.swabbed = self.grid.empty()
        self._last_painted: np.ndarray | None = None
        self._pending: np.ndarray | None = None
        self._time_s = 0.0
        self._path_sq_m2s = 0.0
        self._force_sq_n2s = 0.0
        self._force_min_n = math.inf
        self._force_max_n = -math.inf
        self._in_contact = False
        self._contact_losses = 0

    def swabbing_target(self, tip_xy_m: np.ndarray, normal_force_n: float) -> bool:
        """Whether the swab presses hard enough to count, with its centre on a target cell."""
        if normal_force_n < self.swab_force_n:
            return False
        i, j = np.floor((np.asarray(tip_xy_m, dtype=float)[:2] - self.grid.lo_m) / self.grid.cell_m).astype(int)
        return 0 <= i < self.grid.n[0] and 0 <= j < self.grid.n[1] and bool(self.target[i, j])

    def add(self, tip_xy_m: np.ndarray, normal_force_n: float, dt_s: float) -> None:
        """One control tick: tip position in surface coordinates, force pressing in (N)."""
        p = np.asarray(tip_xy_m, dtype=float)[:2]
        self._time_s += dt_s
        err = normal_force_n - self.target_force_n
        self._force_sq_n2s += err * err * dt_s
        self._force_min_n = min(self._force_min_n, normal_force_n)
        self._force_max_n = max(self._force_max_n, normal_force_n)
        if self._in_contact and normal_force_n < self.contact_off_n:
            self._in_contact = False
            self._contact_losses += 1
        elif not self._in_contact and normal_force_n > self.contact_on_n:
            self._in_contact = True
        if self._scoring_path is not None:
            self._path_sq_m2s += self._scoring_path.distance_m(p) ** 2 * dt_s
        if normal_force_n >= self.swab_force_n:
            if self._last_painted is None:
                self.grid.paint_capsule(self.swabbed, p, p, self.radius_m)
                self._last_painted = p.copy()
            elif float(np.linalg.norm(p - self._last_painted)) >= self.paint_step_m:
                self.grid.paint_capsule(self.swabbed, self._last_painted, p, self.radius_m)
                self._last_painted = p.copy()
            self._pending = p.copy()
        else:
            self._flush()
            self._last_painted = None

    def _flush(self) -> None:
        """Paint the short stretch since the last capsule (a stroke's end, or before a report)."""
        if self._last_painted is not None and self._pending is not None:
            self.grid.paint_capsule(self.swabbed, self._last_painted, self._pending, self.radius_m)
            self._last_painted = self._pending.copy()

    def score(self) -> TaskScore:
        """The figures so far; cheap enough to call a few times a second for a live HUD."""
        self._flush()
        cell_cm2 = self.grid.cell_m**2 * CM2_PER_M2
        target_cells = int(self.target.sum())
        inside = int((self.swabbed & self.target).sum())
        outside = int((self.swabbed & ~self.target).sum())
        t = self._time_s
        return TaskScore(
            completion_s=t,
            coverage_pct=100.0 * inside / target_cells,
            excess_pct=100.0 * outside / target_cells,
            path_rms_mm=(1e3 * math.sqrt(self._path_sq_m2s / t)
                         if self._scoring_path is not None and t > 0 else None),
            force_rms_err_n=math.sqrt(self._force_sq_n2s / t) if t > 0 else None,
            force_min_n=self._force_min_n if t > 0 else None,
            force_max_n=self._force_max_n if t > 0 else None,
            contact_losses=self._contact_losses,
            target_area_cm2=target_cells * cell_cm2,
            swabbed_area_cm2=(inside + outside) * cell_cm2,
        )
