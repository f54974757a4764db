"""The render process lives and dies with its console: killed without a stop, the console leaves no
renderer behind, even one idling because nobody watches (it never writes to its pipe then)."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from conftest import outlives, process_running

SCRIPT = """
import time
import numpy as np
from touchteleop.config import load_config
from touchteleop.runtime.render import RenderProcess
from touchteleop.sim.scene import build_scene
cfg = load_config(None, [])
render = RenderProcess(cfg, build_scene(cfg).model.nq, lambda *frame: None)
render.start()
while render.backend is None and render.error is None:
    time.sleep(0.05)
render.video.want(set())  # nobody watches: the renderer idles and writes nothing to its pipe
print(render._proc.pid, render.backend, flush=True)
time.sleep(600)
"""


@pytest.mark.timeout(120)
def test_the_renderer_stops_when_its_console_is_killed() -> None:
    console = subprocess.Popen([sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE, text=True)
    try:
        pid_text, backend = console.stdout.readline().split()
        pid = int(pid_text)
        assert backend != "None" and process_running(pid)
        time.sleep(1.0)  # past its first frame: idle, nobody wants one
        assert not outlives(pid, console), "the render process outlived its console"
    finally:
        console.kill()
        console.wait()
