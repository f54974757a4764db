"""3D inspector: the arm, the work surface, the task frame and the forces, live in viser.

For experimenters and for debugging the controller. A thread of its own reads the runtime's
state snapshot and a copy of its joint positions ``inspector.rate_hz`` times a second
(nothing runs in the 1 kHz loop) and moves the scene:

* the arm: each link's STL mesh placed by Pinocchio forward kinematics of the joint
  positions (the runtime's model, the inspector's own data), the swab below the hand;
* the work surface from the config (plate, incline, cylinder, sphere), offset by its
  displacement on its spring;
* the task frame at the tool tip, z along the pressing direction (the inward estimated
  normal), x the world x projected on the surface;
* from the tip, into the surface: the measured contact force (what the tool exerts,
  sensor frame rotated to world, friction included) and the target force along the
  pressing direction; out of it: the estimated and the analytic surface normal;
* a panel with mode and phase, safety, force, k_est and tilt.

Access: viser serves its page and WebSocket itself and has no hook for authentication or
middleware (``ViserServer`` takes a host and a port), so the inspector binds to loopback
only (``inspector.host``), whatever the console binds to; remote experimenters reach it
through an SSH tunnel. Nothing in it commands the robot.
"""

from __future__ import annotations

import logging
import signal
import threading
import time

import numpy as np
import pinocchio as pin
import trimesh
import viser
import viser.transforms as vtf

from .config import Config
from .protocol import InspectorLink, PublicConfig
from .robot.panda_description import panda_urdf_xml
from .runtime import Runtime
from .sim.surfaces import UP, SurfaceGeometry

log = logging.getLogger("touchteleop.inspector")
WORLD_X = np.array([1.0, 0.0, 0.0])
WORLD_Y = np.array([0.0, 1.0, 0.0])


def _wxyz(rot: np.ndarray) -> np.ndarray:
    return vtf.SO3.from_matrix(rot).wxyz


def _frame_with_z(z: np.ndarray) -> np.ndarray:
    """A rotation whose z is the unit vector ``z`` and whose x is world x projected off it."""
    x = WORLD_X - np.dot(WORLD_X, z) * z
    if np.linalg.norm(x) < 1e-6:
        x = WORLD_Y - np.dot(WORLD_Y, z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


class InspectedRuntime(Runtime):
    """A runtime whose public config names its inspector, so the page can link to it."""

    inspector_url: str | None = None

    def public_config(self) -> PublicConfig:
        config = super().public_config()
        if self.inspector_url:
            config.inspector = InspectorLink(url=self.inspector_url)
        return config


class Inspector:
    """viser server + update thread showing one runtime; ``start`` and ``stop`` with it."""

    def __init__(self, runtime: Runtime, cfg: Config) -> None:
        self.runtime = runtime
        self.cfg = cfg
        self.icfg = cfg.inspector
        self.updates = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        arm = runtime.arm
        self._arm = arm
        self._data = arm.model.createData()
        self._geoms = pin.buildGeomFromUrdfString(arm.model, panda_urdf_xml(), pin.GeometryType.VISUAL)
        self._geom_data = pin.GeometryData(self._geoms)
        scene = runtime.robot.scene
        self._arm_qpos_adr = scene.arm_qpos_adr
        self._surface_qpos_adr = scene.surface_qpos_adr
        self._surface = SurfaceGeometry.from_config(cfg.surface)
        self.server = viser.ViserServer(host=self.icfg.host, port=self.icfg.port,
                                        label="touchteleop inspector", verbose=False)
        self.nodes: dict[str, viser.SceneNodeHandle] = {}
        self._build_scene()
        self._build_gui()
        self.publish()

    @property
    def url(self) -> str:
        host = f"[{self.icfg.host}]" if ":" in self.icfg.host else self.icfg.host
        return f"http://{host}:{self.server.get_port()}/"

    # ----- scene ------------------------------------------------------------------------
    def _build_scene(self) -> None:
        ic, scene = self.icfg, self.server.scene
        scene.set_up_direction("+z")
        scene.add_grid("/floor", width=ic.grid_size_m, height=ic.grid_size_m, cell_size=ic.grid_cell_m,
                       section_size=ic.grid_size_m / 2, position=(0.0, 0.0, self.cfg.sim.table_height_m))
        self.nodes["arm"] = scene.add_frame("/arm", show_axes=False)
        for g in self._geoms.geometryObjects:
            mesh = trimesh.load(g.meshPath, force="mesh")
            link = self._arm.model.frames[g.parentFrame].name
            colour = ic.dark_link_rgb if link in ic.dark_links else ic.link_rgb
            self.nodes[f"arm/{link}"] = scene.add_mesh_simple(
                f"/arm/{link}", np.asarray(mesh.vertices) * g.meshScale, np.asarray(mesh.faces), color=colour)
        self._add_tool()
        self._add_surface()
        self.nodes["task_frame"] = scene.add_frame("/task_frame", axes_length=ic.frame_axes_length_m,
                                                   axes_radius=ic.frame_axes_radius_m)
        for name, colour in (("measured_force", ic.measured_rgb), ("target_force", ic.target_rgb),
                             ("normal_est", ic.normal_rgb), ("normal_true", ic.true_normal_rgb)):
            self.nodes[name] = scene.add_arrows(
                f"/{name}", np.zeros((1, 2, 3)), colour, shaft_radius=ic.arrow_shaft_radius_m,
                head_radius=ic.arrow_head_radius_m, head_length=ic.arrow_head_length_m)
        self.server.initial_camera.position = ic.view_from_m
        self.server.initial_camera.look_at = tuple(self._surface.crest_m)

    def _add_tool(self) -> None:
        """The swab in the F/T sensor frame: shaft from the sensor, ellipsoidal tip at its end."""
        t, ic, scene = self.cfg.tool, self.icfg, self.server.scene
        self.nodes["arm/tool"] = scene.add_frame("/arm/tool", show_axes=False)
        scene.add_cylinder("/arm/tool/shaft", radius=t.shaft_radius_m, height=t.shaft_length_m,
                           color=ic.tool_rgb, position=(0.0, 0.0, t.shaft_length_m / 2))
        scene.add_icosphere("/arm/tool/tip", radius=1.0, color=ic.tip_rgb, scale=tuple(t.tip_radii_m),
                            position=(0.0, 0.0, t.shaft_length_m))

    def _add_surface(self) -> None:
        """The work surface at rest under a frame that follows its spring displacement."""
        s, geo, scene = self.cfg.surface, self._surface, self.server.scene
        self.nodes["surface"] = scene.add_frame("/surface", show_axes=False)
        style = dict(color=tuple(int(255 * c) for c in s.rgba[:3]), opacity=self.icfg.surface_opacity)
        centre = geo.crest_m - s.radius_m * UP  # of a curved surface
        if s.type in ("flat", "incline"):
            scene.add_box("/surface/body", dimensions=(*s.size_xy_m, s.thickness_m), wxyz=_wxyz(geo.rot),
                          position=geo.crest_m - geo.rot[:, 2] * s.thickness_m / 2, **style)
        elif s.type == "cylinder":
            scene.add_cylinder("/surface/body", radius=s.radius_m, height=s.size_xy_m[0],
                               wxyz=_wxyz(_frame_with_z(geo.axis)), position=centre, **style)
        else:
            scene.add_icosphere("/surface/body", radius=s.radius_m, position=centre, **style)

    def _build_gui(self) -> None:
        gui = self.server.gui
        self._fields = {key: gui.add_text(label, "", disabled=True) for key, label in (
            ("mode", "Mode / phase"), ("safety", "Safety"), ("force", "Force meas / target"),
            ("k_est", "k_est"), ("tilt", "Tilt ctrl / true"), ("t", "Sim time"))}
        show_arm = gui.add_checkbox("Show arm", True)

        @show_arm.on_update
        def _(_: object) -> None:
            self.nodes["arm"].visible = show_arm.value

    # ----- updates ----------------------------------------------------------------------
    def publish(self) -> None:
        """Read the runtime's snapshot and joint positions once and move the scene to them."""
        snap, qpos = self.runtime.snapshot(), self.runtime.robot.qpos()
        model, data, arm, ic = self._arm.model, self._data, self._arm, self.icfg
        pin.framesForwardKinematics(model, data, qpos[self._arm_qpos_adr])
        pin.updateGeometryPlacements(model, data, self._geoms, self._geom_data)
        tip, sensor = data.oMf[arm.tip_frame], data.oMf[arm.sensor_frame]
        normal = snap.normal
        pressing = -normal
        force_world = sensor.rotation @ snap.wrench[:3]
        target = snap.target_force_n * pressing
        true_normal = self._surface.normal_at(tip.translation)
        tool_axis = tip.rotation[:, 2]
        true_tilt = np.degrees(np.arccos(np.clip(-tool_axis @ true_normal, -1.0, 1.0)))
        with self.server.atomic():
            for g, placement in zip(self._geoms.geometryObjects, self._geom_data.oMg):
                node = self.nodes[f"arm/{model.frames[g.parentFrame].name}"]
                node.position, node.wxyz = placement.translation, _wxyz(placement.rotation)
            tool = self.nodes["arm/tool"]
            tool.position, tool.wxyz = sensor.translation, _wxyz(sensor.rotation)
            self.nodes["surface"].position = self._surface.slide_axis * qpos[self._surface_qpos_adr]
            frame = self.nodes["task_frame"]
            frame.position, frame.wxyz = tip.translation, _wxyz(_frame_with_z(pressing))
            self._arrow("measured_force", tip.translation, force_world * ic.force_scale_m_per_n,
                        np.linalg.norm(force_world) >= ic.min_force_n)
            self._arrow("target_force", tip.translation, target * ic.force_scale_m_per_n,
                        snap.target_force_n >= ic.min_force_n)
            self._arrow("normal_est", tip.translation, normal * ic.normal_length_m, True)
            self._arrow("normal_true", tip.translation, true_normal * ic.normal_length_m, True)
            k = snap.k_est_n_per_m
            self._show("mode", f"{snap.mode} / {snap.phase}")
            self._show("safety", snap.safety)
            self._show("force", f"{snap.normal_force_n:.2f} N / {snap.target_force_n:.2f} N")
            self._show("k_est", "not estimated" if k is None else f"{k:.0f} N/m")
            self._show("tilt", f"{snap.tilt_deg:.2f} deg / {true_tilt:.2f} deg")
            self._show("t", f"{snap.t_s:.2f} s")
        self.updates += 1

    def _arrow(self, name: str, base: np.ndarray, vector: np.ndarray, visible: bool) -> None:
        node = self.nodes[name]
        node.visible = bool(visible)
        if visible:
            node.points = np.stack([base, base + vector])[None]

    def _show(self, key: str, text: str) -> None:
        field = self._fields[key]
        if field.value != text:
            field.value = text

    def _loop(self) -> None:
        period = 1.0 / self.icfg.rate_hz
        while not self._stop.wait(period):
            try:
                self.publish()
            except Exception:  # a drawing bug must not take the console down with it
                log.exception("inspector update failed")
                return

    # ----- lifecycle --------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """The update thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="inspector", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3)
        self.server.stop()


def start_for_console(cfg: Config) -> tuple[InspectedRuntime, Inspector]:
    """The console's runtime and its inspector, running and named in the public config."""
    runtime = InspectedRuntime(cfg)
    inspector = Inspector(runtime, cfg)
    runtime.inspector_url = inspector.url
    inspector.start()
    _announce(cfg, inspector)
    return runtime, inspector


def _announce(cfg: Config, inspector: Inspector) -> None:
    """Print the inspector's URL (never with a token: it has none)."""
    port = inspector.server.get_port()
    print(f"touchteleop inspector: {inspector.url} (loopback only; from another machine: "
          f"ssh -L {port}:{cfg.inspector.host}:{port} <this host>)", flush=True)


def run_standalone(cfg: Config, attend: bool) -> int:
    """The arm's loop in its own process, as the console runs it, with its inspector and no
    renderer or web console, until Ctrl-C. With ``attend`` the caller counts as a present
    operator that asked to press (beating as a page does), so the robot approaches and presses;
    otherwise it stays released, hovering."""
    runtime = Runtime(cfg)
    inspector = Inspector(runtime, cfg)
    runtime.start(render=False)
    inspector.start()
    _announce(cfg, inspector)
    signal.signal(signal.SIGTERM, _interrupt)  # a service manager's stop is a clean stop too
    if attend:  # asking for --attend is the ask to press
        runtime.supervisor.operator_seen(time.monotonic())
        runtime.supervisor.allow_contact("inspect --attend")
    try:
        while True:
            if attend:
                runtime.attend()
            time.sleep(cfg.safety.heartbeat_period_s)
    except KeyboardInterrupt:
        return 0
    finally:
        inspector.stop()
        runtime.stop()


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt
