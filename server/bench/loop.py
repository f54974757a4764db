"""``touchteleop bench loop``: the 1 kHz loop's period, idle and with the console streaming to 20 spectators.

One console in a subprocess (``touchteleop serve`` as a user runs it), its arm's loop in a
process of its own (the embedded simulator by default; a real arm or the stand-in with ``--set
robot.kind=fr3 ...``). For ``--seconds`` it idles (the operator present and asking to press,
the tool pressing), then as long again with 20 spectators receiving every frame; after each
phase the loop's own ring of wall-clock period lengths is read (``GET /api/loop``): p50, p99,
max and the periods longer than ``robot.late_tick_s``. Side by side, one run, one machine: the
load average is printed.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform

from ..client import connect
from ..launch import launch
from .stream import SERVER_START_S, Receiver

SPECTATORS = 20
WARMUP_S = 3.0


async def _phase(c, n_spectators: int, seconds: float) -> dict:
    stop = asyncio.Event()
    receivers = [Receiver() for _ in range(n_spectators)]
    tasks = [asyncio.ensure_future(r.run(c.ws_url, stop)) for r in receivers]
    try:
        await asyncio.sleep(seconds)
        timing = await asyncio.to_thread(c.get, f"/api/loop?window_s={seconds}")
    finally:
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
    frames = sum(len(r.arrivals_s) for r in receivers)
    return {"spectators": n_spectators, **timing, "spectator_fps": round(frames / max(n_spectators, 1) / seconds, 1)}


async def _measure(c, seconds: float) -> list[dict]:
    async with connect(c.ws_url, None) as operator:
        await operator.take_control()
        await operator.press()  # taking control alone does not press: the operator asks
        await asyncio.sleep(WARMUP_S)
        return [await _phase(c, 0, seconds), await _phase(c, SPECTATORS, seconds)]


def run(args: argparse.Namespace) -> int:
    with launch(*(args.set or []), config_path=args.config, start_timeout_s=SERVER_START_S) as c:
        rows = asyncio.run(_measure(c, args.seconds))
    machine = f"{platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}"
    print(f"bench loop: the control loop's period in its own process, {args.seconds:g} s per phase ({machine})")
    print(f"{'phase':>16} {'periods':>8} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'late':>6} {'spec fps':>9}")
    for r in rows:
        name = "idle" if r["spectators"] == 0 else f"{r['spectators']} spectators"
        print(f"{name:>16} {r.get('periods', 0):>8} {r.get('p50_ms', '-'):>7} {r.get('p99_ms', '-'):>7} "
              f"{r.get('max_ms', '-'):>7} {r.get('late', '-'):>6} {r['spectator_fps'] if r['spectators'] else '':>9}")
    late = rows[0].get("late_ms")
    print(f"late = a period longer than {late} ms (robot.late_tick_s)")
    if args.json:
        print(json.dumps({"machine": machine, "seconds": args.seconds, "rows": rows}))
    return 0
