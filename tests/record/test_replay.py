"""Replay in the console: the timeline and frames API, and the player in headless Chromium.

One live session is recorded while a finger drags (module fixture); the tests then replay it:
the API serves every recorded frame byte for byte, also from a file cut short as by a kill;
the page shows the recorded frame and its state when scrubbed, keeps it while live frames
arrive, plays at the chosen speed, and goes back to live.
"""

from __future__ import annotations

import asyncio
import base64
import json
import shutil
import time
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest
from browser import wait_idle
from conftest import get_json, launch_server
from test_record import drive, post, wait_finished

from touchteleop.record import iter_messages
from touchteleop.record.replay import build_timeline, read_frame

FRAME_PERIOD_S = 1 / 30
SAME_FRAME_MAX_DIFF = 4.0  # mean |diff| of 8-bit pixels: a JPEG decoded by two decoders, rescaled
TIMEOUT_MS = 20_000
IDLE_S = 2.0  # simulated time recorded after the drag, so the recording is long enough to time its playback
MIN_FRAMES = 30  # frames the recording holds at least, so scrubbing has somewhere to go


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A live server and one finished session recording of a finger drag."""
    tmp = tmp_path_factory.mktemp("replay")
    # JPEG, so the API's frames can be checked byte for byte (test_record_video: H.264 replay)
    with launch_server(f"record.dir={tmp / 'rec'}", f"tasks.results_dir={tmp / 'results'}",
                       "record.video_codec=jpeg") as server:
        frames0 = server.frames_rendered()
        name = post(server, "/api/record/start")["name"]
        asyncio.run(drive(server))
        wait_idle(server, IDLE_S, frames0 + MIN_FRAMES + 1)
        post(server, "/api/record/stop")
        wait_finished(server, [name])
        yield server, tmp / "rec" / name


def server_state(recorded) -> dict:
    server, _ = recorded
    return server.state()


def recorded_images(path) -> list[tuple[float, bytes]]:
    """(sim time, JPEG) of every recorded frame, read with the mcap library (independent of replay)."""
    images = [(m["t_sim_s"], base64.b64decode(m["data"])) for topic, _, m in iter_messages(path, ["/camera/image"])]
    return sorted(images, key=lambda x: x[0])


def fetch(server, path: str) -> tuple[int, bytes]:
    req = urllib.request.Request(server.url + path, headers={"Authorization": f"Bearer {server.token}"})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read()


def test_timeline_lists_every_frame_and_the_api_serves_each_byte_for_byte(recorded):
    server, path = recorded
    images = recorded_images(path)
    timeline = get_json(f"{server.url}/api/recordings/{path.name}/timeline", token=server.token)
    frames = timeline["frames"]
    assert len(frames) == len(images) > MIN_FRAMES
    assert [f["t"] for f in frames] == [t for t, _ in images]
    assert all(f["image"] for f in frames)
    for k in (0, len(frames) // 2, len(frames) - 1):
        status, body = fetch(server, f"/api/recordings/{path.name}/frames/{k}")
        assert status == 200 and body == images[k][1]
    # each frame carries the state recorded at its sim time, and the finger while it was down
    snaps = {m["t_sim_s"]: m for topic, _, m in iter_messages(path, ["/tool/wrench"])}
    first_state_t = min(snaps)
    for f in frames[::10]:
        assert f["state"]["normal_force"] == snaps[f["state"]["t"]]["normal_force_n"]
        if f["t"] >= first_state_t:  # the last state at or before the frame (5 ms apart)
            assert 0 <= f["t"] - f["state"]["t"] < 0.006
        else:  # rendered before the recording's first state: that one
            assert f["state"]["t"] == first_state_t
    assert any(f["finger"] is not None for f in frames) and frames[-1]["finger"] is None
    assert {"/tool/wrench", "/joint_state", "/input/raw"} <= set(timeline["channels"])
    assert timeline["view"]["camera"]["width"] == server.config()["camera"]["width"]
    assert any(e["kind"] == "record" for e in timeline["events"])


def test_bad_replay_requests_get_clear_errors(recorded):
    server, path = recorded
    n = len(get_json(f"{server.url}/api/recordings/{path.name}/timeline", token=server.token)["frames"])
    assert fetch(server, f"/api/recordings/{path.name}/frames/{n}")[0] == 404
    assert json.loads(fetch(server, f"/api/recordings/{path.name}/frames/-1")[1])["error"] == "no_frame"
    assert fetch(server, f"/api/recordings/{path.name}/frames/x")[0] == 422
    for name in ("missing.mcap", "..%2F..%2Fetc%2Fpasswd", "notes.txt"):
        assert fetch(server, f"/api/recordings/{name}/timeline")[0] == 404
    assert get_json(server.url + "/healthz")["ok"]


def test_a_file_cut_short_replays_up_to_its_last_chunk(recorded, tmp_path):
    _, path = recorded
    images = recorded_images(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2 + 777])  # no footer, no summary, a torn chunk at the end
    timeline = build_timeline(cut, FRAME_PERIOD_S)
    assert 0 < len(timeline.frames) < len(images)
    for k in (0, len(timeline.frames) - 1):
        assert read_frame(cut, timeline.refs[k]) == images[k][1]


def canvas_image(page) -> np.ndarray:
    url = page.evaluate("document.getElementById('frame').toDataURL('image/png')")
    png = base64.b64decode(url.split(",", 1)[1])
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR).astype(np.float32)


def jpeg_image(jpeg: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).astype(np.float32)


def scrub_to(page, t: float) -> None:
    page.evaluate("""(t) => {
        const s = document.getElementById('replay-scrub');
        s.value = t;
        s.dispatchEvent(new Event('input'));
        s.dispatchEvent(new Event('change'));
    }""", t)


@pytest.fixture()
def page(browser, recorded):
    server, path = recorded
    ctx = browser.new_context(viewport={"width": 1024, "height": 768})
    pg = ctx.new_page()
    pg.goto(f"{server.page_url}&replay={path.name}")
    pg.wait_for_selector("body[data-replay]", timeout=TIMEOUT_MS)
    yield pg
    ctx.close()


def test_replay_shows_the_recorded_frame_and_state_when_scrubbed(page, recorded):
    _, path = recorded
    images = recorded_images(path)
    timeline = build_timeline(path, FRAME_PERIOD_S)
    page.click("[data-testid=replay-play]")  # it plays on opening: pause
    assert page.get_attribute("[data-testid=replay-play]", "aria-label") == "play"
    assert page.is_visible("[data-testid=replay-badge]") and not page.is_visible("[data-testid=trial-start]")
    moved = [k for k, f in enumerate(timeline.frames) if f["finger"] is not None]
    for k in (moved[len(moved) // 2], len(images) - 1, moved[0]):  # forward, then back in time
        k = max(j for j, (t, _) in enumerate(images) if t == images[k][0])  # two frames of one state: the last
        scrub_to(page, images[k][0])
        page.wait_for_function(f"document.getElementById('view').dataset.replayFrame === '{k}'", timeout=TIMEOUT_MS)
        shown = canvas_image(page)
        diffs = {j: float(np.abs(shown - jpeg_image(images[j][1])).mean()) for j in (0, k, len(images) - 1)}
        assert diffs[k] < SAME_FRAME_MAX_DIFF, diffs
        assert diffs[k] == min(diffs.values()), diffs
        force = timeline.frames[k]["state"]["normal_force"]
        near = {j: f["state"]["normal_force"] for j, f in enumerate(timeline.frames) if abs(j - k) <= 2}
        # the panel shows the recording (a miss names the frame and its neighbours' forces)...
        assert page.text_content("#hud-force") == f"{max(0.0, force):.1f} N", (k, near)
        assert page.is_visible("[data-testid=hud-replayed]")  # ...marked as replayed
    # the bar stays live: the live robot is released (nobody drives), whatever the recording did
    recorded_modes = {f["state"]["mode"] for f in timeline.frames}
    assert "contact" in recorded_modes or "approach" in recorded_modes, recorded_modes
    live_force = server_state(recorded)["normal_force"]
    page.wait_for_function("document.querySelector('[data-testid=mode]').dataset.phase === 'off the surface'",
                           timeout=TIMEOUT_MS)
    assert abs(float(page.text_content("#force-text")) - max(0.0, live_force)) < 0.3
    time.sleep(1.0)  # live frames keep arriving: the paused replay must not be painted over
    assert float(np.abs(canvas_image(page) - jpeg_image(images[k][1])).mean()) < SAME_FRAME_MAX_DIFF
    assert page.get_attribute("[data-testid=view]", "data-replay-frame") == str(k)


def test_replay_plays_at_the_chosen_speed_and_goes_back_to_live(page, recorded):
    server, _ = recorded
    page.select_option("[data-testid=replay-speed]", "4")
    duration, elapsed = page.evaluate("""async () => {
        const s = document.getElementById('replay-scrub');
        const play = document.getElementById('replay-play');
        if (play.getAttribute('aria-label') === 'pause') play.click();
        s.value = s.min;
        s.dispatchEvent(new Event('input'));
        s.dispatchEvent(new Event('change'));
        const w0 = performance.now();
        play.click();
        while (play.getAttribute('aria-label') !== 'play') await new Promise((r) => setTimeout(r, 10));
        return [Number(s.max) - Number(s.min), (performance.now() - w0) / 1000];
    }""")  # from the start until it stops at the end, on the page's own clock
    assert duration > IDLE_S
    assert duration / 4 * 0.9 < elapsed < duration / 2, (duration, elapsed)
    page.click("[data-testid=replay-live]")
    assert page.get_attribute("body", "data-replay") is None
    shown = int(page.get_attribute("[data-testid=view]", "data-frames-shown") or 0)
    page.wait_for_function(f"Number(document.getElementById('view').dataset.framesShown) > {shown + 5}",
                           timeout=TIMEOUT_MS)
    assert page.is_visible("[data-testid=trial-start]")
    assert get_json(server.url + "/healthz")["ok"]


def test_the_replay_button_opens_the_newest_recording_and_exports_csv(browser, recorded, tmp_path):
    server, path = recorded
    ctx = browser.new_context(viewport={"width": 1024, "height": 768}, accept_downloads=True)
    page = ctx.new_page()
    page.goto(server.page_url)
    page.wait_for_selector("[data-testid=connection]:has-text('connected')", timeout=TIMEOUT_MS)
    page.click("[data-testid=replay-open]")
    page.wait_for_selector("body[data-replay]", timeout=TIMEOUT_MS)
    assert page.input_value("[data-testid=replay-pick]") == path.name
    with page.expect_download() as download:
        page.select_option("[data-testid=replay-csv]", "/tool/wrench")
    target = tmp_path / download.value.suggested_filename
    download.value.save_as(target)
    header, *rows = target.read_text().strip().splitlines()
    assert target.name == f"{path.stem}_tool_wrench.csv" and "normal_force_n" in header
    assert len(rows) == sum(1 for topic, _, _ in iter_messages(path, ["/tool/wrench"]))
    ctx.close()
    shutil.rmtree(tmp_path, ignore_errors=True)


def test_the_operator_cannot_open_a_replay_in_the_middle_of_a_trial(browser, recorded):
    """Opening a replay releases control, so it waits for the operator's own trial to end
    (this test runs last: its trial leaves a newer recording)."""
    server, _ = recorded
    ctx = browser.new_context(viewport={"width": 1024, "height": 768})
    page = ctx.new_page()
    page.goto(server.page_url)
    page.wait_for_selector("[data-testid=take-control]:not([hidden])", timeout=TIMEOUT_MS)
    page.click("[data-testid=take-control]")
    page.wait_for_selector("[data-testid=role]:has-text('you have control')", timeout=TIMEOUT_MS)
    page.click("[data-testid=trial-start]")
    page.wait_for_selector("[data-testid=trial-abort]:not([hidden])", timeout=TIMEOUT_MS)
    page.click("[data-testid=replay-open]")
    page.wait_for_selector("#toast.show:has-text('Finish or abort the trial')", timeout=TIMEOUT_MS)
    assert page.get_attribute("body", "data-replay") is None
    assert page.text_content("[data-testid=role]") == "you have control"
    page.click("[data-testid=trial-abort]")
    page.wait_for_selector("[data-testid=trial-start]:not([hidden])", timeout=TIMEOUT_MS)
    page.click("[data-testid=replay-open]")  # it says so before it releases control...
    dialog = page.get_by_test_id("confirm-dialog")
    dialog.wait_for(state="visible", timeout=TIMEOUT_MS)
    assert "releases your control" in dialog.inner_text()
    page.get_by_test_id("confirm-no").click()  # ...and no means no
    time.sleep(0.5)
    assert page.get_attribute("body", "data-replay") is None
    assert page.text_content("[data-testid=role]") == "you have control"
    page.click("[data-testid=replay-open]")
    page.get_by_test_id("confirm-yes").click()
    page.wait_for_selector("body[data-replay]", timeout=TIMEOUT_MS)
    page.wait_for_selector("[data-testid=role]:not(:has-text('you have control'))", timeout=TIMEOUT_MS)
    ctx.close()
