"""Swabbing tasks as data: one definition gives the overlay, the playback path and the target.

A task is written in its own *task frame* (x along its length, metres), placed on the work
surface by ``tasks.origin_surface_m`` and ``tasks.yaw_deg``, and scored in *surface
coordinates* (the plate's own frame: origin at its centre, axes along its edges). Two kinds:

* ``path``: follow a curve; the target is the band the swab footprint sweeps along it.
* ``fill``: swab a rectangle; the target is the rectangle, and the autonomous plan (and
  the scripted operators' route) is a serpentine lawnmower whose passes cover it.

The built-in tasks (``sinusoid``, ``rectangle``, ``lawnmower``) come from ``config.tasks``;
more can be added from a JSON file (``tasks.file``) of the form
``{"tasks": [{"name": ..., "kind": "path", "path": {"type": "polyline", "points_m": [[x, y], ...]},
"speed_m_s": 0.02}, ...]}`` with the shapes defined below.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..config import Config, TasksConfig, WorkspaceConfig
from .geometry import ArcPath, blend_corners, sample_curve

OVERLAY_SPACING_M = 0.002  # overlay polylines: 2 mm apart is smooth on any screen


class TaskDefinitionError(ValueError):
    """A task definition that cannot be built or placed (bad shape, outside the workspace)."""


class _Shape(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SinusoidShape(_Shape):
    """y = A sin(2 pi (x - x0) / wavelength) over ``periods`` periods, centred on the task origin."""

    type: Literal["sinusoid"]
    amplitude_m: float = Field(gt=0.0)
    wavelength_m: float = Field(gt=0.0)
    periods: float = Field(gt=0.0)


class PolylineShape(_Shape):
    """A polyline in the task frame; its corners are blended with ``tasks.blend_radius_m``."""

    type: Literal["polyline"]
    points_m: list[tuple[float, float]] = Field(min_length=2)


class LawnmowerShape(_Shape):
    """Serpentine passes along x, ``pass_spacing_m`` apart, planned to cover a rectangle."""

    type: Literal["lawnmower"]
    size_m: tuple[float, float]
    center_m: tuple[float, float] = (0.0, 0.0)
    pass_spacing_m: float = Field(gt=0.0)
    plan_margin_m: float = Field(0.0, ge=0.0)


class RectangleArea(_Shape):
    type: Literal["rectangle"]
    size_m: tuple[float, float]
    center_m: tuple[float, float] = (0.0, 0.0)


PathShape = Annotated[SinusoidShape | PolylineShape | LawnmowerShape, Field(discriminator="type")]


class TaskDef(_Shape):
    """One task as written in a file: a path to follow, or a rectangle to fill with its plan."""

    name: str = Field(min_length=1, max_length=40, pattern=r"^[a-z0-9_-]+$")
    kind: Literal["path", "fill"]
    speed_m_s: float = Field(gt=0.0, description="autonomous playback speed along the path or plan")
    path: PathShape | None = None
    area: RectangleArea | None = None
    pass_spacing_m: float = Field(0.075, gt=0.0, description="fill tasks: lawnmower pass spacing")
    plan_margin_m: float = Field(0.0, ge=0.0, description="fill tasks: see tasks.rectangle.plan_margin_m")


class TaskFile(_Shape):
    tasks: list[TaskDef]


class SurfaceFrame:
    """World <-> surface coordinates of the flat plate: origin at its centre, axes along world x, y."""

    def __init__(self, cfg: Config) -> None:
        if cfg.surface.type != "flat":
            raise TaskDefinitionError(f"tasks are placed on flat surfaces only, not {cfg.surface.type!r}")
        self.origin_world_m = np.array(cfg.surface.center_xy_m, dtype=float)
        self.height_m = cfg.surface.height_m
        self.size_m = tuple(cfg.surface.size_xy_m)

    def to_world_xy(self, st_m: np.ndarray) -> np.ndarray:
        return np.asarray(st_m, dtype=float) + self.origin_world_m

    def from_world_xy(self, xy_m: np.ndarray) -> np.ndarray:
        return np.asarray(xy_m, dtype=float)[..., :2] - self.origin_world_m

    def world_points(self, st_m: np.ndarray) -> np.ndarray:
        """(n, 3) world points on the surface for (n, 2) surface points."""
        xy = self.to_world_xy(st_m)
        return np.column_stack([xy, np.full(len(xy), self.height_m)])


@dataclass(frozen=True)
class Task:
    """A placed task: everything in surface coordinates, plus the frame to reach the world."""

    name: str
    kind: Literal["path", "fill"]
    path: ArcPath  # what playback follows: the path itself, or the fill plan
    area_m: np.ndarray | None  # fill target polygon (n, 2), surface coordinates
    speed_m_s: float
    swab_diameter_m: float
    frame: SurfaceFrame

    def overlay(self) -> dict:
        """What the page draws: the path (dashed yellow) or the area, as world points."""
        def world(points: np.ndarray) -> list[list[float]]:
            return np.round(self.frame.world_points(points), 5).tolist()

        return {
            "name": self.name,
            "kind": self.kind,
            "path": world(self.path.resampled(OVERLAY_SPACING_M)) if self.kind == "path" else None,
            "area": world(self.area_m) if self.area_m is not None else None,
            "plan": world(self.path.resampled(OVERLAY_SPACING_M)) if self.kind == "fill" else None,
            "swab_diameter_m": self.swab_diameter_m,
            "speed_m_s": self.speed_m_s,
        }


def sinusoid_points(shape: SinusoidShape, spacing_m: float) -> np.ndarray:
    half = shape.periods * shape.wavelength_m / 2
    k = 2 * math.pi / shape.wavelength_m

    def curve(x: np.ndarray) -> np.ndarray:
        return np.column_stack([x, shape.amplitude_m * np.sin(k * (x + half))])

    return sample_curve(curve, -half, half, spacing_m)


def lawnmower_corners(shape: LawnmowerShape, swab_radius_m: float, blend_radius_m: float) -> np.ndarray:
    """Corner points of a serpentine plan whose footprint covers the whole rectangle.

    The pass count is the least that spans the width, and the passes are centred. Their
    ends are inset from the short edges as far as coverage allows: the footprint (less
    ``plan_margin_m``) must reach the rectangle's corners and, where neighbouring passes are
    not joined by a turn, half of the edge between them from each side. A turn's fillet
    keeps the path back from the edge, so turns are inset less than the two free ends.
    """
    length, width = shape.size_m
    r = swab_radius_m - shape.plan_margin_m
    s = shape.pass_spacing_m
    n = max(1, math.ceil((width - 2 * r) / s) + 1) if s <= 2 * r else 0
    gap = width / 2 - (n - 1) * s / 2  # outermost pass to the long edge
    reach_turn = max(gap, s / 2) if n >= 3 else gap  # edge length a turn end must cover
    reach_free = max(gap, s / 2) if n >= 2 else gap  # the same for the start and the finish
    b = min(blend_radius_m, s / 2)
    turn_sq = (r + b) ** 2 - (reach_turn + b) ** 2
    free_sq = r**2 - reach_free**2
    if n == 0 or (n > 1 and turn_sq < b**2) or free_sq < 0:
        raise TaskDefinitionError(
            f"a {2 * r * 1e3:.0f} mm footprint (less margin) cannot cover the rectangle with passes "
            f"{s * 1e3:.0f} mm apart and {b * 1e3:.0f} mm turns"
        )
    inset_turn, inset_free = math.sqrt(max(turn_sq, b**2)) - b, math.sqrt(free_sq)
    if inset_turn + inset_free >= length:
        raise TaskDefinitionError("the rectangle is too short for its passes")
    cx, cy = shape.center_m
    corners = []
    for i in range(n):
        y = cy + (i - (n - 1) / 2) * s
        start = inset_free if i == 0 else inset_turn
        end = inset_free if i == n - 1 else inset_turn
        x_lo, x_hi = (cx - length / 2 + start, cx + length / 2 - end) if i % 2 == 0 else \
            (cx + length / 2 - start, cx - length / 2 + end)
        corners += [(x_lo, y), (x_hi, y)]
    return np.array(corners)


def path_points(shape: SinusoidShape | PolylineShape | LawnmowerShape, tasks: TasksConfig) -> np.ndarray:
    """Dense task-frame polyline of a path shape."""
    if isinstance(shape, SinusoidShape):
        return sinusoid_points(shape, tasks.sample_spacing_m)
    if isinstance(shape, LawnmowerShape):
        corners = lawnmower_corners(shape, tasks.swab_diameter_m / 2, tasks.blend_radius_m)
    else:
        corners = np.array(shape.points_m, dtype=float)
    return blend_corners(corners, tasks.blend_radius_m, tasks.sample_spacing_m)


def builtin_definitions(tasks: TasksConfig) -> list[TaskDef]:
    """The paper's tasks, from the config."""
    sin, rect = tasks.sinusoid, tasks.rectangle
    lawnmower = LawnmowerShape(type="lawnmower", size_m=rect.size_m, pass_spacing_m=rect.pass_spacing_m,
                               plan_margin_m=rect.plan_margin_m)
    return [
        TaskDef(name="sinusoid", kind="path", speed_m_s=sin.speed_m_s,
                path=SinusoidShape(type="sinusoid", amplitude_m=sin.amplitude_m,
                                   wavelength_m=sin.wavelength_m, periods=sin.periods)),
        TaskDef(name="rectangle", kind="fill", speed_m_s=rect.speed_m_s,
                area=RectangleArea(type="rectangle", size_m=rect.size_m),
                pass_spacing_m=rect.pass_spacing_m, plan_margin_m=rect.plan_margin_m),
        TaskDef(name="lawnmower", kind="path", speed_m_s=rect.speed_m_s, path=lawnmower),
    ]


def read_definitions(path: str | Path) -> list[TaskDef]:
    """Task definitions from a JSON file; a bad file raises ``TaskDefinitionError`` naming it."""
    try:
        return TaskFile.model_validate(json.loads(Path(path).read_text())).tasks
    except (OSError, json.JSONDecodeError, ValidationError) as exc:
        raise TaskDefinitionError(f"task file {path}: {exc}") from None


class TaskPlacement:
    """Task frame -> surface coordinates: rotate by yaw, then move to the origin."""

    def __init__(self, cfg: Config, frame: SurfaceFrame) -> None:
        t = cfg.tasks
        ws = cfg.workspace
        if t.origin_surface_m is None:
            centre_world = np.array([(ws.x_min_m + ws.x_max_m) / 2, (ws.y_min_m + ws.y_max_m) / 2])
            self.origin_m = frame.from_world_xy(centre_world)
        else:
            self.origin_m = np.array(t.origin_surface_m, dtype=float)
        c, s = math.cos(math.radians(t.yaw_deg)), math.sin(math.radians(t.yaw_deg))
        self.rot = np.array([[c, -s], [s, c]])

    def apply(self, points_task_m: np.ndarray) -> np.ndarray:
        return np.asarray(points_task_m, dtype=float) @ self.rot.T + self.origin_m


def _check_reachable(name: str, points_world: np.ndarray, ws: WorkspaceConfig) -> None:
    eps = 1e-9
    inside = ((points_world[:, 0] >= ws.x_min_m - eps) & (points_world[:, 0] <= ws.x_max_m + eps)
              & (points_world[:, 1] >= ws.y_min_m - eps) & (points_world[:, 1] <= ws.y_max_m + eps))
    if not inside.all():
        raise TaskDefinitionError(f"task {name!r} leaves the workspace: move or shrink it")


def build_task(d: TaskDef, cfg: Config, frame: SurfaceFrame, placement: TaskPlacement) -> Task:
    """Place one definition on the surface and check that the tool can reach all of it."""
    t = cfg.tasks
    area_task = None
    if d.kind == "fill":
        if d.area is None or d.path is not None:
            raise TaskDefinitionError(f"fill task {d.name!r} needs an area and no path")
        (length, width), (cx, cy) = d.area.size_m, d.area.center_m
        area_task = np.array([[cx - length / 2, cy - width / 2], [cx + length / 2, cy - width / 2],
                              [cx + length / 2, cy + width / 2], [cx - length / 2, cy + width / 2]])
        plan = LawnmowerShape(type="lawnmower", size_m=d.area.size_m, center_m=d.area.center_m,
                              pass_spacing_m=d.pass_spacing_m, plan_margin_m=d.plan_margin_m)
        dense = path_points(plan, t)
    else:
        if d.path is None or d.area is not None:
            raise TaskDefinitionError(f"path task {d.name!r} needs a path and no area")
        dense = path_points(d.path, t)
    path = ArcPath(placement.apply(dense))
    _check_reachable(d.name, frame.to_world_xy(path.points_m), cfg.workspace)
    area = placement.apply(area_task) if area_task is not None else None
    return Task(d.name, d.kind, path, area, d.speed_m_s, t.swab_diameter_m, frame)


def load_tasks(cfg: Config) -> dict[str, Task]:
    """Every task by name: the built-in ones, then those of ``tasks.file`` (names must not clash)."""
    definitions = builtin_definitions(cfg.tasks)
    if cfg.tasks.file:
        definitions += read_definitions(cfg.tasks.file)
    frame = SurfaceFrame(cfg)
    placement = TaskPlacement(cfg, frame)
    tasks: dict[str, Task] = {}
    for d in definitions:
        if d.name in tasks:
            raise TaskDefinitionError(f"two tasks are named {d.name!r}")
        tasks[d.name] = build_task(d, cfg, frame, placement)
    return tasks
