"""End to end in headless Chromium: the three conditions on the page (C1 gamepad, C2 touch, C3 one click)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from browser import ImageCamera, Touch, wait_state
from conftest import get_json, launch_server

TABLET = {"width": 1180, "height": 820}
# A 60 mm stroke through the workspace centre, played fast: C3 finishes in seconds.
SHORT_TASK = {"name": "short", "kind": "path", "speed_m_s": 0.03,
              "path": {"type": "polyline", "points_m": [[-0.03, 0.0], [0.03, 0.0]]}}
FAKE_GAMEPAD = """
window.__padAxes = [0, 0, 0, 0];
navigator.getGamepads = () => [{id: "fake standard pad", index: 0, connected: true, mapping: "standard",
  axes: window.__padAxes.slice(), buttons: [], timestamp: performance.now()}];
"""


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    root = tmp_path_factory.mktemp("e2e_tasks")
    task_file = root / "tasks.json"
    task_file.write_text(json.dumps({"tasks": [SHORT_TASK]}))
    with launch_server(f"tasks.file={task_file}", f"tasks.results_dir={root / 'results'}") as handle:
        yield handle


def open_page(browser, console, init_script: str | None = None):
    ctx = browser.new_context(viewport=TABLET, has_touch=True)
    if init_script:
        ctx.add_init_script(init_script)
    page = ctx.new_page()
    page.goto(console.page_url)
    page.wait_for_function("Number(document.querySelector('[data-testid=view]').dataset.frameId) > 3", timeout=30000)
    page.wait_for_function("document.querySelector('[data-testid=task-select]').options.length >= 4", timeout=10000)
    return ctx, page



def in_contact(st: dict) -> bool:
    return st["phase"] == "regulate"


def test_fake_gamepad_moves_the_tool_in_c1(browser, console):
    ctx, page = open_page(browser, console, FAKE_GAMEPAD)
    cam = ImageCamera(console.config()["camera"])
    right = cam.rot_cv[:2, 0] / np.linalg.norm(cam.rot_cv[:2, 0])  # world direction of image right
    page.select_option("[data-testid=condition-select]", "joystick")
    assert page.locator("[data-testid=virtual-stick]").is_hidden()  # a gamepad is there
    before = np.array(console.state()["ee"][:2])
    page.evaluate("window.__padAxes[2] = 1.0")  # right stick, full right
    time.sleep(2.0)
    page.evaluate("window.__padAxes[2] = 0.0")
    st = wait_state(console, lambda s: s["operator"], 5, "the page to hold control")
    time.sleep(0.6)
    held = np.array(console.state()["target"])
    time.sleep(0.5)
    after = console.state()
    moved = np.array(after["ee"][:2]) - before
    assert moved @ right > 0.015, f"moved {moved} (image right is {right})"  # 25 mm/s for ~2 s
    assert abs(moved @ np.array([-right[1], right[0]])) < 0.01  # and not sideways
    assert np.array(after["target"]) == pytest.approx(held, abs=1e-6)  # centred: the reference stays
    assert st["operator"]
    ctx.close()


def test_two_arrow_keys_drive_at_the_radial_speed_through_a_focused_dropdown(browser, console):
    ctx, page = open_page(browser, console)
    page.select_option("[data-testid=condition-select]", "joystick")
    page.focus("[data-testid=condition-select]")  # where the focus stays after picking the condition
    speed = console.config()["joystick"]["speed_m_s"]
    page.keyboard.down("ArrowUp")
    page.keyboard.down("ArrowLeft")
    try:
        wait_state(console, lambda s: s["operator"], 5, "the keys to take control and drive")
        time.sleep(0.5)  # past the reference's start
        a = console.state()
        time.sleep(1.5)
        b = console.state()
    finally:
        page.keyboard.up("ArrowUp")
        page.keyboard.up("ArrowLeft")
    rate = np.linalg.norm(np.array(b["target"]) - np.array(a["target"])) / (b["t"] - a["t"])  # per sim second
    assert rate == pytest.approx(speed, rel=0.1), f"{rate * 1e3:.1f} mm/s on the diagonal"
    assert page.locator("[data-testid=condition-select]").input_value() == "joystick"  # the keys drove, not picked
    ctx.close()


def test_touch_strokes_along_the_sinusoid_raise_coverage_in_c2(browser, console):
    ctx, page = open_page(browser, console)
    cfg = console.config()
    cam = ImageCamera(cfg["camera"])
    z = cfg["surface"]["height_m"]
    tasks = {t["name"]: t for t in get_json(console.url + "/api/tasks", token=console.token)["tasks"]}
    path = np.array(tasks["sinusoid"]["path"])[:, :2]
    page.select_option("[data-testid=task-select]", "sinusoid")
    page.select_option("[data-testid=condition-select]", "touch")
    page.click("[data-testid=trial-start]")
    wait_state(console, lambda s: (s.get("trial") or {}).get("status") in ("waiting", "running"), 10, "the trial")
    box = page.locator("[data-testid=view]").bounding_box()
    to_page = lambda xy: (box["x"] + cam.project([*xy, z])[0] * box["width"],  # noqa: E731
                          box["y"] + cam.project([*xy, z])[1] * box["height"])
    touch = Touch(page)
    touch.start([(*to_page(console.state()["ee"][:2]), 1)])  # a touch on the tool: the robot presses from it
    touch.end()
    st = wait_state(console, in_contact, 60, "contact")
    tool = np.array(st["ee"][:2])
    i0 = int(np.argmin(np.linalg.norm(path - tool, axis=1)))
    stroke = [tool] + list(path[i0:i0 + 50:2])  # from the tool along ~100 mm of the path
    x, y = to_page(stroke[0])
    touch.start([(x, y, 1)])
    for p in stroke[1:]:
        x, y = to_page(p)
        touch.move([(x, y, 1)])
        time.sleep(0.12)
    time.sleep(1.0)
    touch.end()
    live = wait_state(console, lambda s: (s.get("trial") or {}).get("coverage_pct", 0) > 5, 10, "coverage")
    assert live["trial"]["status"] == "running" and live["trial"]["condition"] == "C2"
    page.wait_for_function("parseFloat(document.querySelector('[data-testid=hud-coverage]').textContent) > 5",
                           timeout=5000)
    page.click("[data-testid=trial-finish]")
    card = page.locator("[data-testid=result-card]")
    card.wait_for(state="visible", timeout=10000)
    assert "finished" in card.inner_text() and card.get_attribute("data-finished") == "true"
    ctx.close()


def test_one_click_runs_c3_to_completion_with_the_result_card(browser, console):
    ctx, page = open_page(browser, console)
    page.select_option("[data-testid=task-select]", "short")
    page.click("[data-testid=run-autonomous]")
    page.wait_for_function("document.querySelector('[data-testid=trial-status]').textContent.includes('C3')",
                           timeout=10000)
    assert page.locator("[data-testid=trial-abort]").is_visible()
    other_ctx, other = open_page(browser, console)  # a second tablet, not holding control: it watches
    other.wait_for_function("document.querySelector('[data-testid=trial-status]').textContent.includes('C3')",
                            timeout=10000)
    assert other.locator("[data-testid=trial-pause]").is_hidden()
    assert other.locator("[data-testid=trial-abort]").is_hidden()
    assert page.locator("[data-testid=trial-pause]").is_visible()
    other_ctx.close()
    card = page.locator("[data-testid=result-card]")
    card.wait_for(state="visible", timeout=90000)
    text = card.inner_text()
    assert "short · autonomous (C3) — finished" in text and "Coverage" in text
    assert card.get_attribute("data-finished") == "true"
    record = get_json(console.url + "/api/trial", token=console.token)["result"]
    assert record["finished"] and record["mode"] == "autonomous" and record["metrics"]["coverage_pct"] > 90
    assert page.locator("[data-testid=run-autonomous]").is_visible()  # ready for the next run
    ctx.close()
