"""Off-screen rendering of the overhead camera in a process of its own.

The physics process publishes joint positions into shared memory; this process copies the
latest snapshot into its own MjData, renders, JPEG-encodes once and sends the bytes back on a
pipe. A process of its own keeps the GL work and its GIL away from the 1 kHz loop, and the
EGL context stays in the thread that created it.
"""

from __future__ import annotations

import os
import time
from multiprocessing.connection import Connection
from multiprocessing.sharedctypes import SynchronizedArray
from multiprocessing.synchronize import Event

SNAPSHOT_HEADER = 2  # [snapshot id, sim time], then qpos


def render_main(cfg_json: str, snapshot: SynchronizedArray, conn: Connection, stop: Event, gl: str) -> None:
    """Process entry point: render at the configured rate until ``stop`` is set."""
    os.environ["MUJOCO_GL"] = gl  # must precede the first import of mujoco in this process
    try:
        import cv2
        import mujoco
        import numpy as np

        from ..config import Config
        from .scene import build_scene

        cfg = Config.model_validate_json(cfg_json)
        scene = build_scene(cfg)
        data = mujoco.MjData(scene.model)
        renderer = mujoco.Renderer(scene.model, cfg.camera.height, cfg.camera.width)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = cfg.sim.light_shadows
    except Exception as exc:  # reported to the runtime, which may retry with another backend
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", gl))
    params = [cv2.IMWRITE_JPEG_QUALITY, cfg.render.jpeg_quality]
    period = 1.0 / cfg.render.fps
    nq = scene.model.nq
    # Frame buffers allocated once. The encoder gets a contiguous BGR copy made by cvtColor:
    # handing it the reversed view ``rgb[:, :, ::-1]`` made OpenCV convert it pixel by pixel
    # (about 5 ms instead of 2 ms per 1280x720 frame on these machines).
    rgb = np.empty((cfg.camera.height, cfg.camera.width, 3), dtype=np.uint8)
    bgr = np.empty_like(rgb)
    next_t = time.perf_counter()
    while not stop.is_set():
        now = time.perf_counter()
        if now < next_t:
            time.sleep(next_t - now)
        next_t = max(next_t + period, time.perf_counter() - period)
        with snapshot.get_lock():
            buf = np.frombuffer(snapshot.get_obj(), dtype=np.float64, count=SNAPSHOT_HEADER + nq).copy()
        data.qpos[:] = buf[SNAPSHOT_HEADER:]
        mujoco.mj_kinematics(scene.model, data)
        mujoco.mj_camlight(scene.model, data)
        t0 = time.perf_counter()
        renderer.update_scene(data, camera=scene.camera)
        renderer.render(out=rgb)
        t1 = time.perf_counter()
        cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR, dst=bgr)
        ok, jpeg = cv2.imencode(".jpg", bgr, params)
        t2 = time.perf_counter()
        if ok:
            try:
                conn.send(("frame", int(buf[0]), (t1 - t0) * 1e3, (t2 - t1) * 1e3, jpeg.tobytes()))
            except (BrokenPipeError, EOFError, OSError):
                return
