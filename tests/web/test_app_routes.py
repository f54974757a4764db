"""The app factory in-process (no server, the runtime not started): routes, access and the error envelope."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from fastapi.testclient import TestClient

from touchteleop import protocol
from touchteleop.config import Config
from touchteleop.runtime import Runtime
from touchteleop.web import create_app
from touchteleop.web.access import Access
from touchteleop.web.messages import MessageHandlers
from touchteleop.web.session import Client

TOKEN = "routes-token-0123456789"


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("routes")
    cfg = Config.model_validate({"server": {"token": TOKEN, "spectators_without_token": True},
                                 "study": {"db": str(tmp / "study.db")}, "record": {"dir": str(tmp / "rec")},
                                 "tasks": {"results_dir": str(tmp / "results")}})
    app = create_app(cfg, Runtime(cfg, headless=True))  # no lifespan: nothing is started, the routes still answer
    yield TestClient(app, headers={"Authorization": f"Bearer {TOKEN}"}), TestClient(app), app


def envelope(response) -> tuple[int, str]:
    body = response.json()
    extra = {"fields"} if body.get("error") == "invalid_request" else set()  # where validation failed
    assert set(body) == {"error", "message"} | extra and body["message"], body
    return response.status_code, body["error"]


def test_every_refusal_is_one_envelope(client):
    full, spectator, _ = client
    assert envelope(full.get("/api/nothing-here")) == (404, "not_found")
    assert envelope(full.get("/static/../server/config.py")) == (404, "not_found")
    assert envelope(full.post("/api/trial/start", json={"task": "x" * 41, "mode": "touch"})) == (422, "invalid_request")
    assert envelope(full.post("/api/trial/start", json={"task": "sinusoid", "mode": "flying"})) == (409, "unknown_mode")
    assert envelope(full.post("/api/trial/jump")) == (404, "not_found")
    assert envelope(full.post("/api/record/rewind")) == (404, "not_found")
    assert envelope(full.get("/api/recordings/none.mcap/timeline")) == (404, "not_found")
    assert envelope(full.get("/api/study/sessions/999")) == (404, "no_session")
    for path in ("/api/rearm", "/api/trial/abort", "/api/record/start", "/api/study/participants"):
        assert envelope(spectator.post(path, json={"participant_id": "p1"})) == (403, "read_only"), path


def test_reads_answer_and_a_spectator_may_press_the_estop(client):
    full, spectator, app = client
    state = full.get("/api/state").json()
    assert state["operator"] is False and state["safety"] == "released"
    assert full.get("/api/config").json()["protocol"] == protocol.PROTOCOL_VERSION
    assert spectator.post("/api/estop").json() == {"ok": True, "safety": "estop"}
    assert app.state.runtime.supervisor.estopped


def test_only_the_operators_lease_rearms_over_rest(client):
    """The token is every browser's: a REST re-arm must also show the lease the operator's
    connection alone was given with control."""
    full, _, app = client
    ctx, supervisor = app.state.web, app.state.runtime.supervisor
    supervisor.estop("test")
    assert envelope(full.post("/api/rearm")) == (403, "not_operator")  # the token alone: nobody holds control
    ctx.operator.join(Client("op", "key-op-0000", Access.FULL, "op"))
    ctx.operator.join(Client("other", "key-other-0000", Access.FULL, "other"))
    ctx.operator.take("op")
    lease = ctx.session.lease
    assert envelope(full.post("/api/rearm")) == (403, "not_operator")
    assert envelope(full.post("/api/rearm", headers={"X-Operator-Lease": "guess" + lease[5:]})) == (403, "not_operator")
    assert supervisor.estopped
    assert full.post("/api/rearm", headers={"X-Operator-Lease": lease}).json() == {"ok": True}
    assert not supervisor.estopped and not supervisor.contact_allowed  # re-armed: still not pressing
    ctx.operator.handover("op", "other")
    supervisor.estop("test")
    assert envelope(full.post("/api/rearm", headers={"X-Operator-Lease": lease})) == (403, "not_operator")  # old lease
    assert full.post("/api/rearm", headers={"X-Operator-Lease": ctx.session.lease}).json() == {"ok": True}


def test_the_dispatch_table_handles_every_client_message_type():
    cfg = Config()
    handlers = MessageHandlers(SimpleNamespace(cfg=cfg, rng=None))
    assert set(handlers.table) == set(protocol.CLIENT_TYPES)
    assert handlers.DRIVING <= set(protocol.CLIENT_TYPES)
