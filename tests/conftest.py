"""Shared fixtures: a real console server on a free port, started and stopped by the tests."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import ssl
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


TEST_TOKEN = "test-token-0123456789"


def get_json(url: str, timeout: float = 5.0, token: str | None = None, method: str = "GET"):
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    req = urllib.request.Request(url, headers=headers, method=method)
    context = ssl._create_unverified_context() if url.startswith("https") else None  # self-signed test certs
    with urllib.request.urlopen(req, timeout=timeout, context=context) as r:
        return json.loads(r.read())


class ServerHandle:
    def __init__(self, proc: subprocess.Popen, port: int, token: str, scheme: str = "http") -> None:
        self.proc = proc
        self.port = port
        self.token = token
        self.url = f"{scheme}://127.0.0.1:{port}"
        self.page_url = f"{self.url}/?token={token}"
        self.ws_base = f"{'wss' if scheme == 'https' else 'ws'}://127.0.0.1:{port}/ws"
        self.ws_url = f"{self.ws_base}?token={token}"

    def state(self) -> dict:
        return get_json(self.url + "/api/state", token=self.token)

    def config(self) -> dict:
        return get_json(self.url + "/api/config", token=self.token)

    def post(self, path: str) -> dict:
        return get_json(self.url + path, token=self.token, method="POST")


@contextlib.contextmanager
def launch_server(*overrides: str, wait_frames: bool = True, timeout_s: float = 60.0,
                  scheme: str = "http") -> Iterator[ServerHandle]:
    """Run ``touchteleop serve`` in a subprocess until it answers (and renders), then stop it."""
    port = free_port()
    cmd = [sys.executable, "-m", "touchteleop", "serve", "--port", str(port), "--log-level", "warning",
           "--token", TEST_TOKEN]
    for item in overrides:
        cmd += ["--set", item]
    # The log goes to a file: an undrained pipe fills up and blocks the server on its next log line.
    log = tempfile.TemporaryFile("w+")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)
    handle = ServerHandle(proc, port, TEST_TOKEN, scheme)
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            if proc.poll() is not None:
                log.seek(0)
                raise RuntimeError(f"server exited early:\n{log.read()}")
            try:
                health = get_json(handle.url + "/healthz", timeout=1.0)
                if not wait_frames or health.get("frames", 0) > 0:
                    break
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("server did not come up in time")
            time.sleep(0.2)
        yield handle
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


@pytest.fixture(scope="session")
def server() -> Iterator[ServerHandle]:
    """One console on the default configuration, shared by the tests that only read or steer."""
    with launch_server() as handle:
        yield handle


@pytest.fixture(scope="module")
def cfg():
    """The default configuration (tests that need other values build their own)."""
    from touchteleop.config import load_config

    return load_config()


@pytest.fixture(scope="module")
def tasks(cfg):
    from touchteleop.tasks.paths import load_tasks

    return load_tasks(cfg)


@pytest.fixture(scope="module")
def browser():
    """Debian's Chromium, headless, one per test module."""
    from browser import CHROMIUM_ARGS, chromium_path
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
