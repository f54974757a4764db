"""docs/control.md from one ``bench control`` run: the figures the README's force-control section links.

``touchteleop bench control --doc docs/control.md`` writes the whole file from the run it has
just made (what was measured where, the summary, the comparison with the baselines and the
adaptive controller's rows), so the tables and their summary always come from the same run.
"""

from __future__ import annotations

from pathlib import Path

from ..check.episode import TARGETS_TEXT


def render(summary: dict, summary_text: str, comparison_md: str, adaptive_md: str) -> str:
    s = summary
    scope = "the quick subset" if s["quick"] else "the full matrix"
    return "\n".join([
        "# Force control: measured",
        "",
        "<!-- Written by `touchteleop bench control --doc docs/control.md`: a new run rewrites it. -->",
        "",
        f"`touchteleop bench control`, {scope}, on a {s['cpus']}-CPU {s['machine']} machine (load average "
        f"{s['load_avg_1min_start']:.1f} at the start, {s['load_avg_1min_end']:.1f} at the end), source "
        f"`{s['commit'] or 'unknown'}`: {s['cases']} episodes in {s['wall_s']:.0f} s ({s['jobs']} jobs). "
        f"The force is the simulator's contact force, the alignment is against the analytic normal; "
        f"`!` marks a missed target. Targets: {TARGETS_TEXT}.",
        "",
        "## Summary",
        "",
        "```",
        summary_text,
        "```",
        "",
        "## Side by side: a = adaptive, f = fixed gains, i = plain impedance at a fixed depth",
        "",
        comparison_md,
        "",
        "## The adaptive controller, every row",
        "",
        adaptive_md,
        "",
    ])


def write(path: str | Path, summary: dict, summary_text: str, comparison_md: str, adaptive_md: str) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render(summary, summary_text, comparison_md, adaptive_md))
    return out
