"""``touchteleop serve`` with no flags: the embedded simulator's 1 kHz loop runs in a process of its
own, a child of the console, and the operator's path goes over it: a touch drives, the tool presses
5 N, the e-stop lifts it; the simulator's truth and the real-time factor come back from it; a loop
process that dies is a fault on the page, never a robot left pressing."""

from __future__ import annotations

import os
import signal
import time

from conftest import launch_server
from console_drive import metrics_text, press_drag_stop, wait_state

from touchteleop.config import load_config

RTF_SPAN_S = 3.0
LOOP_WINDOW_S = 2.0


def wait_loop_running(console, timeout_s: float = 20.0) -> dict:
    """The loop's timing once it has run 100 periods in its window: the console may answer and render
    before its loop has run that long (on a loaded machine its process starts late)."""
    deadline = time.monotonic() + timeout_s
    while (loop := console.get(f"/api/loop?window_s={LOOP_WINDOW_S:g}"))["periods"] <= 100:
        assert time.monotonic() < deadline, loop
        time.sleep(0.1)
    return loop


def parent_pid(pid: int) -> int:
    with open(f"/proc/{pid}/stat") as f:
        return int(f.read().rsplit(")", 1)[1].split()[1])  # the field after the state


def test_the_default_console_runs_its_loop_in_a_child_process_and_drives_over_it(browser):
    with launch_server(timeout_s=120) as console:
        assert console.config()["robot"]["kind"] == "sim"
        loop = wait_loop_running(console)
        pid = loop["pid"]
        assert pid != console.proc.pid and parent_pid(pid) == console.proc.pid
        assert loop["periods"] > 100 and 0 < loop["p50_ms"] <= loop["p99_ms"] <= loop["max_ms"]

        # the real-time factor is measured on the loop's own clock: it agrees with the pace of the sim time
        st0, w0 = console.state(), time.monotonic()
        time.sleep(RTF_SPAN_S)
        st1, w1 = console.state(), time.monotonic()
        paced = (st1["t"] - st0["t"]) / (w1 - w0)
        assert paced > 0 and abs(st1["rtf"] - paced) < 0.35, (st1["rtf"], paced)

        press_drag_stop(browser, console, load_config().surface.stiffness_n_per_m)
        wait_state(console, lambda s: s["sim_contact_force"] == 0.0, 60, "off the surface (the simulator's truth)")
        metrics = metrics_text(console)
        assert "touchteleop_control_ticks_total" in metrics and "touchteleop_control_states_dropped_total" in metrics

        os.kill(pid, signal.SIGKILL)
        st = wait_state(console, lambda s: s["mode"] == "fault", 10, "the loop's exit shown")
        assert "control loop process exited" in st["fault"]
        assert console.get("/healthz")["ok"]
