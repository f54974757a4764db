"""``touchteleop bench stream``: what the console's video link delivers, H.264 and JPEG side by side.

A real console is started in a subprocess (``touchteleop serve`` on a free port, the default
1280x720 camera) and measured only through its public interfaces (``WS /ws``, ``/healthz``,
``/api/state``), with clients that pick a codec (``video`` message) and acknowledge every frame,
as the page does. Per codec (H.264, the default, and JPEG), in the same console, one after the
other:

* fps: frames received per second of wall time by 1 client;
* mbit_s: the bits of those frame messages per second (header + payload);
* server CPU: percent of one core for the server, its render process and its loop process,
  with 1 client and with 5; ``cpu_pct_per_client`` is what each client past the first adds;
* rtf: simulated time advanced / wall time elapsed (/api/state ``t``), the worst phase;
* command-to-display latency: a pointer stroke starting on the tool (its state ``ee`` projected
  through the camera model) and moving in small steps with increasing ``seq``; one sample is
  the time from sending an input to receiving the first frame whose header ``seq`` >= it. The
  next input goes out after a random pause shorter than one render period, so the samples
  cover every phase of the render clock.

A second console runs behind the link emulator (``--link-rate-mbit 4 --link-delay-ms 40``, both
directions delayed) and the latency stroke is repeated per codec there: ``capped_fps`` and
``capped_latency_ms_p95`` (and ``jpeg_...``).
Targets (1280x720, 30 fps, 2 cores): <= 3 Mbit/s per viewer, p95 <= 45 ms on loopback; under the
cap >= 25 fps and p95 <= 150 ms.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import platform
import random
import struct
import sys
import time
from dataclasses import dataclass, field

import numpy as np

try:  # websockets >= 13
    from websockets.asyncio.client import connect as ws_connect
except ImportError:  # pragma: no cover - websockets 12
    from websockets import connect as ws_connect  # type: ignore[no-redef]

from ..config import load_config
from ..launch import Console, launch
from .proc import cpu_s, process_tree

HEADLINE_SIZE = (1280, 720)  # the default camera: headline latency, bytes and rtf target
N_CLIENTS = 5
WARMUP_S = 1.0
HEALTH_PERIOD_S = 0.25
LATENCY_MIN_SAMPLES = 60
LATENCY_TIMEOUT_S = 2.0
STROKE_RADIUS_M = 0.01  # the latency stroke circles the tool's start point at this radius
STROKE_STEP_M = 0.001  # path length between two inputs (about a finger's speed at 30 Hz)
SERVER_START_S = 120.0


# ----- measuring -------------------------------------------------------------------------

@dataclass
class Receiver:
    """One WebSocket client that records the arrival time and size of every frame."""

    arrivals_s: list[float] = field(default_factory=list)
    sizes_b: list[int] = field(default_factory=list)
    errors: int = 0

    codec: str = ""  # empty: never say, and get JPEG without acknowledging (an old client)

    async def run(self, ws_url: str, stop: asyncio.Event) -> None:
        async with ws_connect(ws_url, max_size=None, compression=None) as ws:
            if self.codec:
                await ws.send(json.dumps({"type": "video", "codec": self.codec, "ack": True}))
            reader = asyncio.ensure_future(self._read(ws))
            await stop.wait()
            reader.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await reader

    async def _read(self, ws) -> None:
        async for msg in ws:
            if isinstance(msg, bytes):
                self.arrivals_s.append(time.perf_counter())
                self.sizes_b.append(len(msg))
                if self.codec:
                    (n,) = struct.unpack(">I", msg[:4])
                    frame_id = json.loads(msg[4:4 + n])["id"]
                    await ws.send(json.dumps({"type": "ack", "id": frame_id}))
            elif json.loads(msg).get("type") == "error":
                self.errors += 1

    def window(self, t0: float, t1: float) -> tuple[int, list[int]]:
        idx = [i for i, t in enumerate(self.arrivals_s) if t0 <= t <= t1]
        return len(idx), [self.sizes_b[i] for i in idx]


class HealthSampler:
    """Polls /healthz and /api/state in a thread while a phase runs."""

    def __init__(self, c: Console) -> None:
        self.c = c
        self.render_ms: list[float] = []
        self.encode_ms: list[float] = []
        self.rtf_window: list[float] = []

    async def run(self, stop: asyncio.Event) -> None:
        while not stop.is_set():
            with contextlib.suppress(OSError, ValueError):
                h = await asyncio.to_thread(self.c.get, "/healthz")
                if h.get("render_ms"):
                    self.render_ms.append(float(h["render_ms"]))
                    self.encode_ms.append(float(h["encode_ms"]))
                if h.get("rtf") is not None:
                    self.rtf_window.append(float(h["rtf"]))
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(stop.wait(), HEALTH_PERIOD_S)


async def _sim_clock(c: Console) -> tuple[float, float, int]:
    """(wall time at the request's midpoint, sim time, frames rendered so far)."""
    w0 = time.perf_counter()
    state = await asyncio.to_thread(c.get, "/api/state")
    frames = await asyncio.to_thread(c.frames_rendered)
    w1 = time.perf_counter()
    return 0.5 * (w0 + w1), float(state["t"]), frames


@dataclass
class StreamResult:
    fps_per_client: list[float]
    bytes_per_frame: float
    mbit_s: float
    cpu_pct: float
    rtf: float
    rtf_window_min: float
    render_fps: float
    render_ms: float
    encode_ms: float
    client_errors: int


async def stream_phase(c: Console, n_clients: int, seconds: float, codec: str = "") -> StreamResult:
    """``n_clients`` receive frames in ``codec`` for ``seconds`` (after a warm-up); count what arrives."""
    stop = asyncio.Event()
    receivers = [Receiver(codec=codec) for _ in range(n_clients)]
    pids = process_tree(c.proc.pid)
    tasks = [asyncio.ensure_future(r.run(c.ws_url, stop)) for r in receivers]
    health = HealthSampler(c)
    try:
        await asyncio.sleep(WARMUP_S)
        for t in tasks:
            if t.done():
                t.result()  # a client that failed to connect raises here
        health_stop = asyncio.Event()
        health_task = asyncio.ensure_future(health.run(health_stop))
        w0, s0, f0 = await _sim_clock(c)
        cpu0 = cpu_s(pids)
        await asyncio.sleep(seconds)
        cpu1 = cpu_s(pids)
        w1, s1, f1 = await _sim_clock(c)
        health_stop.set()
        await health_task
    finally:
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
    for t in tasks:
        t.result()
    counts, sizes = [], []
    for r in receivers:
        n, sz = r.window(w0, w1)
        counts.append(n)
        sizes += sz
    span = w1 - w0
    return StreamResult(
        fps_per_client=[n / span for n in counts],
        bytes_per_frame=float(np.mean(sizes)) if sizes else math.nan,
        mbit_s=8.0 * sum(sizes) / len(receivers) / span / 1e6,
        cpu_pct=100.0 * (cpu1 - cpu0) / span,
        rtf=(s1 - s0) / span,
        rtf_window_min=min(health.rtf_window) if health.rtf_window else math.nan,
        render_fps=(f1 - f0) / span,
        render_ms=_median(health.render_ms),
        encode_ms=_median(health.encode_ms),
        client_errors=sum(r.errors for r in receivers),
    )


@dataclass
class LatencyResult:
    samples_ms: list[float]
    rejected: int
    timeouts: int
    rtf: float
    fps: float  # frames the operator received per second meanwhile


async def latency_phase(c: Console, cfg, seconds: float, codec: str) -> LatencyResult:
    """Drive a pointer stroke on the tool as the operator; time each input to its first frame.

    The client is the project's own (``touchteleop.client``): it takes control and keeps the
    heartbeat going, as the page does, so inputs go the same way a tablet's go.
    """
    from ..camera.model import camera_model
    from ..client import connect

    camera = camera_model(cfg)
    served = c.get("/api/config")["camera"]
    if (served["width"], served["height"]) != (camera.width, camera.height) or not np.allclose(
        served["pos"], camera.pos
    ):
        raise RuntimeError("the console's camera differs from the bench's config")
    render_period_s = 1.0 / cfg.render.fps
    samples_ms: list[float] = []
    timeouts = 0
    async with connect(c.ws_base, c.token) as op:
        await op.choose_video(codec)
        await op.take_control()
        await asyncio.sleep(WARMUP_S)
        frames0 = op.frames
        state = await asyncio.to_thread(c.get, "/api/state")
        ee = np.array(state["ee"], dtype=float)
        # A console measured before (another codec's phase) has applied inputs already: number on from
        # there, or a frame reflecting an old input would pass for one reflecting the new one.
        op.seq = max(op.seq, int(state["seq"]))
        centre = ee[:2] - np.array([STROKE_RADIUS_M, 0.0])  # the stroke starts on the tool
        step_rad = STROKE_STEP_M / STROKE_RADIUS_M
        w0, s0, _ = await _sim_clock(c)
        t_end = time.perf_counter() + seconds
        n = 0
        u = v = 0.5
        stroke_lost = False
        while time.perf_counter() < t_end or len(samples_ms) < LATENCY_MIN_SAMPLES:
            if time.perf_counter() > t_end + 3 * seconds:
                break
            angle = n * step_rad
            p = np.array([*(centre + STROKE_RADIUS_M * np.array([math.cos(angle), math.sin(angle)])), ee[2]])
            u, v = (float(x) for x in camera.project(p))
            op.frame_event.clear()
            t_send = time.perf_counter()
            seq = await op.pointer("down" if n == 0 or stroke_lost else "move", u, v)
            n += 1
            stroke_lost = False
            try:
                async with asyncio.timeout(LATENCY_TIMEOUT_S):
                    while op.frame_header is None or op.frame_header["seq"] < seq:
                        await op.frame_event.wait()
                        op.frame_event.clear()
                samples_ms.append((time.perf_counter() - t_send) * 1e3)
            except TimeoutError:
                # Most likely the deadman held the robot (a heartbeat came late on a starved
                # machine) and dropped the stroke, so moves are ignored: put the finger down again.
                timeouts += 1
                stroke_lost = True
            if op.errors:
                raise RuntimeError(f"the console refused a bench input: {op.errors[0]}")
            await asyncio.sleep(random.uniform(0.0, render_period_s))
        w1, s1, _ = await _sim_clock(c)
        fps = (op.frames - frames0) / (w1 - w0)
        await op.pointer("up", u, v)
        rejected = sum(1 for t in op.texts if t.get("type") == "input" and not t.get("accepted", True))
    return LatencyResult(samples_ms, rejected, timeouts, (s1 - s0) / (w1 - w0), fps)


def _median(xs: list[float]) -> float:
    return float(np.median(xs)) if xs else math.nan


def _pct(xs: list[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else math.nan


# ----- the whole run ---------------------------------------------------------------------

CODECS = ("h264", "jpeg")  # the default first: its keys carry no prefix
CAPPED = ("link.output_rate_mbit=4", "link.output_delay_ms=40", "link.input_delay_ms=40")


def measure_codec(c: Console, cfg, codec: str, seconds: float) -> dict:
    one = asyncio.run(stream_phase(c, 1, seconds, codec))
    many = asyncio.run(stream_phase(c, N_CLIENTS, seconds, codec))
    lat = asyncio.run(latency_phase(c, cfg, seconds, codec))
    return {
        "fps": one.fps_per_client[0], "mbit_s": one.mbit_s, "bytes_per_frame": one.bytes_per_frame,
        "fps_5_min": float(np.min(many.fps_per_client)),
        "cpu_pct": one.cpu_pct, "cpu_pct_5": many.cpu_pct,
        "cpu_pct_per_client": (many.cpu_pct - one.cpu_pct) / (N_CLIENTS - 1),
        "render_ms": one.render_ms, "encode_ms": one.encode_ms,
        "rtf": min(one.rtf, many.rtf, lat.rtf),
        "latency_ms_p50": _pct(lat.samples_ms, 50), "latency_ms_p95": _pct(lat.samples_ms, 95),
        "latency_samples": len(lat.samples_ms), "latency_timeouts": lat.timeouts,
    }


def measure_capped(c: Console, cfg, codec: str, seconds: float) -> dict:
    lat = asyncio.run(latency_phase(c, cfg, seconds, codec))
    return {"capped_fps": lat.fps, "capped_latency_ms_p50": _pct(lat.samples_ms, 50),
            "capped_latency_ms_p95": _pct(lat.samples_ms, 95), "capped_rtf": lat.rtf}


ROWS: tuple[tuple[str, str, str], ...] = (
    ("fps, 1 client", "fps", "{:.1f}"),
    ("fps, 5 clients (slowest)", "fps_5_min", "{:.1f}"),
    ("Mbit/s per viewer", "mbit_s", "{:.2f}"),
    ("bytes per frame", "bytes_per_frame", "{:.0f}"),
    ("render / encode ms (median)", ("render_ms", "encode_ms"), "{:.1f} / {:.1f}"),
    ("server CPU %, 1 / 5 clients", ("cpu_pct", "cpu_pct_5"), "{:.0f} / {:.0f}"),
    ("server CPU % per client past the first", "cpu_pct_per_client", "{:.1f}"),
    ("rtf, worst phase", "rtf", "{:.3f}"),
    ("latency ms p50 / p95", ("latency_ms_p50", "latency_ms_p95"), "{:.1f} / {:.1f}"),
    ("latency samples (timeouts)", ("latency_samples", "latency_timeouts"), "{:d} ({:d})"),
    ("4 Mbit/s + 40 ms: fps", "capped_fps", "{:.1f}"),
    ("4 Mbit/s + 40 ms: latency p50 / p95", ("capped_latency_ms_p50", "capped_latency_ms_p95"), "{:.1f} / {:.1f}"),
)


def format_table(results: dict[str, dict], seconds: float, load: tuple[float, float]) -> str:
    lines = [
        f"touchteleop bench stream: {platform.machine()} {os.cpu_count()} CPUs, "
        f"{HEADLINE_SIZE[0]}x{HEADLINE_SIZE[1]}, {seconds:g} s per phase, "
        f"load average (1 min) {load[0]:.1f} at start, {load[1]:.1f} at end",
        f"{'':40s}" + "".join(f"{n:>20s}" for n in results),
    ]
    for label, keys, fmt in ROWS:
        cells = []
        for r in results.values():
            vals = [r[k] for k in ((keys,) if isinstance(keys, str) else keys)]
            try:
                cells.append(fmt.format(*vals))
            except (ValueError, TypeError):
                cells.append(" / ".join(str(v) for v in vals))
        lines.append(f"{label:40s}" + "".join(f"{cell:>20s}" for cell in cells))
    return "\n".join(lines)


def summary(results: dict[str, dict], load: tuple[float, float]) -> dict:
    """The issue's keys for the default codec, ``jpeg_`` ones for JPEG, and the CPU each client costs."""
    size = f"{HEADLINE_SIZE[0]}x{HEADLINE_SIZE[1]}"
    out: dict = {}
    for codec, r in results.items():
        p = "" if codec == CODECS[0] else f"{codec}_"
        out |= {f"{p}fps_{size}": r["fps"], f"{p}mbit_s": r["mbit_s"], f"{p}latency_ms_p50": r["latency_ms_p50"],
                f"{p}latency_ms_p95": r["latency_ms_p95"], f"{p}capped_fps": r["capped_fps"],
                f"{p}capped_latency_ms_p95": r["capped_latency_ms_p95"],
                f"{p}cpu_pct_per_client": r["cpu_pct_per_client"]}
    out["rtf"] = min(min(r["rtf"], r["capped_rtf"]) for r in results.values())
    out["load_avg_1min"] = max(load)
    return {k: _json_number(v) for k, v in out.items()}


def _json_number(v):
    """Round floats for the JSON line; a figure that could not be measured becomes null."""
    if isinstance(v, float):
        return round(v, 4) if math.isfinite(v) else None
    return v


def run(args: argparse.Namespace) -> int:
    if args.seconds <= 0:
        raise ValueError("--seconds must be positive")
    base = list(args.set or []) + [f"camera.width={HEADLINE_SIZE[0]}", f"camera.height={HEADLINE_SIZE[1]}"]
    cfg = load_config(args.config, base)
    load0 = os.getloadavg()[0]
    results: dict[str, dict] = {}
    try:
        with launch(*base, config_path=args.config, start_timeout_s=SERVER_START_S) as c:
            for codec in CODECS:
                print(f"measuring {codec} ...", file=sys.stderr, flush=True)
                results[codec] = measure_codec(c, cfg, codec, args.seconds)
        with launch(*base, *CAPPED, config_path=args.config, start_timeout_s=SERVER_START_S) as c:
            for codec in CODECS:
                print(f"measuring {codec} behind 4 Mbit/s + 40 ms ...", file=sys.stderr, flush=True)
                results[codec] |= measure_capped(c, cfg, codec, args.seconds)
    except RuntimeError as exc:
        print(f"touchteleop bench stream: {exc}", file=sys.stderr)
        return 1
    load = (load0, os.getloadavg()[0])
    print(format_table(results, args.seconds, load))
    if args.json:
        print(json.dumps(summary(results, load), allow_nan=False, default=str))
    return 0
