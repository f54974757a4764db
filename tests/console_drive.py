"""Driving a console from headless Chromium the way an operator does: support for the end-to-end tests."""

from __future__ import annotations

import time
import urllib.request

import numpy as np
from browser import ImageCamera, Touch, wait_state

TABLET = {"width": 1180, "height": 820}



def metrics_text(console) -> str:
    req = urllib.request.Request(console.url + "/metrics", headers={"Authorization": f"Bearer {console.token}"})
    with urllib.request.urlopen(req, timeout=10) as r:
        return r.read().decode()


def press_drag_stop(browser, console, k_true: float) -> None:
    """Take control in the page, ask it to press, check F and k_est, drag by touch, e-stop: force off, tool
    lifted."""
    cfg = console.config()
    ctx = browser.new_context(viewport=TABLET, has_touch=True)
    page = ctx.new_page()
    try:
        page.goto(console.page_url)
        page.wait_for_function("Number(document.querySelector('[data-testid=view]').dataset.frameId) > 3",
                               timeout=60000)
        page.click("[data-testid=take-control]")
        page.click("[data-testid=resume-contact]")  # taking control alone does not press: the operator asks
        st = wait_state(console, lambda s: s["phase"] == "regulate", 180, "regulating")
        t_reg = st["t"]
        st = wait_state(console, lambda s: s["t"] > t_reg + 1.0, 60, "settled")

        forces = []
        for _ in range(10):
            forces.append(console.state()["normal_force"])
            time.sleep(0.05)
        assert abs(np.mean(forces) - 5.0) < 0.5, f"pressing {np.mean(forces):.2f} N"
        k_err = abs(st["k_est"] - k_true) / k_true
        assert k_err < 0.10, f"k_est {st['k_est']} N/m vs the surface's {k_true}"

        # a touch drag, 3 cm over the surface, from the tool
        cam = ImageCamera(cfg["camera"])
        box = page.locator("[data-testid=view]").bounding_box()
        z = cfg["surface"]["height_m"]
        ee0 = np.array(st["ee"])
        goal_xy = ee0[:2] + np.array([0.0, 0.03])

        def to_page(p):
            u, v = cam.project(p)
            return box["x"] + u * box["width"], box["y"] + v * box["height"]

        start, goal = to_page(ee0), to_page([goal_xy[0], goal_xy[1], z])
        touch = Touch(page)
        touch.start([(start[0], start[1], 1)])
        for k in range(1, 21):
            touch.move([(start[0] + (goal[0] - start[0]) * k / 20, start[1] + (goal[1] - start[1]) * k / 20, 1)])
            time.sleep(0.1)
        touch.end()
        st = wait_state(console, lambda s: np.linalg.norm(np.array(s["ee"][:2]) - goal_xy) < 0.005, 90,
                        "at the finger")
        assert st["mode"] == "contact", "the drag lost contact"

        page.click("[data-testid=estop]")
        hover_z = z + 0.01
        st = wait_state(console, lambda s: s["normal_force"] < 0.5 and s["ee"][2] > hover_z - 0.003, 90,
                        "lifted after the e-stop")
        assert st["safety"] == "estop"
    finally:
        ctx.close()
