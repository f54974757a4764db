"""Find a trial's MCAP recording: the recorder names each ``<time>_<task>_<condition>_trial<id>.mcap``."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path


def trial_suffix(task: str, condition: str, trial_id: int | None = None) -> str:
    """The end of a trial recording's file name (any trial id if None)."""
    return f"_{task}_{condition}_trial{'*' if trial_id is None else trial_id}.mcap"


def pick(
    names_newest_first: Iterable[str], record_dir: str | Path, task: str, condition: str, trial_id: int
) -> str:
    """The newest name that is this trial's, as a path in the recordings folder; '' if none."""
    suffix = trial_suffix(task, condition, trial_id)
    return next((str(Path(record_dir) / n) for n in names_newest_first if n.endswith(suffix)), "")


def newest_since(record_dir: str | Path, task: str, condition: str, since_s: float) -> str:
    """The newest recording of task x condition written since ``since_s`` (epoch s); '' if none."""
    found = [
        p for p in Path(record_dir).glob("*" + trial_suffix(task, condition)) if p.stat().st_mtime >= since_s
    ]
    return str(max(found, key=lambda p: p.stat().st_mtime)) if found else ""
