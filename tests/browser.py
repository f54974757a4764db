"""Headless Chromium for the end-to-end tests: Debian's binary, touch, and CDP touch drags."""

from __future__ import annotations

import shutil
import time

import cv2
import numpy as np
import pytest

CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--no-first-run",
]


def chromium_path() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.fail("Debian's chromium is not installed (apt-get install -y chromium)")
    return path


class ImageCamera:
    """The test's own camera model, from /api/config only, on OpenCV's projection (independent of
    the server's code): MuJoCo pose -> OpenCV pose by diag(1, -1, -1), then ``cv2.projectPoints``."""

    def __init__(self, cam: dict) -> None:
        self.size = np.array([cam["width"], cam["height"]], dtype=float)
        self.pos = np.array(cam["pos"], dtype=float)
        self.rot_cv = np.array(cam["xmat"], dtype=float).reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        self.K = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1]], dtype=float)
        self.dist = np.array(cam["dist"], dtype=float) if cam["dist"] else np.zeros(4)

    def project(self, p) -> tuple[float, float]:
        r_cw = self.rot_cv.T  # world -> camera
        rvec, _ = cv2.Rodrigues(r_cw)
        p = np.asarray(p, dtype=float).reshape(1, 1, 3)
        px, _ = cv2.projectPoints(p, rvec, -r_cw @ self.pos, self.K, self.dist)
        return tuple(float(x) for x in (px.reshape(2) + 0.5) / self.size)

    def surface_point(self, u: float, v: float, z: float) -> np.ndarray:
        px = (np.array([u, v]) * self.size - 0.5).reshape(1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
        xn = cv2.undistortPoints(px, self.K, self.dist, None, None, None, crit).reshape(2)
        d = self.rot_cv @ np.array([xn[0], xn[1], 1.0])
        return (self.pos + (z - self.pos[2]) / d[2] * d)[:2]


class Touch:
    """Drive real touch events through CDP (Input.dispatchTouchEvent)."""

    def __init__(self, page) -> None:
        self.cdp = page.context.new_cdp_session(page)

    def send(self, kind: str, points: list[tuple[float, float, int]]) -> None:
        self.cdp.send("Input.dispatchTouchEvent", {
            "type": kind,
            "touchPoints": [{"x": x, "y": y, "id": i, "radiusX": 4, "radiusY": 4, "force": 1} for x, y, i in points],
        })

    def start(self, points) -> None:
        self.send("touchStart", points)

    def move(self, points) -> None:
        self.send("touchMove", points)

    def end(self) -> None:
        self.send("touchEnd", [])


def wait_state(console, predicate, timeout_s: float, what: str) -> dict:
    """Poll the console's state until ``predicate`` holds; fail saying what was awaited and the last state."""
    deadline = time.monotonic() + timeout_s
    while True:
        st = console.state()
        if predicate(st):
            return st
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what} ({timeout_s:g} s): mode {st.get('mode')}/{st.get('phase')}, "
                        f"F {st.get('normal_force')} N, fault {st.get('fault')}; state: {st}")
        time.sleep(0.1)


IDLE_TIMEOUT_S = 60.0  # wall-clock bound on an idle, on a machine that simulates and renders below real time


def wait_idle(console, seconds: float, frames: int) -> None:
    """Until the simulation has run ``seconds`` on and the renderer has passed ``frames``: recordings are in
    simulated time, and a loaded machine both simulates and renders below real time."""
    t0 = console.state()["t"]
    wait_state(console, lambda s: s["t"] - t0 >= seconds and console.frames_rendered() >= frames, IDLE_TIMEOUT_S,
               f"{seconds} s simulated and {frames} frames rendered")
