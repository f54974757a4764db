"""``touchteleop bench control``: the force controller over a matrix of surfaces, with baselines.

Every case is one scored episode of ``touchteleop.check.episode`` (approach, estimation ramp,
2 s hold, then a lead-in and a 0.10 m stroke across the surface's centre at the case's
speed), scored against the simulator's ground truth. The matrix is

    stiffness {500, 2000, 10000, 30000, 50000} N/m x surface {flat, incline 15 deg, cylinder
    R 0.2 m, cylinder R 0.1 m} x sweep speed {0.02, 0.05, 0.1} m/s x F/T sensing delay {0, 5} ms

for three drivers: the adaptive controller, the same controller with fixed gains (estimator
off: it keeps the gains it touches down with, for its nominal stiffness and held to the
stability bound over every stiffness it accepts), and plain Cartesian impedance pressing a
fixed depth into the surface as modelled (``DepthImpedance``). The issue's targets (for the
adaptive controller; the baselines are marked against the same limits for comparison) are in
``touchteleop.check.episode.targets``: RMS force error while sliding <= 0.1 N up to 10 kN/m and
<= 0.2 N above at up to 0.05 m/s, <= 0.3 N at 0.1 m/s; first-contact overshoot <= 20 % over F*;
zero contact losses; |k_est / k - 1| <= 10 % up to 10 kN/m, <= 30 % above (adaptive only);
alignment (static and sliding) <= 3 deg on flat and inclined, <= 5 deg on curved surfaces.

Beside the targets the summary compares the adaptive controller with the fixed gains row by
row (at least as good in RMS force error and first-contact overshoot), and at the matrix's
softest and stiffest surfaces. ``--envelope`` maps the envelope instead (``bench.envelope``, which runs its cases here).
Cases run in ``--jobs`` worker processes (default 2). ``--quick`` runs a small subset.
``--markdown`` prints the tables as Markdown too; ``--doc docs/control.md`` writes them with the
summary as the document the README links (``control_doc``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context

import numpy as np

from ..check.control import json_safe
from ..check.drivers import DRIVERS

STIFFNESSES = (500.0, 2000.0, 10000.0, 30000.0, 50000.0)
SURFACES: tuple[tuple[str, dict], ...] = (
    ("flat", {}),
    ("incline", {"angle_deg": 15.0}),
    ("cylinder", {"radius_m": 0.2}),
    ("cylinder", {"radius_m": 0.1}),
)
SPEEDS = (0.02, 0.05, 0.1)
DELAYS = (0.0, 5.0)
QUICK = {"stiffness": (500.0, 50000.0), "surface": ("flat", "cylinder R0.2"), "speed": (0.05,), "delay": (5.0,)}


def cases(quick: bool) -> list[dict]:
    """The matrix (or its quick subset), slowest cases first so the workers finish together."""
    ks = QUICK["stiffness"] if quick else STIFFNESSES
    surfaces = [s for s in SURFACES if not quick or surface_label({"surface": s[0], **s[1]}) in QUICK["surface"]]
    speeds = QUICK["speed"] if quick else SPEEDS
    delays = QUICK["delay"] if quick else DELAYS
    out = []
    for speed in sorted(speeds):
        for name, extra in surfaces:
            for k in ks:
                for delay in delays:
                    for driver in DRIVERS:
                        out.append(dict(surface=name, stiffness_n_per_m=k, speed_m_s=speed, delay_ms=delay,
                                        driver=driver, **extra))
    return out


def _worker_init() -> None:
    logging.basicConfig(level=logging.WARNING)
    logging.getLogger("touchteleop").setLevel(logging.ERROR)


def run_case(case: dict, config_path: str | None = None, overrides: list[str] | None = None) -> dict:
    """One scored episode (runs in a worker process)."""
    from ..check.episode import Scenario, passed, run_scenario, targets

    sc = Scenario(**case)
    try:
        r = run_scenario(sc.config(config_path, overrides), sc)
    except Exception as exc:  # a crashed case is reported as a failed row, not a crashed bench
        return {"case": case, "error": f"{type(exc).__name__}: {exc}", "pass": False}
    r["case"] = case
    r["targets"] = {k: {"limit": lim, "pass": ok} for k, (lim, ok) in targets(r).items()}
    r["pass"] = passed(r)
    return r


def cell_key(case: dict) -> tuple:
    return (surface_label(case), case["stiffness_n_per_m"], case["speed_m_s"], case["delay_ms"])


def surface_label(case: dict) -> str:
    if case["surface"] == "incline":
        return f"incline {case.get('angle_deg', 15):g}deg"
    if case["surface"] == "cylinder":
        return f"cylinder R{case.get('radius_m', 0.2):g}"
    return case["surface"]


# ----- tables ----------------------------------------------------------------------------

def _num(r: dict, key: str, fmt: str) -> str:
    v = r.get(key)
    if v is None:
        return "-"
    text = fmt.format(v)
    ok = (r.get("targets") or {}).get(key, {}).get("pass")
    return text + ("!" if ok is False else "")


def _verdict(r: dict) -> str:
    if r.get("error"):
        return "ERROR"
    return "pass" if r["pass"] else "FAIL"


ADAPTIVE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("k_est err %", "k_err_pct", "{:+.1f}"),
    ("overshoot %", "overshoot_pct", "{:+.0f}"),
    ("settle s", "settle_s", "{:.2f}"),
    ("RMS N", "rms_force_err_n", "{:.3f}"),
    ("max N", "max_force_err_n", "{:.2f}"),
    ("losses", "contact_losses", "{:d}"),
    ("align st deg", "align_err_deg_static", "{:.1f}"),
    ("align sl deg", "align_err_deg_sliding", "{:.1f}"),
    ("v tip m/s", "speed_sliding_m_s", "{:.3f}"),
    ("tau N m", "max_torque_nm", "{:.0f}"),
    ("dtau N m/s", "max_torque_rate_nm_s", "{:.0f}"),
)


def _case_cells(case: dict) -> list[str]:
    return [surface_label(case), f"{case['stiffness_n_per_m']:g}", f"{case['speed_m_s']:g}",
            f"{case['delay_ms']:g}"]


CASE_HEADERS = ["surface", "k N/m", "v m/s", "delay ms"]


def adaptive_table(rows: list[dict]) -> tuple[list[str], list[list[str]]]:
    headers = CASE_HEADERS + [c[0] for c in ADAPTIVE_COLUMNS] + ["result"]
    body = []
    for r in rows:
        if r["case"]["driver"] != "adaptive":
            continue
        body.append(_case_cells(r["case"]) + [_num(r, key, fmt) for _, key, fmt in ADAPTIVE_COLUMNS]
                    + [_verdict(r)])
    return headers, body


def comparison_table(rows: list[dict]) -> tuple[list[str], list[list[str]]]:
    """Per matrix cell: adaptive / fixed gains / depth impedance side by side."""
    by_cell: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        by_cell.setdefault(cell_key(r["case"]), {})[r["case"]["driver"]] = r
    metrics = (("RMS N", "rms_force_err_n", "{:.2f}"), ("overshoot %", "overshoot_pct", "{:+.0f}"),
               ("losses", "contact_losses", "{:d}"), ("align sl deg", "align_err_deg_sliding", "{:.1f}"))
    headers = CASE_HEADERS + [f"{m[0]} a/f/i" for m in metrics] + ["result a/f/i"]
    body = []
    for key in by_cell:
        group = by_cell[key]
        case = next(iter(group.values()))["case"]
        cells = _case_cells(case)
        for _, k, fmt in metrics:
            cells.append(" / ".join(_num(group[d], k, fmt) if d in group else "-" for d in DRIVERS))
        cells.append(" / ".join(_verdict(group[d]) if d in group else "-" for d in DRIVERS))
        body.append(cells)
    return headers, body


def format_text(headers: list[str], body: list[list[str]]) -> str:
    widths = [max(len(h), *(len(row[i]) for row in body)) if body else len(h) for i, h in enumerate(headers)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(headers, widths))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in body]
    return "\n".join(lines)


def format_markdown(headers: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---:" for _ in headers) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


# ----- summary ---------------------------------------------------------------------------

def summary(rows: list[dict], wall_s: float, jobs: int, quick: bool, load: tuple[float, float],
            commit: str | None = None) -> dict:
    out: dict = {
        "commit": commit,
        "cases": len(rows), "quick": quick, "jobs": jobs, "wall_s": wall_s, "cpus": os.cpu_count(),
        "machine": platform.machine(), "load_avg_1min_start": load[0], "load_avg_1min_end": load[1],
    }
    for d in DRIVERS:
        rs = [r for r in rows if r["case"]["driver"] == d]
        ok = [r for r in rs if not r.get("error")]
        rms = [r["rms_force_err_n"] for r in ok if r.get("rms_force_err_n") is not None]
        out[d] = {
            "rows": len(rs),
            "passed": sum(1 for r in rs if r.get("pass")),
            "errors": sum(1 for r in rs if r.get("error")),
            "rms_force_err_n_median": float(np.median(rms)) if rms else None,
            "rms_force_err_n_max": float(np.max(rms)) if rms else None,
            "contact_losses_total": sum(r.get("contact_losses", 0) for r in ok),
            "overshoot_pct_max": max((r["overshoot_pct"] for r in ok if r.get("overshoot_pct") is not None),
                                     default=None),
            "targets_passed": {
                key: f"{sum(1 for r in ok if r['targets'][key]['pass'])}/"
                     f"{sum(1 for r in ok if r['targets'][key]['pass'] is not None)}"
                for key in (ok[0]["targets"] if ok else {})
            },
        }
    out["adaptive_vs_fixed"] = adaptive_vs_fixed(rows)
    return out


def _beats(a: dict, f: dict, key: str) -> bool | None:
    """a's figure is at most f's (None: a has none); a row f could not finish is one a beats if it finished."""
    va, vf = a.get(key), f.get(key)
    if va is None or a.get("error"):
        return None if va is None and not a.get("error") else False
    if vf is None or f.get("error"):
        return True
    return bool(va <= vf)


def adaptive_vs_fixed(rows: list[dict]) -> dict:
    """Row by row: the adaptive controller at least as good as fixed gains in RMS and overshoot, and where not."""
    by_cell: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        by_cell.setdefault(cell_key(r["case"]), {})[r["case"]["driver"]] = r
    pairs = [(k, g["adaptive"], g["fixed"]) for k, g in by_cell.items() if "adaptive" in g and "fixed" in g]
    if not pairs:
        return {}
    ge, lost, extremes = 0, [], {}
    ks = sorted({k[1] for k, _, _ in pairs})
    for key, a, f in pairs:
        rms_ok, over_ok = _beats(a, f, "rms_force_err_n"), _beats(a, f, "overshoot_pct")
        if rms_ok is not False and over_ok is not False:
            ge += 1
        else:
            lost.append({"surface": key[0], "k_n_per_m": key[1], "v_m_s": key[2], "delay_ms": key[3],
                         "rms_n": (a.get("rms_force_err_n"), f.get("rms_force_err_n")),
                         "overshoot_pct": (a.get("overshoot_pct"), f.get("overshoot_pct"))})
    for name, k in (("softest", ks[0]), ("stiffest", ks[-1])):
        at = [(a, f) for key, a, f in pairs if key[1] == k]
        better = sum(1 for a, f in at if a.get("rms_force_err_n") is not None and (
            f.get("rms_force_err_n") is None or f.get("error") or a["rms_force_err_n"] < f["rms_force_err_n"]))
        med = [float(np.median([x.get("rms_force_err_n") if x.get("rms_force_err_n") is not None else np.inf
                                for x in col])) for col in zip(*at)]
        extremes[name] = {"k_n_per_m": k, "rows": len(at), "adaptive_better_rms": better,
                          "rms_median_n": {"adaptive": med[0], "fixed": med[1]}}
    return {"rows": len(pairs), "at_least_as_good": ge, "share": ge / len(pairs), "lost": lost,
            "extremes": extremes}


def _commit() -> str | None:
    """The source tree's commit (``+dirty`` with uncommitted changes), when it is a git checkout."""
    import subprocess

    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True,
                              text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."],
                               cwd=os.path.dirname(here), capture_output=True, text=True, timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return (head + ("+dirty" if dirty.strip() else "")) if head else None


def format_summary(s: dict) -> str:
    lines = [f"source {s['commit'] or 'unknown'}",
             f"summary: {s['cases']} episodes in {s['wall_s']:.0f} s wall on {s['cpus']} CPUs "
             f"({s['jobs']} jobs), "
             f"load avg {s['load_avg_1min_start']:.1f} -> {s['load_avg_1min_end']:.1f}"]
    names = {"adaptive": "adaptive controller", "fixed": "fixed gains (no adaptation)",
             "impedance": "plain impedance, fixed depth"}
    for d in DRIVERS:
        x = s[d]
        if not x["rows"]:
            continue
        med = x["rms_force_err_n_median"]
        mx = x["rms_force_err_n_max"]
        lines.append(
            f"  {names[d]:30s} rows passed {x['passed']}/{x['rows']}"
            + (f", errors {x['errors']}" if x["errors"] else "")
            + (f"; RMS sliding median {med:.3f} N, worst {mx:.3f} N" if med is not None else "")
            + f"; contact losses {x['contact_losses_total']}")
        lines.append("    targets met: " + ", ".join(f"{k} {v}" for k, v in x["targets_passed"].items()))
    c = s.get("adaptive_vs_fixed") or {}
    if c:
        lines.append(f"  adaptive vs fixed gains: at least as good (RMS and overshoot) in {c['at_least_as_good']}/"
                     f"{c['rows']} rows ({100 * c['share']:.0f} %)")
        for name, e in c["extremes"].items():
            m = e["rms_median_n"]
            lines.append(f"    {name} ({e['k_n_per_m']:g} N/m): adaptive better RMS in {e['adaptive_better_rms']}/"
                         f"{e['rows']} rows; median RMS {m['adaptive']:.3f} N adaptive, {m['fixed']:.3f} N fixed")
        for x in c["lost"]:
            lines.append(f"    fixed better: {x['surface']} k {x['k_n_per_m']:g} v {x['v_m_s']:g} "
                         f"delay {x['delay_ms']:g}: RMS a/f {_fmt(x['rms_n'][0])}/{_fmt(x['rms_n'][1])} N, "
                         "overshoot a/f "
                         f"{_fmt(x['overshoot_pct'][0], '{:+.1f}')}/{_fmt(x['overshoot_pct'][1], '{:+.1f}')} %")
    return "\n".join(lines)


def _fmt(v, fmt: str = "{:.3f}") -> str:
    return "-" if v is None else fmt.format(v)


def run_cases(todo: list[dict], jobs: int, config_path: str | None, overrides: list[str]) -> list[dict]:
    """Every case in ``jobs`` spawned worker processes, progress on stderr; rows in completion order."""
    if jobs < 1:
        raise ValueError("--jobs must be at least 1")
    rows: list[dict] = []
    print(f"touchteleop bench control: {len(todo)} episodes, {jobs} jobs ...", file=sys.stderr, flush=True)
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn"), initializer=_worker_init) as pool:
        futures = {pool.submit(run_case, c, config_path, overrides): c for c in todo}
        for n, fut in enumerate(as_completed(futures), 1):
            r = fut.result()
            rows.append(r)
            c = r["case"]
            print(f"  [{n}/{len(todo)}] {c['driver']:9s} {surface_label(c):14s} "
                  f"k {c['stiffness_n_per_m']:>6g} "
                  f"v {c['speed_m_s']:g} delay {c['delay_ms']:g}: {_verdict(r)}", file=sys.stderr, flush=True)
    return rows


def run(args: argparse.Namespace) -> int:
    todo = cases(args.quick)
    load0 = os.getloadavg()[0]
    commit = _commit()  # the source the episodes run, before anything can change it
    t0 = time.perf_counter()
    rows = run_cases(todo, args.jobs, args.config, list(args.set or []))
    index = {json.dumps(c, sort_keys=True): i for i, c in enumerate(todo)}
    surface_order = [surface_label({"surface": name, **extra}) for name, extra in SURFACES]
    rows.sort(key=lambda r: (surface_order.index(surface_label(r["case"])), r["case"]["stiffness_n_per_m"],
                             r["case"]["speed_m_s"], r["case"]["delay_ms"],
                             index.get(json.dumps(r["case"], sort_keys=True), 0)))
    wall = time.perf_counter() - t0
    s = summary(rows, wall, args.jobs, args.quick, (load0, os.getloadavg()[0]), commit)
    print(f"touchteleop bench control: {platform.machine()}, {os.cpu_count()} CPUs, "
          f"{'quick subset' if args.quick else 'full matrix'}; force = simulator contact force, "
          f"alignment vs analytic normal; '!' = target missed")
    from ..check.episode import TARGETS_TEXT

    print(f"\nadaptive controller (targets: {TARGETS_TEXT})")
    tables = [adaptive_table(rows), comparison_table(rows)]
    print(format_text(*tables[0]))
    print("\nbaselines beside it: a = adaptive, f = fixed gains (no adaptation), "
          "i = plain impedance at a fixed depth")
    print(format_text(*tables[1]))
    print()
    print(format_summary(s))
    if getattr(args, "markdown", False):
        for t in tables:
            print()
            print(format_markdown(*t))
    if getattr(args, "doc", None):
        from .control_doc import write

        written = write(args.doc, s, format_summary(s), format_markdown(*tables[1]), format_markdown(*tables[0]))
        print(f"wrote {written}", file=sys.stderr)
    if args.json:
        slim = [{k: v for k, v in r.items() if k != "scenario"} for r in rows]
        print(json.dumps(json_safe({"rows": slim, "summary": s}), allow_nan=False))
    return 0
