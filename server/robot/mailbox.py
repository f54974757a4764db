"""Shared-memory mailboxes between the 1 kHz loop process and the rest of the console.

Nobody waits on anybody: the loop never blocks on the web server, the renderer or the recorder,
and they never block it. Two kinds cross the process boundary:

* ``StateRing`` (loop -> console, every ``STATE_EVERY_TICKS`` periods, 200 Hz of the arm's
  time): ``STATE`` blocks of the arm's state, the controller's output (and where its limited
  reference is: a held reference stops there), the simulator's ground truth and the loop's own
  wall clock at that period (the real-time factor is measured on it), kept in order
  so that the console takes every one (its snapshots, the trial's scoring and the recording
  then sit on the arm's clock, as they would in the loop itself), however late it wakes;
* ``Mailbox`` (console -> loop, latest value wins): ``COMMAND``, the x-y target, engage, the
  re-arm count, stop. A block of float64 with a sequence word in front (a seqlock: the writer
  makes it odd, writes, makes it even; a reader copies and keeps the copy only if the word was
  even and unchanged).

Each field has a fixed place (``Layout``), so both sides read and write arrays in place, with
no encoding on the hot path. A fault's text rides in a byte buffer beside the state, written
before the fault count that announces it.
"""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass

import numpy as np

from ..control.contact import Mode, Phase
from .interface import FaultKind

MODES = list(Mode)
PHASES = list(Phase)
FAULT_KINDS = list(FaultKind)
FAULT_TEXT_BYTES = 1024
STATE_EVERY_TICKS = 5  # a state block every 5 periods: 200 Hz for the console's snapshots
STATE_RING_SLOTS = 256  # 1.28 s of blocks: a console that falls further behind loses the oldest


class Layout:
    """Named slices of one float64 block: ``Layout(("t", 1), ("q", 7))["q"]`` -> slice(2, 9) (0 is the seq)."""

    def __init__(self, *fields: tuple[str, int]) -> None:
        self.slices: dict[str, slice] = {}
        at = 1
        for name, size in fields:
            self.slices[name] = slice(at, at + size)
            at += size
        self.size = at

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]


STATE = Layout(
    ("t", 1), ("q", 7), ("dq", 7), ("tip", 3), ("tip_rot", 9), ("ref", 3), ("force_n", 1), ("target_force_n", 1),
    ("wrench", 6), ("tau", 7), ("mode", 1), ("phase", 1), ("contact", 1), ("k_est", 1), ("gains", 7), ("axis", 3),
    ("tilt_deg", 1), ("ready", 1), ("fault_kind", 1), ("fault_count", 1), ("ticks", 1), ("late_ticks", 1),
    ("success_rate", 1), ("worst_period_s", 1), ("true_force_n", 1), ("true_surface_depth_m", 1), ("has_output", 1),
    ("loop_n", 1), ("hold_xy", 2), ("wall_s", 1), ("curve_speed", 1),
)
COMMAND = Layout(("target", 2), ("engaged", 1), ("rearm_count", 1), ("stop", 1))


class Mailbox:
    """A seqlock'd float64 block in shared memory (create it before the process starts, pass it along)."""

    def __init__(self, layout: Layout, ctx=None, raw=None) -> None:
        self.layout = layout
        self.raw = raw if raw is not None else (ctx or mp.get_context("spawn")).RawArray("d", layout.size)
        self.arr = np.frombuffer(self.raw, dtype=np.float64)
        self._copy = np.zeros(layout.size)

    def __getstate__(self) -> dict:
        return {"layout": self.layout, "raw": self.raw}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["layout"], raw=state["raw"])

    def write(self, values: np.ndarray) -> None:
        """Publish ``values`` (a full block; its seq word is ignored)."""
        arr = self.arr
        seq = arr[0]
        arr[0] = seq + 1.0
        arr[1:] = values[1:]
        arr[0] = seq + 2.0

    def read(self, tries: int = 100) -> np.ndarray | None:
        """A consistent copy (the same buffer each call), or None if nothing was written yet."""
        arr, out = self.arr, self._copy
        for _ in range(tries):
            s1 = arr[0]
            out[:] = arr
            if s1 == arr[0] and int(s1) % 2 == 0:
                return out if s1 > 0 else None
        return None


class StateRing:
    """The last ``slots`` blocks of ``layout`` in shared memory, in order, for one reader that takes every one.

    The writer fills the next slot (its word 0 numbers the block), then raises the count; the
    reader copies every block written since its last call and keeps only those the writer has not
    lapped during the copy. Blocks a reader was too late for are counted in ``dropped``."""

    def __init__(self, layout: Layout, slots: int = STATE_RING_SLOTS, ctx=None, raw=None) -> None:
        self.layout, self.slots = layout, slots
        self.raw = raw if raw is not None else (ctx or mp.get_context("spawn")).RawArray("d", 1 + slots * layout.size)
        arr = np.frombuffer(self.raw, dtype=np.float64)
        self._count = arr[:1]
        self._blocks = arr[1:].reshape(slots, layout.size)
        self._copies = np.zeros((slots, layout.size))
        self._latest = np.zeros(layout.size)
        self._next = 0
        self.dropped = 0

    def __getstate__(self) -> dict:
        return {"layout": self.layout, "slots": self.slots, "raw": self.raw}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["layout"], state["slots"], raw=state["raw"])

    def write(self, values: np.ndarray) -> None:
        """Append one block (its word 0 is overwritten with the block's number)."""
        n = int(self._count[0])
        block = self._blocks[n % self.slots]
        block[:] = values
        block[0] = n + 1.0
        self._count[0] = n + 1.0

    def read_new(self) -> np.ndarray:
        """Every block written since the last call, oldest first, as rows of a buffer the next call reuses."""
        count = int(self._count[0])
        first = max(self._next, count - self.slots + 1)  # the writer's next slot may change under the copy
        self.dropped += first - self._next
        self._next = count
        n = count - first
        if n <= 0:
            return self._copies[:0]
        out, at = self._copies[:n], first % self.slots
        head = min(n, self.slots - at)  # the slots up to the ring's end, then the rest from its start
        out[:head] = self._blocks[at:at + head]
        out[head:] = self._blocks[:n - head]
        # block i is intact if the writer had not started on i + slots by the end of the copy
        lapped = min(n, max(0, int(self._count[0]) - self.slots + 1 - first))
        self.dropped += lapped
        return out[lapped:]

    def latest(self) -> np.ndarray | None:
        """A copy of the newest block (the same buffer each call), or None before the first; not a reader's turn."""
        count = int(self._count[0])
        if count == 0:
            return None
        self._latest[:] = self._blocks[(count - 1) % self.slots]
        return self._latest


@dataclass
class FaultText:
    """The fault message beside the state: written first, then announced by ``fault_count``."""

    raw: object

    @classmethod
    def create(cls, ctx=None) -> FaultText:
        return cls((ctx or mp.get_context("spawn")).RawArray("c", FAULT_TEXT_BYTES))

    def write(self, text: str) -> None:
        data = text.encode("utf-8", "replace")[:FAULT_TEXT_BYTES - 1]
        self.raw[:len(data) + 1] = data + b"\0"

    def read(self) -> str:
        return bytes(self.raw).split(b"\0", 1)[0].decode("utf-8", "replace")
