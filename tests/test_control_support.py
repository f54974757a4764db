"""A headless controller + simulator episode shared by the control tests (no tests here).

The episode itself lives in the package (``touchteleop.check.episode``), where the
``touchteleop check control`` command and ``touchteleop bench control`` use it too.
"""

from __future__ import annotations

from touchteleop.check.episode import Episode, new_episode, run_until_regulate

__all__ = ["Episode", "new_episode", "run_until_regulate"]
