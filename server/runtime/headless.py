"""One trial on the real controller and simulator, headless: what ``check task`` and ``study simulate`` run."""

from __future__ import annotations

from ..config import Config
from ..tasks.conditions import TrialMode
from ..tasks.headless import run_headless
from .runtime import Runtime


def headless_trial(cfg: Config, task: str, mode: TrialMode | str, seed: int | None = None) -> dict:
    """A headless runtime (no threads, no renderer, as fast as it computes), the scripted driver, the
    saved record; recorded only with ``record.headless_trials``."""
    runtime = Runtime(cfg, headless=True)
    runtime.recorder.record_trials = cfg.record.headless_trials
    try:
        return run_headless(runtime, task, mode, cfg.tasks.contact_wait_s, seed)
    finally:
        runtime.stop()  # finishes the trial's recording before the caller may exit
