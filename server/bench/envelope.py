"""``touchteleop bench control --envelope``: where the force controller holds contact and meets its targets.

The same scored episodes as the matrix (``touchteleop.check.episode``), laid out as maps over
the envelope the config accepts, for the adaptive controller and the fixed-gain baseline side
by side:

* stiffness x F/T delay, flat surface, 0.05 m/s;
* stiffness x sweep speed, flat, 5 ms;
* stiffness x radius of a cylinder swept across its axis, 0.05 m/s, 5 ms;
* stiffness x incline, 0.05 m/s, 5 ms.

A cell is ``ok`` when every target of the episode is met, ``miss`` when contact held but a
target was missed (the figures say which), ``lost`` when contact was lost, the first touch
overshot, or the episode did not reach regulation. The maps are printed as tables and drawn
into one PNG (``--out``), and with ``--json`` every row follows on the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from ..check.control import json_safe
from .control import _commit, run_cases

STIFFNESSES = (300.0, 1000.0, 3000.0, 10000.0, 30000.0, 50000.0)
DRIVERS = ("adaptive", "fixed")
# panel: (title, column label, column key, column values, the case the columns vary)
PANELS: tuple[tuple[str, str, str, tuple[float, ...], dict], ...] = (
    ("flat, 0.05 m/s", "F/T delay ms", "delay_ms", (0.0, 1.0, 2.0, 3.0, 4.0, 5.0),
     {"surface": "flat", "speed_m_s": 0.05}),
    ("flat, 5 ms", "sweep m/s", "speed_m_s", (0.02, 0.05, 0.1), {"surface": "flat", "delay_ms": 5.0}),
    ("cylinder across its axis, 0.05 m/s, 5 ms", "radius m", "radius_m", (0.1, 0.15, 0.2, 0.5),
     {"surface": "cylinder", "speed_m_s": 0.05, "delay_ms": 5.0}),
    ("incline, 0.05 m/s, 5 ms", "incline deg", "angle_deg", (10.0, 20.0, 30.0),
     {"surface": "incline", "speed_m_s": 0.05, "delay_ms": 5.0}),
)
COLOURS = {"ok": "#4caf50", "miss": "#ffb300", "lost": "#e53935"}


def panel_case(panel: tuple, k: float, value: float, driver: str) -> dict:
    _, _, key, _, base = panel
    case = {"speed_m_s": 0.05, "delay_ms": 5.0, **base, key: value, "stiffness_n_per_m": k, "driver": driver}
    return case


def envelope_cases() -> list[dict]:
    """Every cell of every panel for both drivers, each case once."""
    seen: dict[str, dict] = {}
    for panel in PANELS:
        for k in STIFFNESSES:
            for value in panel[3]:
                for driver in DRIVERS:
                    case = panel_case(panel, k, value, driver)
                    seen.setdefault(json.dumps(case, sort_keys=True), case)
    return sorted(seen.values(), key=lambda c: -c["stiffness_n_per_m"])  # stiff ones first: the slowest


def status(r: dict) -> str:
    """ok / miss / lost for one scored episode."""
    if r.get("error") or r.get("contact_losses", 1) > 0:
        return "lost"
    over = (r.get("targets") or {}).get("overshoot_pct", {}).get("pass")
    if over is False:
        return "lost"
    return "ok" if r.get("pass") else "miss"


def cell_text(r: dict) -> str:
    s = status(r)
    rms = r.get("rms_force_err_n")
    if s == "lost" or rms is None:
        return s
    missed = [k for k, v in (r.get("targets") or {}).items() if v.get("pass") is False]
    tag = "" if not missed else "!" + ",".join(m.split("_")[0] for m in missed)
    return f"{rms:.2f}{tag}"


def tables(by_case: dict[str, dict]) -> list[str]:
    """One text table per panel: stiffness down, the panel's variable across, adaptive | fixed per cell."""
    out = []
    for panel in PANELS:
        title, label, _, values, _ = panel
        head = [f"k N/m \\ {label}"] + [f"{v:g} a | f" for v in values]
        body = []
        for k in STIFFNESSES:
            row = [f"{k:g}"]
            for v in values:
                cells = [cell_text(by_case[json.dumps(panel_case(panel, k, v, d), sort_keys=True)]) for d in DRIVERS]
                row.append(" | ".join(cells))
            body.append(row)
        widths = [max(len(h), *(len(r[i]) for r in body)) for i, h in enumerate(head)]
        lines = [title + " (RMS force error while sliding, N; '!' = target missed: rms, align, k, ...)"]
        lines.append("  ".join(h.rjust(w) for h, w in zip(head, widths)))
        lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in body]
        out.append("\n".join(lines))
    return out


def draw(by_case: dict[str, dict], path: Path, subtitle: str) -> None:
    """The maps as one PNG: a row of panels per driver, cells coloured ok / miss / lost, RMS written in."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(DRIVERS), len(PANELS), figsize=(4.2 * len(PANELS), 3.6 * len(DRIVERS)),
                             squeeze=False, gridspec_kw={"width_ratios": [len(p[3]) + 1 for p in PANELS]})
    for i, driver in enumerate(DRIVERS):
        for j, panel in enumerate(PANELS):
            title, label, _, values, _ = panel
            ax = axes[i][j]
            for y, k in enumerate(STIFFNESSES):
                for x, v in enumerate(values):
                    r = by_case[json.dumps(panel_case(panel, k, v, driver), sort_keys=True)]
                    ax.add_patch(plt.Rectangle((x - 0.5, y - 0.5), 1, 1, color=COLOURS[status(r)], ec="white"))
                    ax.text(x, y, cell_text(r).replace("!", "\n!"), ha="center", va="center", fontsize=7)
            ax.set_xlim(-0.5, len(values) - 0.5)
            ax.set_ylim(-0.5, len(STIFFNESSES) - 0.5)
            ax.set_xticks(range(len(values)), [f"{v:g}" for v in values])
            ax.set_yticks(range(len(STIFFNESSES)), [f"{k:g}" for k in STIFFNESSES])
            ax.set_xlabel(label)
            if j == 0:
                ax.set_ylabel(f"{driver}\nstiffness N/m")
            ax.set_title(title, fontsize=9)
    fig.suptitle("force control envelope: green = every target met, amber = a target missed, red = contact lost\n"
                 + subtitle, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    todo = envelope_cases()
    load0 = os.getloadavg()[0]
    commit = _commit()  # the source the episodes run, before anything can change it
    t0 = time.perf_counter()
    rows = run_cases(todo, args.jobs, args.config, list(args.set or []))
    by_case = {json.dumps(r["case"], sort_keys=True): r for r in rows}
    wall = time.perf_counter() - t0
    summary = {"commit": commit, "cases": len(rows), "jobs": args.jobs, "wall_s": wall, "cpus": os.cpu_count(),
               "machine": platform.machine(), "load_avg_1min_start": load0, "load_avg_1min_end": os.getloadavg()[0]}
    for d in DRIVERS:
        rs = [r for r in rows if r["case"]["driver"] == d]
        summary[d] = {s: sum(1 for r in rs if status(r) == s) for s in COLOURS}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    png = out / "control_envelope.png"
    subtitle = (f"source {summary['commit'] or 'unknown'}, {len(rows)} episodes, {platform.machine()} "
                f"{os.cpu_count()} CPUs, load {load0:.1f} -> {summary['load_avg_1min_end']:.1f}")
    draw(by_case, png, subtitle)
    summary["png"] = str(png)
    print(f"touchteleop bench control --envelope: {subtitle}; cells a | f = adaptive | fixed gains")
    for t in tables(by_case):
        print()
        print(t)
    print()
    for d in DRIVERS:
        print(f"  {d:9s} " + ", ".join(f"{s} {summary[d][s]}" for s in COLOURS))
    print(f"  map: {png}")
    if args.json:
        slim = [{k: v for k, v in r.items() if k != "scenario"} for r in rows]
        print(json.dumps(json_safe({"rows": slim, "summary": summary}), allow_nan=False))
    return 0
