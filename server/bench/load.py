"""``touchteleop bench load``: one operator and N spectators on one console, side by side.

For each N in (1, 5, 20) a console is started in a subprocess (the default 1280x720 camera)
and measured from outside, every client on the same codec (``--codec``, default H.264, each
acknowledging its frames as the page does): the operator (the project's own client: token, lease, heartbeat)
drags a small circle around the tool while N spectators receive frames. Reported per N:
operator fps and p95 command-to-display latency (input sent -> first frame with header
``seq`` >= it), spectators' mean and slowest fps, physics real-time factor, and the server's
CPU (percent of one core, server, render and loop processes) and resident memory.
Target: with 20 spectators the operator still gets >= 25 fps at a real-time factor >= 0.98.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import platform
import time

import numpy as np

from ..camera.model import CameraModel, camera_model
from ..client import connect
from ..config import load_config
from ..launch import launch
from .proc import cpu_s, process_tree, rss_mb
from .stream import SERVER_START_S, Receiver, _sim_clock

SPECTATORS = (1, 5, 20)
WARMUP_S = 1.5
STROKE_RADIUS_M = 0.01
INPUT_HZ = 30.0
TARGET_OPERATOR_FPS = 25.0
TARGET_RTF = 0.98
async def _operator(c, camera: CameraModel, seconds: float, codec: str) -> tuple[float, list[float]]:
    """Drag a circle on the tool for ``seconds``; returns (fps received, latency samples ms)."""
    latencies: list[float] = []
    async with connect(c.ws_base, c.token) as op:
        await op.choose_video(codec)
        await op.take_control()
        await op.next_frame(10)
        ee = np.array(op.frame_header["state"]["ee"], dtype=float)
        centre = ee[:2] - np.array([STROKE_RADIUS_M, 0.0])
        sent: dict[int, float] = {}
        frames0, t0 = op.frames, time.perf_counter()
        n = 0
        while time.perf_counter() - t0 < seconds:
            angle = n * 0.1
            p = np.array([*(centre + STROKE_RADIUS_M * np.array([math.cos(angle), math.sin(angle)])), ee[2]])
            t_send = time.perf_counter()
            sent[await op.pointer("down" if n == 0 else "move", *camera.project(p))] = t_send
            n += 1
            await asyncio.sleep(1.0 / INPUT_HZ)
        fps = (op.frames - frames0) / (time.perf_counter() - t0)
        for seq, t_send in sent.items():  # first frame arriving after the send that reflects it
            arrival = next((t for t, s in op.frame_log if s >= seq and t >= t_send), None)
            if arrival is not None:
                latencies.append((arrival - t_send) * 1e3)
        await op.pointer("up", *camera.project(p))
    return fps, latencies


async def _case(c, camera: CameraModel, n_spectators: int, seconds: float, codec: str) -> dict:
    stop = asyncio.Event()
    spectators = [Receiver(codec=codec) for _ in range(n_spectators)]
    tasks = [asyncio.ensure_future(r.run(c.ws_url, stop)) for r in spectators]
    pids = process_tree(c.proc.pid)
    try:
        await asyncio.sleep(WARMUP_S)
        w0, s0, _ = await _sim_clock(c)
        cpu0 = cpu_s(pids)
        op_fps, latencies = await _operator(c, camera, seconds, codec)
        w1, s1, _ = await _sim_clock(c)
        cpu1 = cpu_s(pids)
        rss = rss_mb(pids)
    finally:
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
    spec_fps = [r.window(w0, w1)[0] / (w1 - w0) for r in spectators]
    return {
        "spectators": n_spectators,
        "operator_fps": round(op_fps, 1),
        "spectator_fps_mean": round(float(np.mean(spec_fps)), 1),
        "spectator_fps_min": round(float(np.min(spec_fps)), 1),
        "rtf": round((s1 - s0) / (w1 - w0), 3),
        "latency_ms_p50": round(float(np.percentile(latencies, 50)), 1) if latencies else math.nan,
        "latency_ms_p95": round(float(np.percentile(latencies, 95)), 1) if latencies else math.nan,
        "cpu_pct": round(100.0 * (cpu1 - cpu0) / (w1 - w0), 1),
        "rss_mb": round(rss, 1),
    }


def run(args: argparse.Namespace) -> int:
    cfg = load_config(args.config, list(args.set or []))
    camera = camera_model(cfg)
    rows = []
    for n in SPECTATORS:
        with launch(*(args.set or []), config_path=args.config, start_timeout_s=SERVER_START_S) as c:
            rows.append(asyncio.run(_case(c, camera, n, args.seconds, args.codec)))
    worst = rows[-1]
    summary = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}",
        "codec": args.codec,
        "target_met": worst["operator_fps"] >= TARGET_OPERATOR_FPS and worst["rtf"] >= TARGET_RTF,
        "rows": rows,
    }
    head = (f"{'spectators':>10} {'op fps':>7} {'spec fps mean/min':>18} {'rtf':>6} {'p50 ms':>7} {'p95 ms':>7} "
            f"{'cpu %':>6} {'rss MB':>7}")
    print(f"bench load: 1 operator + N spectators on {args.codec}, {args.seconds:g} s each ({summary['machine']})")
    print(head)
    for r in rows:
        print(f"{r['spectators']:>10} {r['operator_fps']:>7} {r['spectator_fps_mean']:>9}/{r['spectator_fps_min']:<8} "
              f"{r['rtf']:>6} {r['latency_ms_p50']:>7} {r['latency_ms_p95']:>7} {r['cpu_pct']:>6} {r['rss_mb']:>7}")
    print(f"target (20 spectators: operator >= {TARGET_OPERATOR_FPS:g} fps, rtf >= {TARGET_RTF}): "
          f"{'met' if summary['target_met'] else 'NOT met'}")
    if args.json:
        print(json.dumps(summary))
    return 0
