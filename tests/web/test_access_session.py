"""Access token, one operator at a time, reload reclaim, e-stop, deadman timing."""

from __future__ import annotations

import asyncio
import json
import time
import urllib.error
import urllib.request

import pytest
import websockets
from conftest import get_json, launch_server

from touchteleop.client import connect


def run(coro):
    return asyncio.run(coro)


def http_status(url: str, headers: dict | None = None) -> int:
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=5) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code


def test_no_token_is_refused_everywhere_but_healthz(server):
    assert http_status(server.url + "/api/state") == 401
    assert http_status(server.url + "/api/config") == 401
    assert http_status(server.url + "/metrics") == 401
    assert http_status(server.url + "/") == 401
    assert http_status(server.url + "/api/state", {"Authorization": "Bearer wrong"}) == 401
    assert http_status(server.url + "/healthz") == 200
    assert http_status(server.url + "/api/state", {"Authorization": f"Bearer {server.token}"}) == 200

    async def ws_without_token():
        async with websockets.connect(server.ws_base) as ws:
            msg = json.loads(await ws.recv())
            assert msg["type"] == "error" and msg["code"] == "unauthorized"
            with pytest.raises(websockets.ConnectionClosed) as closed:
                await ws.recv()
            assert closed.value.rcvd.code == 4401

    run(ws_without_token())


def test_page_token_moves_into_a_cookie(server):
    class NoRedirect(urllib.request.HTTPRedirectHandler):
        def redirect_request(self, *args, **kwargs):
            return None

    opener = urllib.request.build_opener(NoRedirect)
    with pytest.raises(urllib.error.HTTPError) as resp:
        opener.open(server.page_url, timeout=5)
    assert resp.value.code == 303 and resp.value.headers["Location"] == "/"
    cookie = resp.value.headers["Set-Cookie"]
    assert server.token in cookie and "HttpOnly" in cookie
    page = urllib.request.Request(server.url + "/", headers={"Cookie": cookie.split(";")[0]})
    with urllib.request.urlopen(page, timeout=5) as r:
        assert b'data-testid="view"' in r.read()


def test_bad_origin_is_refused(server):
    async def go():
        async with websockets.connect(server.ws_url, origin="http://evil.example") as ws:
            msg = json.loads(await ws.recv())
            assert msg["code"] == "bad_origin"

    run(go())


def test_metrics_are_prometheus_text(server):
    req = urllib.request.Request(server.url + "/metrics", headers={"Authorization": f"Bearer {server.token}"})
    text = urllib.request.urlopen(req, timeout=5).read().decode()
    for name in ("touchteleop_frames_sent_total", "touchteleop_real_time_factor", "touchteleop_clients",
                 "touchteleop_refusals_total", "touchteleop_input_to_frame_seconds_bucket", "touchteleop_mode"):
        assert name in text


def test_spectator_cannot_move_and_second_operator_waits_for_handover(server):
    async def go():
        async with connect(server.ws_base, server.token) as a, connect(server.ws_base, server.token) as b:
            await a.take_control()
            await b.wait_for(lambda: b.session.get("operator") is not None, 5)
            assert b.role == "spectator"
            before = server.state()["target"]
            await b.pointer("down", 0.5, 0.5)
            await b.wait_for(lambda: any(e["code"] == "not_operator" for e in b.errors), 5)
            await b.send(type="control", action="take")
            await b.wait_for(lambda: any(e["code"] == "control_held" for e in b.errors), 5)
            assert server.state()["target"] == before
            await a.send(type="control", action="handover", to=b.hello["client_id"])
            await b.wait_for(lambda: b.role == "operator", 5)
            assert a.role == "spectator"

    run(go())


def test_reload_reclaims_control(server):
    key = "browser-key-reload-1234"

    async def go():
        async with connect(server.ws_base, server.token, client_key=key) as a:
            await a.take_control()
        async with connect(server.ws_base, server.token, client_key=key) as again:
            await again.wait_for(lambda: again.role == "operator", 5)
        async with connect(server.ws_base, server.token, client_key="another-browser-5678") as other:
            await other.wait_for(lambda: bool(other.session), 5)
            assert other.role == "spectator"

    run(go())


def test_tokenless_spectators_only_watch_when_allowed():
    with launch_server("server.spectators_without_token=true") as srv:
        async def go():
            async with connect(srv.ws_base, None) as viewer:
                await viewer.next_frame(10)
                await viewer.wait_for(lambda: bool(viewer.session), 5)
                assert viewer.role == "viewer"
                await viewer.send(type="control", action="take")
                await viewer.wait_for(lambda: any(e["code"] == "read_only" for e in viewer.errors), 5)

        run(go())


def test_estop_from_a_spectator_needs_the_operators_rearm(server):
    async def go():
        async with connect(server.ws_base, server.token) as op, connect(server.ws_base, server.token) as spec:
            await op.take_control()
            await spec.wait_for(lambda: spec.session.get("operator") is not None, 5)
            await spec.send(type="estop")
            await op.wait_for(lambda: op.session.get("estop") is True, 5)
            await asyncio.sleep(0.1)
            assert server.state()["safety"] == "estop"
            await op.pointer("down", 0.5, 0.5)
            await op.wait_for(lambda: any(e["code"] == "estop_active" for e in op.errors), 5)
            await spec.send(type="rearm")
            await spec.wait_for(lambda: any(e["code"] == "not_operator" for e in spec.errors), 5)
            assert server.state()["safety"] == "estop"
            await op.send(type="rearm")
            await op.wait_for(lambda: op.session.get("estop") is False, 5)
            await asyncio.sleep(0.1)
            assert server.state()["safety"] == "attended"

    run(go())


def rearm_over_rest(server, lease: str | None) -> tuple[int, dict]:
    headers = {"Authorization": f"Bearer {server.token}"} | ({"X-Operator-Lease": lease} if lease else {})
    req = urllib.request.Request(server.url + "/api/rearm", method="POST", headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_estop_api_and_a_rest_rearm_only_from_the_client_holding_control(server):
    async def go():
        async with connect(server.ws_base, server.token) as op, connect(server.ws_base, server.token) as other:
            await op.take_control()
            await other.wait_for(lambda: other.session.get("operator") is not None, 5)
            assert op.lease and other.lease is None  # the lease goes to the operator's connection alone
            assert server.post("/api/estop")["safety"] == "estop"
            await asyncio.sleep(0.1)
            assert server.state()["safety"] == "estop"
            status, body = rearm_over_rest(server, None)  # the token alone: any browser that has it
            assert status == 403 and body["error"] == "not_operator"
            status, _ = rearm_over_rest(server, "x" * 32)
            assert status == 403
            await asyncio.sleep(0.1)
            assert server.state()["safety"] == "estop"
            assert rearm_over_rest(server, op.lease) == (200, {"ok": True})
            await op.wait_for(lambda: op.session.get("estop") is False, 5)
            await asyncio.sleep(0.1)
            assert server.state()["safety"] != "estop"

    run(go())


def test_deadman_holds_then_releases_on_silence(server):
    """Heartbeats stop (socket killed): the reference holds at once, released after the timer."""
    cfg_release_s = 2.0  # SafetyConfig.unattended_release_s default

    async def go():
        async with connect(server.ws_base, server.token) as op:
            await op.take_control()
            await asyncio.sleep(0.3)
            assert server.state()["safety"] == "attended"
            # a finger held still keeps the reference
            ee = server.state()["ee"]
            u, v = 0.5, 0.5
            from browser import ImageCamera

            u, v = ImageCamera(op.config["camera"]).project(ee)
            await op.pointer("down", u, v)
            await asyncio.sleep(0.2)
            held = server.state()["target"]
            await asyncio.sleep(1.0)
            st = server.state()
            assert st["target"] == held and st["safety"] == "attended"
        t_closed = time.monotonic()
        await asyncio.sleep(0.1)
        assert server.state()["safety"] == "hold"
        while server.state()["safety"] != "released":
            assert time.monotonic() - t_closed < cfg_release_s + 1.0
            await asyncio.sleep(0.05)
        assert time.monotonic() - t_closed >= cfg_release_s - 0.2

    run(go())


def test_health_is_open_and_reports_clients(server):
    health = get_json(server.url + "/healthz")
    assert health["ok"] and health["frames"] > 0


def test_socket_killed_mid_contact_releases_the_force_and_lifts(server):
    """Operator in contact, then the socket dies: hold, then the force ramps off and the tool lifts."""
    from touchteleop.config import Config

    cfg = Config()
    z_surface = server.config()["surface"]["height_m"]
    unload_s = (cfg.controller.hover_height_m + 0.01) / cfg.controller.contact.lift_speed_m_s
    release_by_s = cfg.safety.heartbeat_timeout_s + cfg.safety.unattended_release_s + unload_s + 0.5

    async def go():
        async with connect(server.ws_base, server.token) as op:
            await op.take_control()
            await op.press()  # "Resume contact": taking control alone does not press
            deadline = time.monotonic() + 30
            while server.state()["sim_contact_force"] < 0.8 * cfg.controller.force.target_n:
                assert time.monotonic() < deadline, "never reached contact"
                await asyncio.sleep(0.1)
        t_closed = time.monotonic()
        pressed_while_holding = []
        while time.monotonic() - t_closed < release_by_s:
            st = server.state()
            if st["safety"] == "hold":
                pressed_while_holding.append(st["sim_contact_force"])
            if st["safety"] == "released" and st["sim_contact_force"] < 0.5 and st["ee"][2] > z_surface + 0.005:
                break
            await asyncio.sleep(0.05)
        else:
            raise AssertionError(f"still pressing {st['sim_contact_force']:.2f} N at z={st['ee'][2]:.4f} "
                                 f"{release_by_s:.1f} s after the socket closed")
        assert pressed_while_holding and min(pressed_while_holding) > 0.5  # hold means stay in contact

    run(go())


def test_tls_serves_https(tmp_path):
    """The documented self-signed certificate recipe, then https and wss on it."""
    import shutil
    import ssl
    import subprocess

    openssl = shutil.which("openssl")
    assert openssl, "openssl is needed for the TLS recipe"
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run([openssl, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(cert),
                    "-days", "1", "-subj", "/CN=touchteleop", "-addext", "subjectAltName=IP:127.0.0.1"],
                   check=True, capture_output=True)
    with launch_server(f"server.certfile={cert}", f"server.keyfile={key}", scheme="https") as srv:
        ctx = ssl.create_default_context(cafile=str(cert))
        with urllib.request.urlopen(srv.url + "/healthz", context=ctx, timeout=5) as r:
            assert json.loads(r.read())["ok"]

        async def wss():
            async with websockets.connect(srv.ws_url, ssl=ctx) as ws:
                assert json.loads(await ws.recv())["type"] == "hello"

        run(wss())


def test_a_trial_started_right_after_a_rearm_is_not_ended_by_the_old_estop():
    """The runtime samples the safety mode every few ticks; a re-arm between two samples must
    not let the stale e-stop end a trial started at once (headless: the ticks are exact)."""
    from touchteleop.config import load_config
    from touchteleop.runtime import SNAPSHOT_EVERY_STEPS, Runtime

    rt = Runtime(load_config(None, ["record.trials=false"]), headless=True)
    rt.supervisor.operator_seen(time.monotonic() + 3600.0)  # attended throughout
    rt.step(10 * SNAPSHOT_EVERY_STEPS)
    rt.supervisor.estop("test")
    rt.step(2 * SNAPSHOT_EVERY_STEPS + 1)  # the e-stop is sampled; the next sample is ticks away
    rt.supervisor.rearm()
    rt.trials.start("sinusoid", "touch", rt.tip_xy_m)
    rt.step(SNAPSHOT_EVERY_STEPS - 2)
    assert rt.trials.describe()["trial"]["status"] == "waiting"
    rt.supervisor.estop("test")  # a real one still ends it
    rt.step(2 * SNAPSHOT_EVERY_STEPS)
    assert rt.trials.describe()["trial"]["status"] == "estop"


def test_a_stick_asks_to_press_only_when_it_leaves_the_centre(server):
    """A deflection from the centre is an explicit act; a stick still held after the ask was
    withdrawn (an e-stop and a re-arm here, a frozen page alike) is not, until it is centred."""
    async def consent() -> bool:
        return (await asyncio.to_thread(server.state))["consent"]

    async def sticks(op, x: float, n: int = 8) -> None:
        for _ in range(n):
            op.seq += 1
            await op.send(type="stick", x=x, y=0.0, seq=op.seq)
            await asyncio.sleep(0.025)

    async def go():
        async with connect(server.ws_base, server.token) as op:
            await op.take_control()
            assert not await consent()
            await sticks(op, 0.8)
            assert await consent()
            await op.send(type="estop")
            await op.wait_for(lambda: op.session.get("estop") is True, 5)
            await op.send(type="rearm")
            await op.wait_for(lambda: op.session.get("estop") is False, 5)
            await sticks(op, 0.8)  # still held over
            assert not await consent()
            await sticks(op, 0.0, 2)
            await sticks(op, 0.8)
            assert await consent()
            await sticks(op, 0.0, 2)
            await op.send(type="control", action="release")

    run(go())
