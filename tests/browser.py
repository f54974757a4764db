"""Headless Chromium for the end-to-end tests: Debian's binary, touch, and CDP touch drags."""

from __future__ import annotations

import math
import shutil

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
    """The test's own pinhole model, from /api/config only (independent of the server code)."""

    def __init__(self, cam: dict) -> None:
        self.pos = np.array(cam["pos"])
        self.rot = np.array(cam["xmat"]).reshape(3, 3)
        self.tan_y = math.tan(math.radians(cam["fovy_deg"]) / 2)
        self.tan_x = self.tan_y * cam["width"] / cam["height"]

    def project(self, p) -> tuple[float, float]:
        c = self.rot.T @ (np.asarray(p, dtype=float) - self.pos)
        return 0.5 * (1 + c[0] / (-c[2] * self.tan_x)), 0.5 * (1 - c[1] / (-c[2] * self.tan_y))

    def surface_point(self, u: float, v: float, z: float) -> np.ndarray:
        d = self.rot @ np.array([(2 * u - 1) * self.tan_x, (1 - 2 * v) * self.tan_y, -1.0])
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
