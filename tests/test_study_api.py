"""The study router in-process: enrolment and plan, linking the console's last trial and its recording, weighted TLX."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from fastapi import FastAPI, Request
from fastapi.testclient import TestClient

from touchteleop.access import Access
from touchteleop.config import Config
from touchteleop.study.api import router
from touchteleop.study.design import plan_order
from touchteleop.study.tlx import PAIRS, SUBSCALES


class FakeTrials:
    """What the router reads of the runtime's trial slot."""

    def __init__(self) -> None:
        self.last_result: dict | None = None
        self.last_file: str | None = None
        self.live: dict | None = None

    def describe(self) -> dict:
        return {"trial": self.live, "result": self.last_result, "file": self.last_file}


@pytest.fixture
def client(tmp_path):
    cfg = Config.model_validate({"study": {"db": str(tmp_path / "s.db")}, "record": {"dir": str(tmp_path / "rec")}})
    runtime = SimpleNamespace(cfg=cfg, trials=FakeTrials(), recorder=SimpleNamespace(recordings=list))
    app = FastAPI()
    app.state.runtime = runtime
    app.include_router(router)

    @app.middleware("http")
    async def full(request: Request, call_next):
        request.state.access = Access.FULL if request.headers.get("x-full") else Access.SPECTATOR
        return await call_next(request)

    with TestClient(app, headers={"x-full": "1"}) as c:
        c.runtime = runtime
        yield c


def test_enrol_link_trial_and_recording(client, tmp_path) -> None:
    study = client.runtime.cfg.study
    detail = client.post("/api/study/participants", json={"participant_id": "A1"}).json()
    plan = [(s["condition"], s["task"]) for s in detail["progress"]]
    assert plan == plan_order(0, study.conditions, study.tasks, study.design, study.seed)
    assert client.post("/api/study/participants", json={"participant_id": "A1"}).status_code == 409
    assert client.post("/api/study/participants", json={"participant_id": "no names!"}).status_code == 422
    assert (
        client.post("/api/study/participants", json={"participant_id": "B"}, headers={"x-full": ""}).status_code == 403
    )
    sid = detail["session"]["id"]
    assert client.post(f"/api/study/sessions/{sid}/trials", json={"position": 0}).status_code == 409  # none yet

    condition, task = plan[0]
    trials = client.runtime.trials
    trials.last_result = {
        "condition": "C3" if condition != "C3" else "C1",
        "task": task,
        "finished": True,
        "metrics": {},
    }
    assert client.post(f"/api/study/sessions/{sid}/trials", json={"position": 0}).status_code == 409  # other step
    trials.last_result = {
        "condition": condition,
        "task": task,
        "finished": True,
        "metrics": {"completion_s": 42.0},
    }
    trials.last_file = "results/x.json"
    trials.live = {"id": 3}
    client.runtime.recorder.recordings = lambda: [
        {"name": f"20260101-000002-000_{task}_{condition}_trial3.mcap"},
        {"name": f"20260101-000001-000_{task}_{condition}_trial13.mcap"},
    ]
    out = client.post(f"/api/study/sessions/{sid}/trials", json={"position": 0}).json()
    step = out["progress"][0]
    assert step["trial_id"] == out["trial_id"] and step["finished"]
    assert step["recording"] == str(tmp_path / "rec" / f"20260101-000002-000_{task}_{condition}_trial3.mcap")
    assert client.get("/api/study").json()["sessions"][0]["done"] == 1


def test_weighted_tlx_and_annotations(client) -> None:
    sid = client.post("/api/study/participants", json={"participant_id": "W"}).json()["session"]["id"]
    scores = dict(zip(SUBSCALES, [80, 10, 50, 40, 60, 30], strict=True))
    choices = [a for a, _ in PAIRS]  # the first of each pair: weights 5, 4, 3, 2, 1, 0
    row = client.post(
        f"/api/study/sessions/{sid}/tlx", json={"condition": "C2", "scores": scores, "choices": choices}
    ).json()
    weights = dict(zip(SUBSCALES, [5, 4, 3, 2, 1, 0], strict=True))
    assert row["weights"] == weights and row["raw"] == pytest.approx(45.0)
    assert row["weighted"] == pytest.approx(sum(scores[k] * weights[k] for k in SUBSCALES) / 15)
    assert client.post(f"/api/study/sessions/{sid}/tlx", json={"condition": "C9", "scores": scores}).status_code == 422
    assert (
        client.post(
            f"/api/study/sessions/{sid}/tlx",
            json={"condition": "C2", "scores": scores, "choices": choices[:3]},
        ).status_code
        == 422
    )
    notes: list[tuple[str, str]] = []
    client.runtime.recorder.annotate = lambda text, source: notes.append((text, source)) or True
    note = client.post(f"/api/study/sessions/{sid}/annotations", json={"text": "high-load event"}).json()
    assert note.pop("in_recording") and notes == [("high-load event", "study:W")]
    assert client.get(f"/api/study/sessions/{sid}").json()["annotations"] == [note]
    assert client.get("/api/study/sessions/999").status_code == 404
