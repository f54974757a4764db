"""Off-screen rendering of the overhead camera in a process of its own.

The physics process publishes joint positions into shared memory; this process copies the
latest snapshot into its own MjData, renders, encodes once per codec in use (``video``: JPEG,
H.264) and sends the encoded frames back on a pipe. A process of its own keeps the GL work, the
encoders and their GIL away from the 1 kHz loop, the EGL context stays in the thread that
created it, and only compressed bytes cross the pipe (a raw 1280x720 frame is 2.7 MB).
"""

from __future__ import annotations

import os
import time
from multiprocessing.connection import Connection
from multiprocessing.sharedctypes import SynchronizedArray
from multiprocessing.synchronize import Event

from ..video.pipeline import EncoderSet, VideoControl

SNAPSHOT_HEADER = 2  # [snapshot id, sim time], then qpos


def render_main(cfg_json: str, snapshot: SynchronizedArray, conn: Connection, stop: Event, gl: str,
                video: VideoControl) -> None:
    """Process entry point: render at the configured rate (or at once when woken) until ``stop``."""
    os.environ["MUJOCO_GL"] = gl  # must precede the first import of mujoco in this process
    try:
        import mujoco
        import numpy as np

        from ..config import Config
        from .scene import build_scene

        cfg = Config.model_validate_json(cfg_json)
        os.nice(cfg.render.nice)
        scene = build_scene(cfg)
        data = mujoco.MjData(scene.model)
        renderer = mujoco.Renderer(scene.model, cfg.camera.height, cfg.camera.width)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = cfg.sim.light_shadows
        encoders = EncoderSet(cfg.camera.width, cfg.camera.height, cfg.render.fps, cfg.render.jpeg_quality, cfg.video)
    except Exception as exc:  # reported to the runtime, which may retry with another backend
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", gl))
    parent = os.getppid()
    period = 1.0 / cfg.render.fps
    min_gap = 1.0 / max(cfg.render.max_fps, cfg.render.fps)
    nq = scene.model.nq
    rgb = np.empty((cfg.camera.height, cfg.camera.width, 3), dtype=np.uint8)  # allocated once
    next_t = time.perf_counter()
    last_t = float("-inf")
    while not stop.is_set():
        if os.getppid() != parent:
            return  # the console was killed: an idle renderer would never find out from its pipe
        now = time.perf_counter()
        if now < next_t and video.wake_event.wait(next_t - now):
            # Woken by an input: render now, but never closer than min_gap to the last frame.
            time.sleep(max(0.0, last_t + min_gap - time.perf_counter()))
        video.wake_event.clear()
        last_t = time.perf_counter()
        next_t = last_t + period
        if not video.read()[0]:
            continue  # nobody watches and nothing records: no frame to make
        with snapshot.get_lock():
            buf = np.frombuffer(snapshot.get_obj(), dtype=np.float64, count=SNAPSHOT_HEADER + nq).copy()
        data.qpos[:] = buf[SNAPSHOT_HEADER:]
        mujoco.mj_kinematics(scene.model, data)
        mujoco.mj_camlight(scene.model, data)
        t0 = time.perf_counter()
        renderer.update_scene(data, camera=scene.camera)
        renderer.render(out=rgb)
        t1 = time.perf_counter()
        frames = encoders.encode(rgb, video)
        t2 = time.perf_counter()
        if frames:
            try:
                conn.send(("frame", int(buf[0]), (t1 - t0) * 1e3, (t2 - t1) * 1e3, frames))
            except (BrokenPipeError, EOFError, OSError):
                return
