"""Frame fan-out: one encoded frame, many clients, latest frame wins.

The hub keeps only the newest frame. Each client has a wake-up event; a slow client simply
finds a newer frame when it is ready again, so it gets fewer frames, never older ones, and
nothing queues up on its behalf.
"""

from __future__ import annotations

import asyncio
from collections import deque


class ClientChannel:
    """Per-client outgoing state: the last frame id sent and a small bounded text outbox."""

    def __init__(self, max_texts: int = 16) -> None:
        self.wake = asyncio.Event()
        self.texts: deque[str] = deque(maxlen=max_texts)
        self.last_frame_id = 0
        self.frames_sent = 0

    def send_text(self, text: str) -> None:
        self.texts.append(text)
        self.wake.set()


class FrameHub:
    def __init__(self) -> None:
        self.frame_id = 0
        self.message: bytes | None = None
        self.channels: set[ClientChannel] = set()
        self._loop: asyncio.AbstractEventLoop | None = None

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop

    def publish_threadsafe(self, frame_id: int, message: bytes) -> None:
        """Called from the frame reader thread."""
        if self._loop is not None and not self._loop.is_closed():
            self._loop.call_soon_threadsafe(self._publish, frame_id, message)

    def _publish(self, frame_id: int, message: bytes) -> None:
        self.frame_id, self.message = frame_id, message
        for ch in self.channels:
            ch.wake.set()

    def subscribe(self) -> ClientChannel:
        ch = ClientChannel()
        self.channels.add(ch)
        if self.message is not None:
            ch.wake.set()
        return ch

    def unsubscribe(self, ch: ClientChannel) -> None:
        self.channels.discard(ch)

    async def pump(self, ch: ClientChannel, send_text, send_bytes) -> None:
        """Send texts and the newest frame to one client until the connection fails."""
        while True:
            await ch.wake.wait()
            ch.wake.clear()
            while ch.texts:
                await send_text(ch.texts.popleft())
            if self.message is not None and self.frame_id > ch.last_frame_id:
                ch.last_frame_id = self.frame_id
                await send_bytes(self.message)
                ch.frames_sent += 1
