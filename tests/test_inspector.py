"""The 3D inspector: its scene follows a headless runtime in contact, on loopback, and stops cleanly."""

from __future__ import annotations

import socket
import time
import urllib.request

import numpy as np
import pytest
import viser.transforms as vtf
from conftest import free_port

from touchteleop.config import load_config
from touchteleop.inspector import InspectedRuntime, Inspector
from touchteleop.sim.surfaces import SurfaceGeometry
from touchteleop.tasks.headless import wait_for_contact

UPDATES = 3
POLL_S = 0.02
ARM_LINKS = [f"arm/panda_link{i}" for i in range(8)] + ["arm/panda_hand"]


@pytest.mark.timeout(120)
def test_inspector_scene_follows_the_runtime_and_stops() -> None:
    cfg = load_config(overrides=[f"inspector.port={free_port()}"])
    runtime = InspectedRuntime(cfg, headless=True)
    wait_for_contact(runtime, cfg.tasks.contact_wait_s)
    inspector = Inspector(runtime, cfg)
    runtime.inspector_url = inspector.url
    inspector.start()
    try:
        while inspector.updates < UPDATES:  # the runtime stands still: every update draws this state
            time.sleep(POLL_S)
        state = runtime.state()
        assert inspector.server.get_host() == "127.0.0.1"
        assert runtime.public_config().inspector.url == inspector.url
        with urllib.request.urlopen(inspector.url, timeout=10) as page:
            assert page.status == 200

        nodes = inspector.nodes
        for name in ARM_LINKS + ["arm/tool", "surface", "task_frame", "measured_force", "target_force",
                                 "normal_est", "normal_true"]:
            assert name in nodes, name
        tip = np.asarray(state["ee"])
        tool = nodes["arm/tool"]
        tool_rot = vtf.SO3(np.asarray(tool.wxyz)).as_matrix()
        tip_offset = cfg.tool.shaft_length_m + cfg.tool.tip_radii_m[2]
        np.testing.assert_allclose(tool.position + tool_rot[:, 2] * tip_offset, tip, atol=1e-3)
        np.testing.assert_allclose(nodes["task_frame"].position, tip, atol=1e-3)

        scale = cfg.inspector.force_scale_m_per_n
        pressing = -np.asarray(state["normal"])
        measured = nodes["measured_force"].points[0]
        np.testing.assert_allclose(measured[0], tip, atol=1e-3)  # the arrow starts at the tool tip
        push = (measured[1] - measured[0]) / scale
        assert push @ pressing == pytest.approx(state["normal_force"], abs=0.05)  # into the surface
        target = nodes["target_force"].points[0]
        np.testing.assert_allclose(target[0], tip, atol=1e-3)
        np.testing.assert_allclose(target[1] - target[0], state["target_force"] * scale * pressing, atol=1e-4)
        assert nodes["measured_force"].visible and nodes["target_force"].visible

        # The surface is drawn where the tool pressed it down on its spring.
        depth = runtime.robot.true_surface_displacement_m()
        assert depth > 0
        slide_axis = SurfaceGeometry.from_config(cfg.surface).slide_axis
        np.testing.assert_allclose(nodes["surface"].position, -depth * slide_axis, atol=2e-4)
    finally:
        inspector.stop()
    assert not inspector.running
    with pytest.raises(OSError):  # the port is closed
        socket.create_connection(("127.0.0.1", inspector.server.get_port()), timeout=2).close()

