"""A remote operator: delay, jitter and loss on the input link must not upset the local force loop."""

from __future__ import annotations

import asyncio

import numpy as np
from conftest import launch_server

from touchteleop.client import connect
from touchteleop.config import Config
from touchteleop.tasks.geometry import ArcPath
from touchteleop.tasks.operators import TouchPilot, drive_touch


async def stroke_in_contact(srv, cfg: Config) -> tuple[bool, np.ndarray]:
    """Reach contact, drag a short stroke with the scripted finger; the true force meanwhile."""
    async with connect(srv.ws_base, srv.token) as client:
        await client.take_control()
        await client.press()
        while client.frame_header is None or client.frame_header["state"].get("phase") != "regulate":
            await client.next_frame(30)
        await asyncio.sleep(1.0)  # settle on the target force
        forces: list[float] = []

        async def record() -> None:
            while True:
                header = await client.next_frame(10)
                forces.append(header["state"]["sim_contact_force"])

        recorder = asyncio.create_task(record())
        start = np.array(client.frame_header["state"]["ee"][:2])
        path = ArcPath(start + np.array([[0.0, 0.0], [0.0, 0.06]]))
        pilot = TouchPilot(path, start, cfg.operators.touch, np.random.default_rng(1))
        run = await drive_touch(client, pilot, cfg.operators.touch, timeout_s=60.0)
        recorder.cancel()
        return run.finished, np.array(forces)


def test_impaired_input_link_keeps_contact_stable():
    # Both strokes on a fresh console, like for like: the shared one starts wherever earlier tests
    # left it, and its clean stroke once read 0.04 N against 0.08-0.13 N on a fresh console.
    cfg = Config()
    target = cfg.controller.force.target_n
    with launch_server() as srv:
        finished, clean = asyncio.run(stroke_in_contact(srv, cfg))
    assert finished
    impaired_args = ("link.input_delay_ms=100", "link.input_jitter_ms=20", "link.input_loss=0.05")
    with launch_server(*impaired_args) as srv:
        finished_impaired, impaired = asyncio.run(stroke_in_contact(srv, cfg))
    assert finished_impaired, "the stroke did not complete over the impaired link"
    rms_clean = float(np.sqrt(np.mean((clean - target) ** 2)))
    rms_impaired = float(np.sqrt(np.mean((impaired - target) ** 2)))
    assert impaired.min() > 0.0, "contact was lost over the impaired link"
    assert rms_impaired <= 2.0 * rms_clean, f"RMS {rms_impaired:.3f} N impaired vs {rms_clean:.3f} N clean"
