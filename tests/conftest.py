"""Shared fixtures: a real console server on a free port, started and stopped by the tests."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

from touchteleop.launch import Console, launch, request_json  # noqa: E402
from touchteleop.launch import free_port as free_port  # noqa: E402 (the tests import it from here)

TEST_TOKEN = "test-token-0123456789"
ServerHandle = Console  # the name the tests know the launcher's handle by


def get_json(url: str, timeout: float = 5.0, token: str | None = None, method: str = "GET"):
    return request_json(url, token, method, timeout_s=timeout)


def launch_server(*overrides: str, wait_frames: bool = True, timeout_s: float = 60.0,
                  scheme: str = "http") -> contextlib.AbstractContextManager[Console]:
    """Run ``touchteleop serve`` in a subprocess until it answers (and renders), then stop it."""
    return launch(*overrides, token=TEST_TOKEN, scheme=scheme, wait_frames=wait_frames, start_timeout_s=timeout_s)


def process_running(pid: int) -> bool:
    """Whether ``pid`` is alive (a zombie counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def outlives(pid: int, console, timeout_s: float = 10.0) -> bool:
    """Kill ``console`` (no stop asked) and say whether its child ``pid`` is still running ``timeout_s`` later."""
    console.kill()
    console.wait()
    deadline = time.monotonic() + timeout_s
    while process_running(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    return process_running(pid)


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


def rearm_as_operator(console: Console) -> None:
    """Re-arm the e-stop the only way there is: as the client holding control (its lease on REST)."""
    import asyncio
    import urllib.request

    from touchteleop.client import connect

    async def go() -> None:
        async with connect(console.ws_base, console.token) as op:
            await op.take_control()
            req = urllib.request.Request(console.url + "/api/rearm", method="POST", headers={
                "Authorization": f"Bearer {console.token}", "X-Operator-Lease": op.lease})
            await asyncio.to_thread(urllib.request.urlopen, req, None, 5.0)

    asyncio.run(go())
