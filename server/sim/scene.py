"""The simulated workcell, built with ``mujoco.MjSpec``: Panda + swab + table + plate + camera.

The Panda comes from example-robot-data's URDF (STL meshes, fingers removed, ``fusestatic``
off so the hand frames survive). The swab is welded below the hand with a 6-axis
force/torque site between them; the overhead camera looks straight down so that the image
plane is parallel to the work surface. The work surface (``surfaces``) rides on a spring of
known stiffness. With ``sim.plant_mismatch`` the arm joints get damping and armature that the
controller's Pinocchio model does not have, as on a real arm (their friction loss is applied
by ``SimRobot``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..camera.model import camera_pos, camera_xmat
from ..config import Config
from ..robot.panda_description import ARM_JOINTS, HAND_BODY, panda_urdf_xml
from .surfaces import SURFACE_GEOM, SURFACE_JOINT, SurfaceGeometry, add_surface

TOOL_BODY = "swab"
TOOL_TIP_SITE = "tool_tip"
FT_SITE = "ft_site"
FORCE_SENSOR = "ft_force"
TORQUE_SENSOR = "ft_torque"
CAMERA = "overhead"
TIP_GEOM = "swab_tip"

_COMPILER = '<mujoco><compiler fusestatic="false" discardvisual="false" balanceinertia="false"/></mujoco>'
_WHITE = (0.93, 0.93, 0.92, 1.0)
_DARK = (0.22, 0.22, 0.24, 1.0)
_DARK_LINKS = ("panda_link0", "panda_link7", "panda_link8")


@dataclass(frozen=True)
class Scene:
    """A compiled model plus the ids the robot and renderer need."""

    model: mujoco.MjModel
    arm_qpos_adr: np.ndarray
    arm_dof_adr: np.ndarray
    tool_tip_site: int
    ft_site: int
    force_adr: int
    torque_adr: int
    camera: int
    tip_geom: int
    surface_geom: int
    surface_qpos_adr: int
    surface: SurfaceGeometry


def build_spec(cfg: Config) -> mujoco.MjSpec:
    """The full scene as an editable spec (so tests and tools can add to it)."""
    urdf = panda_urdf_xml().replace('<robot name="panda">', f'<robot name="panda">{_COMPILER}', 1)
    spec = mujoco.MjSpec.from_string(urdf)
    spec.modelname = "touchteleop"
    spec.option.timestep = cfg.sim.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # Coulomb's cone, not its pyramid
    spec.visual.global_.offwidth = max(cfg.camera.width, 640)
    spec.visual.global_.offheight = max(cfg.camera.height, 480)
    spec.visual.quality.shadowsize = 1024 if cfg.sim.light_shadows else 0
    spec.visual.quality.offsamples = cfg.render.msaa_samples

    for geom in list(spec.geoms):  # the arm is visual only; the swab tip is what touches
        if geom.contype:  # the URDF's collision copy of the same STL
            spec.delete(geom)
            continue
        geom.group = 0
        geom.rgba = _DARK if geom.parent.name in _DARK_LINKS else _WHITE
    _add_tool(spec, cfg)
    _add_workcell(spec, cfg)
    if cfg.sim.plant_mismatch:
        for i, name in enumerate(ARM_JOINTS):
            joint = spec.joint(name)
            joint.damping = [cfg.sim.joint_damping_nms_rad[i], 0.0, 0.0]
            joint.armature = cfg.sim.joint_armature_kgm2[i]
    for i, name in enumerate(ARM_JOINTS):
        act = spec.add_actuator()
        act.name = f"motor{i + 1}"
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gainprm[0] = 1.0
        act.ctrllimited = 1
        tau = cfg.controller.tau_max_nm[i]
        act.ctrlrange = [-tau, tau]
    return spec


def _add_tool(spec: mujoco.MjSpec, cfg: Config) -> None:
    t = cfg.tool
    hand = spec.body(HAND_BODY)
    hand.add_site(name="hand_site", pos=[0, 0, 0], size=[0.004, 0, 0])
    tool = hand.add_body(name=TOOL_BODY, pos=[0, 0, t.sensor_offset_m])
    tool.explicitinertial = True
    tool.mass = t.mass_kg
    tool.ipos = [0, 0, 0.5 * t.shaft_length_m]
    inertia = tool_inertia_diag(cfg)
    tool.inertia = inertia.tolist()
    tool.add_site(name=FT_SITE, pos=[0, 0, 0], size=[0.006, 0, 0], rgba=[0.1, 0.5, 0.9, 1])
    tool.add_geom(
        name="swab_shaft",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        fromto=[0, 0, 0, 0, 0, t.shaft_length_m],
        size=[t.shaft_radius_m, 0, 0],
        rgba=[0.35, 0.36, 0.4, 1],
        contype=0,
        conaffinity=0,
        density=0,
    )
    tool.add_geom(
        name="swab_tip_visual",
        type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
        pos=[0, 0, t.shaft_length_m],
        size=list(t.tip_radii_m),
        rgba=[0.95, 0.95, 0.88, 1],
        contype=0,
        conaffinity=0,
        density=0,
    )
    # The touching geom is a sphere: MuJoCo's ellipsoid-box collision flipped its contact normal
    # from step to step (measured), a sphere's collisions with boxes and spheres are analytic.
    tool.add_geom(
        name=TIP_GEOM,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=[0, 0, tool_centre_offset_m(cfg)],
        size=[t.contact_radius_m, 0, 0],
        rgba=[0.95, 0.95, 0.88, 0],
        group=3,
        contype=1,
        conaffinity=1,
        condim=1,  # frictionless in MuJoCo: its soft cone kicks a sliding tip off (see friction.py)
        density=0,
    )
    tool.add_site(name=TOOL_TIP_SITE, pos=[0, 0, tool_tip_offset_m(cfg)], size=[0.003, 0, 0])
    spec.add_sensor(
        name=FORCE_SENSOR, type=mujoco.mjtSensor.mjSENS_FORCE,
        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=FT_SITE,
    )
    spec.add_sensor(
        name=TORQUE_SENSOR, type=mujoco.mjtSensor.mjSENS_TORQUE,
        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=FT_SITE,
    )


def tool_tip_offset_m(cfg: Config) -> float:
    """Distance from the F/T site (tool body origin) to the tip point along the tool axis."""
    return cfg.tool.shaft_length_m + cfg.tool.tip_radii_m[2]


def tool_centre_offset_m(cfg: Config) -> float:
    """Distance from the F/T site to the centre of the tip's contact sphere along the tool axis."""
    return tool_tip_offset_m(cfg) - cfg.tool.contact_radius_m


def tool_inertia_diag(cfg: Config) -> np.ndarray:
    """Rotational inertia of the swab about its centre of mass (slender rod model)."""
    t = cfg.tool
    axial = 0.5 * t.mass_kg * t.shaft_radius_m**2
    lateral = t.mass_kg * (3 * t.shaft_radius_m**2 + t.shaft_length_m**2) / 12.0
    return np.array([lateral, lateral, axial])


def _add_workcell(spec: mujoco.MjSpec, cfg: Config) -> None:
    world = spec.worldbody
    s = cfg.surface
    world.add_light(
        name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0.4, 0.0, 2.5], dir=[0, 0, -1],
        diffuse=[0.5, 0.5, 0.5], specular=[0.1, 0.1, 0.1], castshadow=cfg.sim.light_shadows,
    )
    world.add_light(
        name="fill", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[-1, 1, 2], dir=[0.4, -0.3, -1],
        diffuse=[0.15, 0.15, 0.15], castshadow=False,
    )
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.15, 0.15, 0.15]
    top = cfg.sim.table_height_m
    world.add_geom(
        name="table", type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.3, 0.0, top - 0.02], size=[0.8, 0.9, 0.02],
        rgba=[0.55, 0.42, 0.3, 1], contype=0, conaffinity=0,
    )
    tex = spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=list(s.rgba[:3]), rgb2=[c * 0.9 for c in s.rgba[:3]], width=64, height=64,
    )
    mat = spec.add_material(name="surface_grid", texrepeat=[s.size_xy_m[0] / 0.1, s.size_xy_m[1] / 0.1])
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    add_surface(spec, s, mat.name)
    xmat = camera_xmat(cfg)
    world.add_camera(
        name=CAMERA, pos=camera_pos(cfg).tolist(),
        xyaxes=np.concatenate([xmat[:, 0], xmat[:, 1]]).tolist(), fovy=cfg.camera.fovy_deg,
    )


def build_scene(cfg: Config) -> Scene:
    """Compile the scene and look up the handles used on the hot path."""
    model = build_spec(cfg).compile()
    slide = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, SURFACE_JOINT)
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ARM_JOINTS]
    sensor = lambda n: int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, n)])  # noqa: E731
    return Scene(
        model=model,
        arm_qpos_adr=np.array([model.jnt_qposadr[j] for j in jids]),
        arm_dof_adr=np.array([model.jnt_dofadr[j] for j in jids]),
        tool_tip_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TOOL_TIP_SITE),
        ft_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, FT_SITE),
        force_adr=sensor(FORCE_SENSOR),
        torque_adr=sensor(TORQUE_SENSOR),
        camera=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA),
        tip_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TIP_GEOM),
        surface_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, SURFACE_GEOM),
        surface_qpos_adr=int(model.jnt_qposadr[slide]),
        surface=SurfaceGeometry.from_config(cfg.surface),
    )
