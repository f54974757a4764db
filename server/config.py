"""One typed source of truth for every parameter of the console.

Every number used in a code path lives here with its unit in the name and a documented
default (the paper's values where the paper gives one, see DESIGN.md). A config is loaded
from a JSON or TOML file and/or overridden with dotted ``section.key=value`` pairs, so the
CLI, the tests and the benchmarks all speak the same language.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class SurfaceConfig(_Section):
    """The work surface: a plate lying on the table in front of the robot."""

    type: Literal["flat"] = "flat"
    height_m: float = Field(0.02, description="world z of the plate's top face")
    center_xy_m: tuple[float, float] = (0.44, 0.0)
    size_xy_m: tuple[float, float] = Field((0.42, 0.86), description="plate extent along x, y")
    thickness_m: float = 0.02
    friction: float = Field(0.3, ge=0.0, description="Coulomb friction coefficient")
    rgba: tuple[float, float, float, float] = (0.62, 0.66, 0.70, 1.0)


class ToolConfig(_Section):
    """The swab: a shaft welded to the hand and a rounded (ellipsoidal) tip."""

    shaft_length_m: float = Field(0.10, description="hand face to the tip's centre")
    shaft_radius_m: float = 0.008
    tip_radii_m: tuple[float, float, float] = (0.014, 0.014, 0.010)
    mass_kg: float = 0.12
    sensor_offset_m: float = Field(0.005, description="F/T site below the hand origin")


class SimConfig(_Section):
    """The simulated plant (MuJoCo)."""

    timestep_s: float = Field(0.001, gt=0.0)
    table_height_m: float = Field(0.0, description="world z of the table top (robot base)")
    q_home_rad: tuple[float, ...] = (0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785)
    light_shadows: bool = Field(False, description="shadows triple the software-GL render cost")


class CameraConfig(_Section):
    """The overhead camera: straight down, image plane parallel to the surface."""

    width: int = Field(1280, ge=64, le=3840)
    height: int = Field(720, ge=48, le=2160)
    fovy_deg: float = Field(14.0, gt=1.0, lt=120.0)
    center_xy_m: tuple[float, float] = (0.44, 0.0)
    height_above_surface_m: float = Field(2.5, gt=0.2)


class RenderConfig(_Section):
    fps: float = Field(30.0, gt=0.0, le=120.0)
    jpeg_quality: int = Field(80, ge=10, le=100)


class WorkspaceConfig(_Section):
    """Clamp bounds of the tool reference in world metres (paper: 280 x 720 mm)."""

    x_min_m: float = 0.30
    x_max_m: float = 0.58
    y_min_m: float = -0.36
    y_max_m: float = 0.36

    @model_validator(mode="after")
    def _ordered(self) -> WorkspaceConfig:
        if not (self.x_min_m < self.x_max_m and self.y_min_m < self.y_max_m):
            raise ValueError("workspace bounds must satisfy min < max")
        return self


class ScreenMappingConfig(_Section):
    """The paper's PPM mapping (published operator code: 13 in 3840x2160 screen)."""

    width_px: int = 3840
    height_px: int = 2160
    diagonal_mm: float = 13.0 * 25.4
    k: float = 950.0 / 205.0
    c1_mm: float = -110.92
    c2_mm: float = -217.194
    origin_xy_m: tuple[float, float] = Field(
        (0.5789, 0.3396), description="world point of the formula's (0, 0): puts the screen centre on the workspace centre"
    )

    @property
    def ppm(self) -> float:
        """Pixels per millimetre of the modelled screen."""
        return math.hypot(self.width_px, self.height_px) / self.diagonal_mm


class MappingConfig(_Section):
    mode: Literal["collocated", "screen"] = "collocated"
    d_max_m: float = Field(0.10, gt=0.0, description="jump guard: farther inputs are ignored")
    v_max_m_s: float = Field(0.25, gt=0.0, description="reference speed limit")
    a_max_m_s2: float = Field(2.0, gt=0.0, description="reference acceleration limit")
    screen: ScreenMappingConfig = ScreenMappingConfig()


class ControllerConfig(_Section):
    """Gains and limits of the torque controller (first form: hover impedance)."""

    hover_height_m: float = Field(0.01, description="tool tip above the surface in free mode")
    k_pos_n_m: float = 2000.0
    k_rot_nm_rad: float = 60.0
    damping_ratio: float = 1.0
    apparent_mass_kg: float = Field(3.0, description="used only to set damping from stiffness")
    apparent_inertia_kgm2: float = 0.05
    k_null_nm_rad: float = 8.0
    d_null_nms_rad: float = 1.5
    tau_max_nm: tuple[float, ...] = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
    tau_rate_max_nm_s: float = Field(1000.0, description="Franka practice: 1 N m per ms")
    ref_filter_tau_s: float = Field(0.02, ge=0.0, description="first-order target filter")


class ServerConfig(_Section):
    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    max_message_bytes: int = Field(1024, gt=0)
    static_dir: str = Field("", description="defaults to web/static beside the package")


class Config(_Section):
    sim: SimConfig = SimConfig()
    surface: SurfaceConfig = SurfaceConfig()
    tool: ToolConfig = ToolConfig()
    camera: CameraConfig = CameraConfig()
    render: RenderConfig = RenderConfig()
    workspace: WorkspaceConfig = WorkspaceConfig()
    mapping: MappingConfig = MappingConfig()
    controller: ControllerConfig = ControllerConfig()
    server: ServerConfig = ServerConfig()


def load_config(path: str | Path | None = None, overrides: list[str] | None = None) -> Config:
    """Build a Config from an optional JSON/TOML file and ``a.b=value`` overrides.

    Override values are parsed as JSON where they parse (numbers, lists, booleans) and taken
    as strings otherwise. Unknown keys and bad values raise ``ValueError`` naming them.
    """
    data: dict = {}
    if path is not None:
        p = Path(path)
        text = p.read_text()
        data = tomllib.loads(text) if p.suffix == ".toml" else json.loads(text)
    for item in overrides or []:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"override {item!r} is not of the form section.key=value")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        node = data
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"override {key!r}: {part!r} is not a section")
        node[leaf] = value
    return Config.model_validate(data)
