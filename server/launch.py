"""Run a console (``touchteleop serve``) in a subprocess, for the tests and the benches.

``launch(*overrides)`` starts ``python -m touchteleop serve`` with ``--set`` overrides on a
free loopback port, waits until ``/healthz`` answers (by default also until the renderer has
produced a frame), yields a ``Console`` (its URLs, token and small JSON helpers) and stops the
server when the block ends: SIGTERM, then SIGKILL if it is still running after
``STOP_TIMEOUT_S``. The server runs in a process group of its own, which is swept at the end,
so a render process left behind by a server that died does not outlive the block.

The server's output goes to a temporary file, never to a pipe: nobody drains a pipe while
the server runs, and a full one blocks the server on its next log line. The file is
deleted when the server stops; ``Console.log_tail()`` reads it until then, and a server that
exits early or does not come up raises ``LaunchError`` with the end of its log.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import signal
import socket
import ssl
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass

HOST = "127.0.0.1"
STOP_TIMEOUT_S = 10.0
POLL_PERIOD_S = 0.2
LOG_TAIL_LINES = 40


class LaunchError(RuntimeError):
    """The server exited before it answered, or did not answer in time; the message ends with its log."""


def free_port(host: str = HOST) -> int:
    """A TCP port nothing listens on now (the OS picks it; another process may take it before we do)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def request_json(url: str, token: str | None = None, method: str = "GET", body: dict | None = None,
                 timeout_s: float = 5.0):
    """One HTTP request with the bearer token, the JSON answer decoded.

    HTTPS certificates are not verified: this talks only to a console on this machine, which
    the tests run with a self-signed certificate."""
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    data = None
    if body is not None:
        data = json.dumps(body).encode()
        headers["Content-Type"] = "application/json"
    req = urllib.request.Request(url, data=data, headers=headers, method=method)
    context = ssl._create_unverified_context() if url.startswith("https") else None
    with urllib.request.urlopen(req, timeout=timeout_s, context=context) as r:
        return json.loads(r.read())


@dataclass
class Console:
    """A running console server: its process, address, access token and log file."""

    proc: subprocess.Popen
    port: int
    token: str
    log_path: str
    scheme: str = "http"

    @property
    def url(self) -> str:
        return f"{self.scheme}://{HOST}:{self.port}"

    @property
    def page_url(self) -> str:
        """The console page, with the token (what ``serve`` prints)."""
        return f"{self.url}/?token={self.token}"

    @property
    def ws_base(self) -> str:
        return f"{'wss' if self.scheme == 'https' else 'ws'}://{HOST}:{self.port}/ws"

    @property
    def ws_url(self) -> str:
        return f"{self.ws_base}?token={self.token}"

    def get(self, path: str, timeout_s: float = 5.0):
        return request_json(self.url + path, self.token, timeout_s=timeout_s)

    def post(self, path: str, body: dict | None = None, timeout_s: float = 10.0):
        return request_json(self.url + path, self.token, "POST", body, timeout_s)

    def state(self) -> dict:
        return self.get("/api/state")

    def config(self) -> dict:
        return self.get("/api/config")

    def frames_rendered(self) -> int:
        """Frames the console has rendered since it started (``/healthz``)."""
        return int(self.get("/healthz")["frames"])

    def log_tail(self, lines: int = LOG_TAIL_LINES) -> str:
        """The last lines the server wrote (stdout and stderr together)."""
        try:
            with open(self.log_path, errors="replace") as f:
                return "".join(f.readlines()[-lines:])
        except OSError:
            return ""


@contextlib.contextmanager
def launch(*overrides: str, config_path: str | None = None, token: str | None = None, scheme: str = "http",
           wait_frames: bool = True, start_timeout_s: float = 60.0, log_level: str = "warning") -> Iterator[Console]:
    """Run ``touchteleop serve`` until it answers (and renders, with ``wait_frames``); stop it afterwards.

    ``overrides`` are ``KEY=VALUE`` config settings; ``token`` defaults to a random one;
    ``scheme`` is ``"https"`` when the overrides give the server a certificate."""
    port = free_port()
    token = token or secrets.token_hex(16)
    # "--token=" in one word: a token may start with "-", which argparse would take for an option
    cmd = [sys.executable, "-m", "touchteleop", "serve", "--port", str(port), "--log-level", log_level,
           f"--token={token}"]
    if config_path:
        cmd += ["--config", config_path]
    for item in overrides:
        cmd += ["--set", item]
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")  # read when mujoco is first imported, in the server
    log = tempfile.NamedTemporaryFile("w", prefix="touchteleop-serve-", suffix=".log", delete=False)
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)
    console = Console(proc, port, token, log.name, scheme)
    try:
        _wait_until_up(console, wait_frames, start_timeout_s)
        yield console
    finally:
        _stop(proc)
        log.close()
        with contextlib.suppress(OSError):
            os.unlink(log.name)


def _wait_until_up(console: Console, wait_frames: bool, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        if console.proc.poll() is not None:
            raise LaunchError(f"the console exited early (code {console.proc.returncode}):\n{console.log_tail()}")
        with contextlib.suppress(OSError, ValueError):
            health = request_json(console.url + "/healthz", console.token, timeout_s=1.0)
            if not wait_frames or health.get("frames", 0) > 0:
                return
        if time.monotonic() > deadline:
            what = "render a frame" if wait_frames else "answer"
            raise LaunchError(f"the console did not {what} in {timeout_s:g} s:\n{console.log_tail()}")
        time.sleep(POLL_PERIOD_S)


def _stop(proc: subprocess.Popen) -> None:
    """SIGTERM, SIGKILL after ``STOP_TIMEOUT_S``, then whatever is left of its process group.

    The server is not reaped until its group has been swept: while it is a zombie its id,
    which is also its group's, cannot pass to another process."""
    if proc.returncode is not None:
        return  # reaped already (a test killed it): its id is no longer ours to signal
    os.kill(proc.pid, signal.SIGTERM)
    if not _exited(proc.pid, STOP_TIMEOUT_S):
        os.kill(proc.pid, signal.SIGKILL)
        _exited(proc.pid, STOP_TIMEOUT_S)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)  # its render process, if the server died without stopping it
    proc.wait()


def _exited(pid: int, timeout_s: float) -> bool:
    """Whether the child ``pid`` exits within ``timeout_s``, without reaping it."""
    deadline = time.monotonic() + timeout_s
    while os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None:
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True
