"""The runtime: owns the robot and the controller, follows their loop, publishes the state.

``Runtime`` (``runtime``) ties them together; the typed state snapshot is ``snapshot``, the
operator's input side ``inputs``, the render process manager ``render``, a real camera in its
place ``camera_feed``. Served, the arm's 1 kHz loop (the embedded simulator's too) always runs
in a process of its own behind shared-memory mailboxes (``robot.process``); headless, the
simulator is stepped here (``headless``: command-line trials and tests).
"""

from .runtime import SNAPSHOT_EVERY_STEPS, Runtime
from .snapshot import StateSnapshot

__all__ = ["SNAPSHOT_EVERY_STEPS", "Runtime", "StateSnapshot"]
