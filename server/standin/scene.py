"""Our workcell added to franky-sim's MuJoCo FR3: the swab with its wrist F/T site, and the spring plate.

franky-sim builds its scene as an ElementTree before it starts; bodies added to its
``worldbody`` (and below its hand) become part of the simulated robot. Added here:

* below the hand (the flange, turned -45 deg about z as on a Panda): the F/T sensor's own mass
  (``robot.sensor_mass_kg``, above the measuring site, as on a real sensor), then the swab of
  ``tool.*`` with the force and torque sensors at its mounting site: what the flange exerts on
  the tool, the same reading the simulated Panda's site gives;
* the work surface: a plate on a slide joint with a spring of the given stiffness at
  ``surface.height_m``, weight compensated, stiff contact (as ``sim.surfaces``).

The swab tip and the plate collide only with each other (their own contype bit), so the
hand's fingers and the floor never touch them. The contact is frictionless (MuJoCo's soft
cone kicks a sliding tip; the embedded simulator adds friction by hand, the stand-in not).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from ..config import Config
from ..sim.scene import tool_centre_offset_m, tool_inertia_diag
from ..sim.surfaces import contact_solimp, contact_solref

HAND_BODY = "robot0_hand"
FT_SITE = "ft_site"
FORCE_SENSOR = "ft_force"
TORQUE_SENSOR = "ft_torque"
TIP_GEOM = "swab_tip"
SURFACE_GEOM = "work_surface"
SURFACE_JOINT = "surface_slide"
CONTACT_BIT = "2"  # the tip and the plate only


def _v(*xs: float) -> str:
    return " ".join(f"{x:.9g}" for x in xs)


def add_workcell(scene: ET.Element, worldbody: ET.Element, cfg: Config) -> None:
    """Add the sensor, the swab and the plate to a franky-sim scene before it starts."""
    hand = next((b for b in worldbody.iter("body") if b.get("name") == HAND_BODY), None)
    if hand is None:
        raise ValueError(f"franky-sim's scene has no body {HAND_BODY!r}")
    t = cfg.tool
    sensor = ET.SubElement(hand, "body", name="ft_sensor", pos=_v(0, 0, 0.5 * t.sensor_offset_m))
    ET.SubElement(sensor, "inertial", pos="0 0 0", mass=_v(max(cfg.robot.sensor_mass_kg, 1e-6)),
                  diaginertia=_v(1e-5, 1e-5, 1e-5))
    swab = ET.SubElement(hand, "body", name="swab", pos=_v(0, 0, t.sensor_offset_m))
    ET.SubElement(swab, "inertial", pos=_v(0, 0, 0.5 * t.shaft_length_m), mass=_v(t.mass_kg),
                  diaginertia=_v(*tool_inertia_diag(cfg)))
    ET.SubElement(swab, "site", name=FT_SITE, pos="0 0 0", size="0.006")
    ET.SubElement(swab, "geom", name="swab_shaft", type="cylinder", fromto=_v(0, 0, 0, 0, 0, t.shaft_length_m),
                  size=_v(t.shaft_radius_m), contype="0", conaffinity="0", density="0", rgba="0.35 0.36 0.4 1")
    ET.SubElement(swab, "geom", name=TIP_GEOM, type="sphere",
                  pos=_v(0, 0, tool_centre_offset_m(cfg)), size=_v(t.contact_radius_m),
                  contype=CONTACT_BIT, conaffinity=CONTACT_BIT, condim="1", density="0", rgba="0.95 0.95 0.88 1")
    sensors = scene.find("sensor")
    if sensors is None:
        sensors = ET.SubElement(scene, "sensor")
    ET.SubElement(sensors, "force", name=FORCE_SENSOR, site=FT_SITE)
    ET.SubElement(sensors, "torque", name=TORQUE_SENSOR, site=FT_SITE)
    _add_plate(worldbody, cfg)


def _add_plate(worldbody: ET.Element, cfg: Config) -> None:
    s = cfg.surface
    if s.type != "flat":
        raise ValueError(f"the stand-in's surface is the flat spring plate, not {s.type!r}")
    k = s.stiffness_n_per_m
    body = ET.SubElement(worldbody, "body", name="surface", pos=_v(s.center_xy_m[0], s.center_xy_m[1], s.height_m),
                         gravcomp="1")
    ET.SubElement(body, "inertial", pos="0 0 0", mass=_v(s.mass_kg), diaginertia=_v(*[s.mass_kg * 0.01] * 3))
    ET.SubElement(body, "joint", name=SURFACE_JOINT, type="slide", axis="0 0 1", stiffness=_v(k),
                  damping=_v(2.0 * s.damping_ratio * math.sqrt(k * s.mass_kg)))
    ET.SubElement(body, "geom", name=SURFACE_GEOM, type="box", pos=_v(0, 0, -s.thickness_m / 2),
                  size=_v(s.size_xy_m[0] / 2, s.size_xy_m[1] / 2, s.thickness_m / 2), contype=CONTACT_BIT,
                  conaffinity=CONTACT_BIT, condim="1", priority="1", solref=_v(*contact_solref(s)),
                  solimp=_v(*contact_solimp(s)), density="0",
                  rgba=_v(*s.rgba))
