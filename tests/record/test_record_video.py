"""A recording with H.264: every frame from a keyframe on, readable with the mcap reader and a
plain H.264 decoder, and replayed by the console's frames API as the pictures the video holds."""

from __future__ import annotations

import asyncio
import base64

import av
import cv2
import numpy as np
from browser import wait_idle
from conftest import get_json, launch_server
from mcap.reader import make_reader
from test_record import drive, post, wait_finished
from test_replay import fetch

from touchteleop.record import iter_messages

MIN_VIDEO = 6  # video frames the recording holds at least, so the drag shows between its first and last
KEY_LAG = 3  # frames rendered after a recording opens before its keyframe (the encoder process lags; 1 measured)
IDLE_S = 0.5  # simulated time recorded after the drag


def test_h264_recording_decodes_and_replays(tmp_path):
    rec = tmp_path / "rec"
    with launch_server(f"record.dir={rec}", f"tasks.results_dir={tmp_path / 'results'}") as server:
        frames0 = server.frames_rendered()
        name = post(server, "/api/record/start")["name"]
        asyncio.run(drive(server))
        wait_idle(server, IDLE_S, frames0 + KEY_LAG + MIN_VIDEO)
        post(server, "/api/record/stop")
        wait_finished(server, [name])
        path = rec / name
        with open(path, "rb") as fh:
            summary = make_reader(fh).get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics["/camera/video"] == "foxglove.CompressedVideo" and "/camera/image" not in topics

        video = [m for _, _, m in iter_messages(path, ["/camera/video"])]
        assert len(video) >= MIN_VIDEO and video[0]["key"]
        decoder = av.CodecContext.create("h264", "r")
        decoder.thread_type = "SLICE"
        pictures = []
        for m in video:
            out = decoder.decode(av.Packet(base64.b64decode(m["data"])))
            assert len(out) == 1, f"frame {m['frame']} did not decode"
            pictures.append(out[0].to_ndarray(format="rgb24"))
        assert np.abs(pictures[-1].astype(int) - pictures[0].astype(int)).mean() > 0.05, "the drag shows"

        timeline = get_json(f"{server.url}/api/recordings/{name}/timeline", token=server.token)
        assert len(timeline["frames"]) == len(video) and all(f["image"] for f in timeline["frames"])
        last = len(video) - 1
        for k in (0, last // 2, last // 2 + 1, last, 3):  # forward, on by one, then back again
            status, body = fetch(server, f"/api/recordings/{name}/frames/{k}")
            assert status == 200 and body[:2] == b"\xff\xd8", (k, status)
            served = cv2.imdecode(np.frombuffer(body, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
            diff = np.abs(served.astype(int) - pictures[k].astype(int)).mean()
            assert diff < 3.0, f"frame {k}: served picture differs from the decoded one by {diff:.1f}"
        assert fetch(server, f"/api/recordings/{name}/frames/{len(video)}")[0] == 404
