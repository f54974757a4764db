"""End to end in headless Chromium: a finger on the picture drives the swab over the surface."""

from __future__ import annotations

import time

import numpy as np
import pytest
from browser import ImageCamera, Touch, wait_idle

TABLET = {"width": 1180, "height": 820}
STILL_SPAN_S = 0.1  # simulated time over which a settled tool moves under still_m
SETTLE_WALL_S = 120.0  # wall-clock bound on a settle, however slow the machine simulates
FRAMES_MADE = 10  # frames the server renders while the page is watched


@pytest.fixture
def page(browser, server):
    ctx = browser.new_context(viewport=TABLET, has_touch=True)
    pg = ctx.new_page()
    pg.goto(server.page_url)
    pg.wait_for_function("Number(document.querySelector('[data-testid=view]').dataset.frameId) > 3", timeout=30000)
    yield pg
    ctx.close()


def view_box(page) -> dict:
    return page.locator("[data-testid=view]").bounding_box()


def to_page(box: dict, uv) -> tuple[float, float]:
    return box["x"] + uv[0] * box["width"], box["y"] + uv[1] * box["height"]


def to_uv(box: dict, xy) -> tuple[float, float]:
    return (xy[0] - box["x"]) / box["width"], (xy[1] - box["y"]) / box["height"]


def wait_settled(server, target_xy, tol_m: float, timeout_s: float = 8.0, still_m: float = 1e-4) -> dict:
    """The state once the tool is within tol_m of target_xy and has stopped (moved under still_m in 0.1 s):
    near alone came while the tool and its reference were still closing in (the reference 1.06-1.62 mm off).
    Both spans are of simulated time, which a loaded machine runs below real time (bounded by SETTLE_WALL_S)."""
    wall_deadline = time.monotonic() + SETTLE_WALL_S
    st = server.state()
    t_end, previous, previous_t = st["t"] + timeout_s, None, None
    while True:
        st = server.state()
        ee = np.array(st["ee"][:2])
        if previous_t is None or st["t"] - previous_t >= STILL_SPAN_S:
            still = previous is not None and np.linalg.norm(ee - previous) < still_m
            if np.linalg.norm(ee - target_xy) < tol_m and still:
                return st
            previous, previous_t = ee, st["t"]
        if st["t"] > t_end or time.monotonic() > wall_deadline:
            return st
        time.sleep(0.02)


def test_view_is_the_camera_image(page, server):
    cfg = server.config()["camera"]
    box = view_box(page)
    assert box["width"] / box["height"] == pytest.approx(cfg["width"] / cfg["height"], rel=0.01)
    assert page.locator("[data-testid=connection]").inner_text() == "connected"


def test_touch_drag_moves_the_tool_to_the_finger(page, server):
    cfg = server.config()
    cam = ImageCamera(cfg["camera"])
    z = cfg["surface"]["height_m"]
    box = view_box(page)
    ee0 = np.array(server.state()["ee"])
    start = to_page(box, cam.project(ee0))
    goal_world = ee0[:2] + np.array([-0.06, 0.08])  # 10 cm away on the surface
    goal = to_page(box, cam.project([goal_world[0], goal_world[1], z]))

    touch = Touch(page)
    touch.start([(start[0], start[1], 1)])
    steps = 40
    followed = []
    for k in range(1, steps + 1):
        x = start[0] + (goal[0] - start[0]) * k / steps
        y = start[1] + (goal[1] - start[1]) * k / steps
        touch.move([(x, y, 1)])
        time.sleep(0.05)
        if k % 10 == 0:
            time.sleep(0.3)  # let the tool catch up so the jump guard never trips
            expected = cam.surface_point(*to_uv(box, (x, y)), z)
            followed.append(np.linalg.norm(np.array(server.state()["target"]) - expected))
    touch.end()

    expected = cam.surface_point(*to_uv(box, goal), z)
    st = wait_settled(server, expected, 0.002)
    assert max(followed) < 1e-3, f"reference off the collocated points by {max(followed) * 1e3:.2f} mm"
    assert np.linalg.norm(np.array(st["ref"][:2]) - expected) < 1e-3
    assert np.linalg.norm(np.array(st["ee"][:2]) - expected) < 5e-3
    assert st["operator"] is True  # touching took control, and the page keeps it


def test_touch_far_from_the_tool_does_not_move_it(page, server):
    cfg = server.config()
    cam = ImageCamera(cfg["camera"])
    z = cfg["surface"]["height_m"]
    box = view_box(page)
    before = server.state()
    ee = np.array(before["ee"])
    far_world = ee[:2] + np.array([0.0, -0.2 if ee[1] > 0 else 0.2])  # 20 cm > d_max
    far = to_page(box, cam.project([far_world[0], far_world[1], z]))
    touch = Touch(page)
    touch.start([(far[0], far[1], 1)])
    page.wait_for_function("document.getElementById('toast').classList.contains('show')", timeout=3000)
    for k in range(5):
        touch.move([(far[0] + 3 * k, far[1], 1)])
        time.sleep(0.05)
    touch.end()
    time.sleep(0.5)
    after = server.state()
    assert after["target"] == pytest.approx(before["target"], abs=1e-6)
    assert np.linalg.norm(np.array(after["ee"][:2]) - ee[:2]) < 2e-3


REACH_PIXELS = """([cx, cy, r]) => {
  // red pixels of the overlay on the reach circle (it is dashed: some of the samples fall in gaps)
  const c = document.getElementById('overlay');
  const ctx = c.getContext('2d');
  const box = c.getBoundingClientRect();
  const k = c.width / box.width;
  let red = 0;
  for (let i = 0; i < 180; i++) {
    const a = 2 * Math.PI * i / 180;
    const x = Math.round((cx - box.left + r * Math.cos(a)) * k), y = Math.round((cy - box.top + r * Math.sin(a)) * k);
    const [R, G, B, A] = ctx.getImageData(x, y, 1, 1).data;
    if (A > 40 && R > 150 && G < 120) red += 1;
  }
  return red;
}"""


def reach_circle_px(server, box, cam) -> tuple[float, float, float]:
    cfg = server.config()
    z = cfg["surface"]["height_m"]
    ee = np.array(server.state()["ee"])
    centre = to_page(box, cam.project([ee[0], ee[1], z]))
    edge = to_page(box, cam.project([ee[0], ee[1] + cfg["d_max"], z]))
    return centre[0], centre[1], float(np.hypot(edge[0] - centre[0], edge[1] - centre[1]))


def test_a_far_touch_shows_the_reach_takes_no_control_and_starts_nothing(page, server):
    cam = ImageCamera(server.config()["camera"])
    box = view_box(page)
    assert server.get("/api/session")["operator"] is None
    cx, cy, r = reach_circle_px(server, box, cam)
    touch = Touch(page)
    touch.start([(cx + 1.5 * r, cy, 1)])  # 150 mm from the tool
    page.wait_for_function("document.getElementById('toast').classList.contains('show')", timeout=3000)
    time.sleep(0.3)
    assert page.evaluate(REACH_PIXELS, [cx, cy, r]) > 10, "the reach circle hides while the finger is down"
    time.sleep(1.5)
    st = server.state()
    touch.end()
    assert server.get("/api/session")["operator"] is None  # a refused touch takes no control...
    assert st["mode"] == "free" and st["safety"] == "released"  # ...and starts no approach


def test_a_stroke_from_afar_picks_the_tool_up_only_at_the_tool(page, server):
    cfg = server.config()
    cam = ImageCamera(cfg["camera"])
    z = cfg["surface"]["height_m"]
    box = view_box(page)
    ee = np.array(server.state()["ee"])
    target0 = np.array(server.state()["target"])
    radius = cfg["mapping"]["capture_radius_m"]
    side = np.array([0.0, -1.0 if ee[1] > 0 else 1.0])
    stroke = [ee[:2] + side * d for d in np.linspace(0.15, -0.03, 46)]  # 150 mm away, over the tool, 30 mm on
    touch = Touch(page)
    x, y = to_page(box, cam.project([*stroke[0], z]))
    touch.start([(x, y, 1)])
    first_move = None
    for k, p in enumerate(stroke[1:], start=1):
        x, y = to_page(box, cam.project([*p, z]))
        touch.move([(x, y, 1)])
        time.sleep(0.06)
        target = np.array(server.state()["target"])
        if first_move is None and np.linalg.norm(target - target0) > 1e-6:
            first_move = (k, target)
    time.sleep(0.5)
    final = np.array(server.state()["target"])
    touch.end()
    assert first_move is not None, "the stroke never picked the tool up"
    k, target = first_move
    assert np.linalg.norm(target - ee[:2]) < radius + 0.01, (  # the 4 mm steps, and the state's lag
        f"the tool was grabbed {np.linalg.norm(target - ee[:2]) * 1e3:.0f} mm from it (step {k}), not at it")
    assert np.linalg.norm(final - stroke[-1]) < 1e-3  # and then it follows the finger


def test_second_finger_never_moves_the_robot(page, server):
    """While a first finger holds the stroke a second one changes nothing; the first still drives."""
    cfg = server.config()
    cam = ImageCamera(cfg["camera"])
    z = cfg["surface"]["height_m"]
    box = view_box(page)
    ee = np.array(server.state()["ee"])
    first = to_page(box, cam.project(ee))
    second_world = ee[:2] + np.array([0.05, 0.0])
    second = to_page(box, cam.project([second_world[0], second_world[1], z]))
    touch = Touch(page)
    touch.start([(first[0], first[1], 1)])
    time.sleep(0.2)
    held = np.array(server.state()["target"])
    touch.start([(first[0], first[1], 1), (second[0], second[1], 2)])
    for k in range(1, 8):
        touch.move([(first[0], first[1], 1), (second[0] + 4 * k, second[1] + 4 * k, 2)])
        time.sleep(0.05)
    time.sleep(0.3)
    assert np.array(server.state()["target"]) == pytest.approx(held, abs=1e-6)

    # The first finger, still down beside the second, moves the target: input was live all along.
    goal_world = ee[:2] + np.array([-0.03, 0.0])
    goal = to_page(box, cam.project([goal_world[0], goal_world[1], z]))
    for k in range(1, 11):
        x, y = first[0] + (goal[0] - first[0]) * k / 10, first[1] + (goal[1] - first[1]) * k / 10
        touch.move([(x, y, 1), (second[0] + 28, second[1] + 28, 2)])
        time.sleep(0.05)
    expected = cam.surface_point(*to_uv(box, goal), z)
    deadline = time.monotonic() + 5.0
    while np.linalg.norm(np.array(server.state()["target"]) - expected) > 1e-3 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert np.linalg.norm(np.array(server.state()["target"]) - expected) < 1e-3
    touch.end()


def test_mouse_drag_works_too(browser, server):
    ctx = browser.new_context(viewport=TABLET)
    page = ctx.new_page()
    page.goto(server.page_url)
    page.wait_for_function("Number(document.querySelector('[data-testid=view]').dataset.frameId) > 3", timeout=30000)
    cfg = server.config()
    cam = ImageCamera(cfg["camera"])
    z = cfg["surface"]["height_m"]
    box = view_box(page)
    ee = np.array(server.state()["ee"])
    start = to_page(box, cam.project(ee))
    goal_world = ee[:2] + np.array([0.04, 0.0])
    goal = to_page(box, cam.project([goal_world[0], goal_world[1], z]))
    page.mouse.move(*start)
    page.mouse.down()
    page.mouse.move(*goal, steps=15)
    page.mouse.up()
    expected = cam.surface_point(*to_uv(box, goal), z)
    st = wait_settled(server, expected, 0.005)
    assert np.linalg.norm(np.array(st["target"]) - expected) < 1e-3
    assert np.linalg.norm(np.array(st["ee"][:2]) - expected) < 5e-3
    ctx.close()


def test_frames_keep_arriving(page, server):
    """The page keeps painting what the server renders (the frame rate itself is `bench stream`'s: on a
    loaded machine the renderer is what slows, not the stream)."""
    shown = lambda: int(page.locator("[data-testid=view]").get_attribute("data-frames-shown"))  # noqa: E731
    first, first_rendered = shown(), server.frames_rendered()
    wait_idle(server, 0.0, first_rendered + FRAMES_MADE)
    painted, made = shown() - first, server.frames_rendered() - first_rendered
    assert painted >= made / 3, (painted, made)


def test_closing_pages_leaves_no_tracebacks_in_the_server_log(browser, server):
    for _ in range(3):
        ctx = browser.new_context(viewport=TABLET)
        page = ctx.new_page()
        page.goto(server.page_url)
        page.wait_for_function("Number(document.querySelector('[data-testid=view]').dataset.frameId) > 3",
                               timeout=30000)
        page.close()  # mid-stream: the server's next frame to it fails
        ctx.close()
        time.sleep(0.5)
    time.sleep(1.0)
    log = server.log_tail(2000)
    assert "Task exception was never retrieved" not in log and "Traceback" not in log, log[-3000:]
