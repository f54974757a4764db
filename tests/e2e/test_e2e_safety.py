"""Safety on the page, in headless Chromium: presence over a real link, no pressing without the
operator's explicit act (after an e-stop and a re-arm, after the page froze), and what the page
says meanwhile."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from browser import ImageCamera, Touch, wait_state
from conftest import get_json, launch_server

TABLET = {"width": 1180, "height": 820}
SHORT_TASK = {"name": "short", "kind": "path", "speed_m_s": 0.03,
              "path": {"type": "polyline", "points_m": [[-0.03, 0.0], [0.03, 0.0]]}}
CONTACT_WAIT_S = 120  # a first contact is ~3 s of simulated time; the machine may run it at a tenth of that
FROZEN_S = 6.0


def open_page(browser, console):
    ctx = browser.new_context(viewport=TABLET, has_touch=True)
    page = ctx.new_page()
    page.goto(console.page_url)
    page.wait_for_function("Number(document.querySelector('[data-testid=view]').dataset.frameId) > 3", timeout=60000)
    return ctx, page



def tap_the_tool(page, console) -> None:
    cam = ImageCamera(console.config()["camera"])
    box = page.locator("[data-testid=view]").bounding_box()
    u, v = cam.project(console.state()["ee"])
    touch = Touch(page)
    touch.start([(box["x"] + u * box["width"], box["y"] + v * box["height"], 1)])
    touch.end()


def regulating(st: dict) -> bool:
    return st["phase"] == "regulate" and st["sim_contact_force"] > 2.0


def not_pressing_for(console, seconds: float) -> list[float]:
    """The true contact force, sampled for ``seconds``, while nobody asks the robot to press."""
    forces, t_end = [], time.monotonic() + seconds
    while time.monotonic() < t_end:
        forces.append(console.state()["sim_contact_force"])
        time.sleep(0.1)
    return forces


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    root = tmp_path_factory.mktemp("e2e_safety")
    with launch_server(f"tasks.results_dir={root / 'results'}", f"record.dir={root / 'rec'}") as handle:
        yield handle


def test_after_an_estop_and_a_rearm_the_robot_waits_for_resume_contact(browser, console):
    ctx, page = open_page(browser, console)
    try:
        tap_the_tool(page, console)  # takes control and asks to press
        wait_state(console, regulating, CONTACT_WAIT_S, "contact after the touch")
        page.get_by_test_id("estop").click()
        page.get_by_test_id("rearm").click()
        page.get_by_test_id("estop-banner").wait_for(state="hidden", timeout=10000)
        wait_state(console, lambda s: s["safety"] == "attended", 10, "re-armed")
        wait_state(console, lambda s: s["sim_contact_force"] == 0.0, 60, "the lift the e-stop began")
        forces = not_pressing_for(console, 4.0)
        st = console.state()
        assert max(forces) == 0.0 and st["mode"] == "free" and not st["consent"], (max(forces), st)
        resume = page.get_by_test_id("resume-contact")
        assert resume.is_visible() and page.get_by_test_id("consent-notice").is_visible()
        resume.click()  # the explicit act
        wait_state(console, regulating, CONTACT_WAIT_S, "contact after Resume contact")
        assert page.get_by_test_id("resume-contact").is_hidden()
    finally:
        ctx.close()


def test_a_frozen_page_wakes_to_a_released_robot_that_presses_only_after_a_new_touch(browser, console):
    ctx, page = open_page(browser, console)
    spectator_ctx, spectator = open_page(browser, console)
    try:
        tap_the_tool(page, console)
        wait_state(console, regulating, CONTACT_WAIT_S, "contact after the touch")
        page.evaluate(f"""() => setTimeout(() => {{
            const t = performance.now(); while (performance.now() - t < {FROZEN_S * 1000}); }}, 0)""")
        t_frozen = time.monotonic()
        seen, said = set(), set()
        while time.monotonic() - t_frozen < FROZEN_S - 0.5:  # what the server and the other page say meanwhile
            seen.add(console.state()["safety"])
            for testid in ("link-notice", "released-notice"):
                notice = spectator.get_by_test_id(testid)
                if notice.is_visible():
                    said.add(notice.text_content().split(":")[0])
            time.sleep(0.1)
        assert {"hold", "released"} <= seen, seen
        assert {"Operator's link lost", "Released"} <= said, said
        page.wait_for_function("true", timeout=30000)  # awake again
        wait_state(console, lambda s: s["safety"] == "attended", 10, "the page beating again")
        wait_state(console, lambda s: s["sim_contact_force"] == 0.0, 60, "the lift the release began")
        forces = not_pressing_for(console, 3.0)
        st = console.state()
        assert max(forces) == 0.0 and st["mode"] == "free" and not st["consent"], (max(forces), st)
        # What the woken page says, once it shows the live state again: on a loaded machine its first
        # frames after the freeze come seconds late (seen: a state from mid-freeze 3 s after waking).
        page.wait_for_function("""() => document.querySelector('[data-testid=consent-notice]').textContent
            .includes('released while you were away')""", timeout=20000)
        tap_the_tool(page, console)  # a new touch
        wait_state(console, regulating, CONTACT_WAIT_S, "contact after the new touch")
        log = console.log_tail(400)
        assert "safety attended -> hold" in log and "contact withdrawn: released" in log
    finally:
        spectator_ctx.close()
        ctx.close()


def test_a_supervised_autonomous_run_over_a_real_link_finishes_with_no_contact_loss(browser, tmp_path):
    """--link-delay-ms 60 --link-jitter-ms 40 --link-loss 0.02 (both ways, the heartbeats too)."""
    task_file = tmp_path / "tasks.json"
    task_file.write_text(json.dumps({"tasks": [SHORT_TASK]}))
    link = [f"link.{d}_{k}={v}" for d in ("input", "output")
            for k, v in (("delay_ms", 60), ("jitter_ms", 40), ("loss", 0.02))]
    with launch_server(f"tasks.file={task_file}", f"tasks.results_dir={tmp_path / 'results'}",
                       f"record.dir={tmp_path / 'rec'}", *link) as console:
        ctx, page = open_page(browser, console)
        try:
            page.wait_for_function("document.querySelector('[data-testid=task-select]').options.length >= 4",
                                   timeout=20000)
            page.select_option("[data-testid=task-select]", "short")
            page.click("[data-testid=run-autonomous]")
            card = page.locator("[data-testid=result-card]")
            card.wait_for(state="visible", timeout=240000)
            record = get_json(console.url + "/api/trial", token=console.token)["result"]
            log = console.log_tail(2000)
        finally:
            ctx.close()
    holds = log.count("safety attended -> hold")
    assert record["finished"] and record["metrics"]["contact_losses"] == 0, (record["metrics"], holds)
    assert "-> released" not in log, log[-2000:]
    assert np.isfinite(record["metrics"]["coverage_pct"]) and record["metrics"]["coverage_pct"] > 90
