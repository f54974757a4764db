"""FastAPI app factory: the page, the REST API and the WebSocket.

The web layer only validates, routes and serialises: mapping and control live in the
runtime, and the page knows nothing of MuJoCo.
"""

from __future__ import annotations

import asyncio
import logging
import uuid
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from . import protocol
from .config import Config
from .runtime import Runtime

log = logging.getLogger("touchteleop.app")
DEFAULT_STATIC = Path(__file__).resolve().parent.parent / "web" / "static"


def create_app(cfg: Config, runtime: Runtime | None = None) -> FastAPI:
    """Build the console app; the runtime starts and stops with the app's lifespan."""
    rt = runtime or Runtime(cfg)
    static_dir = Path(cfg.server.static_dir) if cfg.server.static_dir else DEFAULT_STATIC

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        rt.frames.bind(asyncio.get_running_loop())
        rt.start()
        yield
        rt.stop()

    app = FastAPI(title="touchteleop", lifespan=lifespan)
    app.state.runtime = rt

    @app.get("/", include_in_schema=False)
    async def index() -> FileResponse:
        return FileResponse(static_dir / "index.html", headers={"Cache-Control": "no-cache"})

    @app.get("/api/state")
    async def api_state() -> JSONResponse:
        """Latest robot state: sim time, tool tip, reference, force, mode."""
        return JSONResponse(rt.state())

    @app.get("/api/config")
    async def api_config() -> JSONResponse:
        """Camera model, surface, workspace and mapping: what a client needs to draw overlays."""
        return JSONResponse(rt.public_config())

    @app.get("/healthz")
    async def healthz() -> dict:
        return {"ok": True, "frames": rt.frames_rendered, "renderer": rt.render_backend,
                "render_error": rt.render_error, "render_ms": round(rt.render_ms, 2),
                "encode_ms": round(rt.encode_ms, 2), "rtf": rt.state().get("rtf"),
                "clients": len(rt.frames.channels)}

    @app.websocket("/ws")
    async def ws_endpoint(ws: WebSocket) -> None:
        await ws.accept()
        client_id = uuid.uuid4().hex[:12]
        channel = rt.frames.subscribe()
        channel.send_text(protocol.hello(client_id, rt.public_config()))
        pump = asyncio.create_task(rt.frames.pump(channel, ws.send_text, ws.send_bytes))
        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                raw = message.get("text")
                if raw is None:
                    raw = message.get("bytes") or b""
                try:
                    msg = protocol.parse_client_message(raw, cfg.server.max_message_bytes)
                except protocol.ProtocolError as exc:
                    channel.send_text(protocol.error(exc.code, str(exc)))
                    continue
                if isinstance(msg, protocol.PingMsg):
                    channel.send_text(protocol.pong(msg.t_client_ms, rt.state().get("t", 0.0)))
                    continue
                result = rt.pointer(client_id, msg)
                if result is not None and not result.accepted:
                    channel.send_text(protocol.input_result(msg.seq, False, result.reason))
        except WebSocketDisconnect:
            pass
        finally:
            pump.cancel()
            rt.frames.unsubscribe(channel)
            rt.release(client_id)

    app.mount("/static", StaticFiles(directory=static_dir), name="static")
    return app
