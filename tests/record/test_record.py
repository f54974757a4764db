"""MCAP recordings on a live console: a session and a trial round trip, and a SIGKILL mid-run."""

from __future__ import annotations

import asyncio
import base64
import json
import time
import urllib.request
from collections import Counter

import numpy as np
import pytest
from conftest import get_json, launch_server
from mcap.exceptions import McapError
from mcap.reader import make_reader

from touchteleop.client import connect
from touchteleop.config import Config, load_config
from touchteleop.record import CHANNELS, Recorder, export_csv, iter_messages
from touchteleop.record.recorder import quaternion_xyzw
from touchteleop.runtime import SNAPSHOT_EVERY_STEPS, Runtime

SNAPSHOT_PERIOD_S = SNAPSHOT_EVERY_STEPS * Config().sim.timestep_s
DRIVE_S = 2.0
POINTER_HZ = 30.0


def test_quaternion_rebuilds_the_rotation():
    rng = np.random.default_rng(0)
    for m in [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0]),
              *(np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(200))]:
        m = m * np.sign(np.linalg.det(m))
        x, y, z, w = quaternion_xyzw(m)
        rebuilt = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.allclose(rebuilt, m, atol=1e-5)


def test_a_full_queue_drops_and_counts_without_blocking_and_notes_get_through(tmp_path):
    cfg = load_config(None, [f"record.dir={tmp_path}", "record.queue_size=16"])
    rt = Runtime(cfg, headless=True)
    snap = rt.snapshot()
    recorder = Recorder(cfg.record, [f"j{i}" for i in range(7)], (cfg.camera.width, cfg.camera.height))
    name = recorder.start_session()
    burst = 5000
    t0 = time.perf_counter()
    for _ in range(burst):
        recorder.on_snapshot(snap)
    per_call_s = (time.perf_counter() - t0) / burst
    assert recorder.annotate("high-load event")
    recorder.stop_session()
    recorder.close()
    assert recorder.dropped > 0 and per_call_s < 1e-4
    messages = list(iter_messages(tmp_path / name))
    assert Counter(topic for topic, _, _ in messages)["/joint_state"] == burst - recorder.dropped
    notes = [m for topic, _, m in messages if topic == "/events" and m["kind"] == "annotation"]
    assert [(n["message"], n["after"]) for n in notes] == [("high-load event", "experimenter")]
    assert not recorder.annotate("nothing open")


def test_the_slots_events_open_log_and_close_a_trials_recording(tmp_path):
    """Headless: a trial's start opens its file, every change is logged, its end closes the file."""
    cfg = load_config(None, [f"record.dir={tmp_path}", f"tasks.results_dir={tmp_path / 'results'}"])
    rt = Runtime(cfg, headless=True)
    rt.step(4 * SNAPSHOT_EVERY_STEPS)
    trial = rt.trials.start("sinusoid", "touch", rt.tip_xy_m)["trial"]
    rt.step(2 * SNAPSHOT_EVERY_STEPS)
    (listed,) = rt.recorder.recordings()
    assert listed["recording"] and listed["name"].endswith(f"_sinusoid_C2_trial{trial['id']}.mcap")
    rt.trials.abort()
    rt.step(2 * SNAPSHOT_EVERY_STEPS)
    assert not rt.recorder.recordings()[0]["recording"]
    rt.stop()
    messages = list(iter_messages(tmp_path / listed["name"]))
    trial_events = [(m["before"], m["after"]) for topic, _, m in messages
                    if topic == "/events" and m["kind"] == "trial"]
    assert trial_events == [(None, "waiting"), ("waiting", "aborted")]
    summaries = [m["status"] for topic, _, m in messages if topic == "/trial/metrics"]
    assert summaries[0] == "waiting" and summaries[-1] == "aborted"


def post(server, path: str, body: dict | None = None) -> dict:
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(server.url + path, data=data, method="POST", headers={
        "Authorization": f"Bearer {server.token}", "Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=10) as r:
        return json.loads(r.read())


def wait_finished(server, names: list[str], timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        listing = {r["name"]: r for r in get_json(server.url + "/api/recordings", token=server.token)["recordings"]}
        if all(n in listing and not listing[n]["recording"] for n in names):
            return
        time.sleep(0.2)
    raise TimeoutError(f"recordings {names} not finished")


async def drive(server) -> tuple[int, int]:
    """Take control, draw a short stroke for DRIVE_S; returns (events sent, moves+downs)."""
    async with connect(server.ws_base, server.token) as client:
        await client.take_control()
        sent = 0
        steps = int(DRIVE_S * POINTER_HZ)
        for i in range(steps):
            await client.pointer("down" if i == 0 else "move", 0.5 + 0.1 * i / steps, 0.5)
            sent += 1
            await asyncio.sleep(1.0 / POINTER_HZ)
        await client.pointer("up", 0.6, 0.5)
        await asyncio.sleep(0.3)  # let the last inputs through the link before letting go
        return sent + 1, sent


def test_session_and_trial_round_trip(tmp_path):
    rec = tmp_path / "rec"
    with launch_server(f"record.dir={rec}", f"tasks.results_dir={tmp_path / 'results'}") as server:
        frames0 = server.frames_rendered()
        session = post(server, "/api/record/start")["name"]
        trial = post(server, "/api/trial/start", {"task": "sinusoid", "mode": "touch"})["trial"]
        pointer_events, mapped = asyncio.run(drive(server))
        post(server, "/api/trial/finish")
        time.sleep(0.5)
        assert post(server, "/api/record/stop")["name"] == session
        frames = server.frames_rendered() - frames0
        trial_file = f"sinusoid_{trial['condition']}_trial{trial['id']}.mcap"
        names = [r["name"] for r in get_json(server.url + "/api/recordings", token=server.token)["recordings"]]
        trial_name = next(n for n in names if n.endswith(trial_file))
        wait_finished(server, [session, trial_name])
        csv = urllib.request.urlopen(urllib.request.Request(
            f"{server.url}/api/recordings/{session}/csv?channel=/tool/wrench",
            headers={"Authorization": f"Bearer {server.token}"}), timeout=10).read().decode()

    path = rec / session
    with open(path, "rb") as fh:  # finished: summary and chunk index present
        summary = make_reader(fh).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 1
    recorded = set(CHANNELS) - {"/camera/image"}  # the default records the camera as H.264
    assert {c.topic for c in summary.channels.values()} == recorded
    messages = list(iter_messages(path))
    counts = Counter(topic for topic, _, _ in messages)
    assert set(counts) == recorded, counts

    joint = [m for topic, _, m in messages if topic == "/joint_state"]
    sim_span_s = joint[-1]["t_sim_s"] - joint[0]["t_sim_s"]
    assert len(joint) == pytest.approx(sim_span_s / SNAPSHOT_PERIOD_S + 1, rel=0.02)  # every snapshot, none dropped
    wall = [t for topic, t, _ in messages if topic == "/joint_state"]
    assert (wall[-1] - wall[0]) / 1e9 > DRIVE_S  # the whole session (its rate in wall time follows the RTF)
    for topic in ("/tool/pose", "/tool/wrench", "/state"):
        assert counts[topic] == counts["/joint_state"]
    joints = joint[0]["joints"]
    assert len(joints) == 7 and set(joints[0]) == {"name", "position", "velocity", "acceleration", "effort"}
    # the acceleration is the backward difference of the recorded velocities
    (a, b) = joint[len(joint) // 2 - 1: len(joint) // 2 + 1]
    for ja, jb in zip(a["joints"], b["joints"]):
        dt = b["t_sim_s"] - a["t_sim_s"]
        assert jb["acceleration"] == pytest.approx((jb["velocity"] - ja["velocity"]) / dt, abs=1e-3)

    # every frame from the first keyframe on (asked for when the file opened: a fraction of a second)
    assert counts["/camera/video"] == pytest.approx(frames, abs=max(10, 0.1 * frames))
    video = [m for topic, _, m in messages if topic == "/camera/video"]
    assert video[0]["format"] == "h264" and video[0]["key"]
    assert base64.b64decode(video[0]["data"])[:5] == b"\x00\x00\x00\x01\x67"  # Annex B, the SPS first

    assert counts["/input/raw"] == pointer_events
    assert counts["/input/mapped"] == mapped
    raw = next(m for topic, _, m in messages if topic == "/input/raw")
    assert raw["phase"] == "down" and raw["pixel"][0] == pytest.approx(raw["u"] * Config().camera.width)

    events = [m for topic, _, m in messages if topic == "/events"]
    trial_events = [e["after"] for e in events if e["kind"] == "trial"]
    assert trial_events[0] == "waiting" and trial_events[-1] == "finished"
    metrics = [m for topic, _, m in messages if topic == "/trial/metrics"]
    assert metrics[-1]["status"] == "finished" and metrics[-1]["task"] == "sinusoid"

    trial_counts = Counter(topic for topic, _, _ in iter_messages(rec / trial_name))
    assert 0 < trial_counts["/joint_state"] < counts["/joint_state"]
    assert trial_counts["/input/raw"] > 0 and trial_counts["/trial/metrics"] > 0

    header, *rows = csv.strip().splitlines()
    assert header.startswith("time_s,") and "normal_force_n" in header and len(rows) == counts["/tool/wrench"]
    written = export_csv(path, tmp_path / "csv")
    assert set(written) == set(CHANNELS) - {"/camera/image", "/camera/video"}


def test_recording_survives_sigkill(tmp_path):
    rec = tmp_path / "rec"
    with launch_server(f"record.dir={rec}") as server:
        name = post(server, "/api/record/start")["name"]
        time.sleep(3.0)
        killed_ns = time.time_ns()
        server.proc.kill()
        server.proc.wait()
    path = rec / name
    with open(path, "rb") as fh, pytest.raises(McapError):
        make_reader(fh).get_summary()  # no footer: the reader must scan linearly
    messages = list(iter_messages(path))
    counts = Counter(topic for topic, _, _ in messages)
    assert {"/joint_state", "/tool/pose", "/tool/wrench", "/state", "/events", "/camera/video"} <= set(counts)
    last_ns = max(t for _, t, _ in messages)
    assert (killed_ns - last_ns) / 1e9 < 1.5, "more than the last ~second was lost"
