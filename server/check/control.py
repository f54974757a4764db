"""``touchteleop check control``: try a surface with the force controller, headless.

One episode (``touchteleop.check.episode``): approach, the stiffness-estimation ramp, a
still hold, then a sweep across the surface at the given speed, scored against the
simulator's ground truth (its contact force, contact point and the analytic surface
normal), not the controller's own reading. Prints a table with the issue's targets marked,
and with ``--json`` one JSON object on the last line of stdout.
"""

from __future__ import annotations

import argparse
import json
import math

# the episode module imports MuJoCo and Pinocchio: only when a check runs, not to build the CLI
from .drivers import DRIVERS, LOCKS

# (label, key, format, unit)
ROWS: tuple[tuple[str, str, str, str], ...] = (
    ("true stiffness", "k_true", "{:.0f}", "N/m"),
    ("estimated stiffness", "k_est", "{:.0f}", "N/m"),
    ("stiffness error", "k_err_pct", "{:+.1f}", "%"),
    ("first-contact peak force", "peak_force_n", "{:.2f}", "N"),
    ("  overshoot over F*", "overshoot_pct", "{:+.1f}", "%"),
    ("  peak of the 10 ms mean", "peak_force_10ms_n", "{:.2f}", "N"),
    ("settling time to +-5 %", "settle_s", "{:.3f}", "s"),
    ("RMS force error, sliding", "rms_force_err_n", "{:.3f}", "N"),
    ("max force error, sliding", "max_force_err_n", "{:.3f}", "N"),
    ("mean / min force, sliding", ("mean_force_sliding_n", "min_force_sliding_n"), "{:.2f} / {:.2f}", "N"),
    ("tip speed, sliding (median)", "speed_sliding_m_s", "{:.3f}", "m/s"),
    ("contact losses", "contact_losses", "{:d}", ""),
    ("  time without contact", "separated_ms", "{:.0f}", "ms"),
    ("  losses the controller saw", "controller_losses", "{:d}", ""),
    ("alignment error, static", "align_err_deg_static", "{:.2f}", "deg"),
    ("alignment error, sliding max", "align_err_deg_sliding", "{:.2f}", "deg"),
    ("alignment error, sliding mean", "align_err_deg_sliding_mean", "{:.2f}", "deg"),
    ("peak joint torque", "max_torque_nm", "{:.1f}", "N m"),
    ("  share of the joint's limit", "max_torque_ratio", "{:.2f}", ""),
    ("peak torque rate", "max_torque_rate_nm_s", "{:.0f}", "N m/s"),
    ("sim / wall time", ("sim_s", "wall_s"), "{:.1f} / {:.1f}", "s"),
)

TARGET_TEXT = {
    "rms_force_err_n": "<= {:g} N",
    "overshoot_pct": "<= {:g} %",
    "contact_losses": "= {:g}",
    "k_err_pct": "|.| <= {:g} %",
    "align_err_deg_static": "<= {:g} deg",
    "align_err_deg_sliding": "<= {:g} deg",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--surface", choices=["flat", "incline", "cylinder", "sphere"], default="flat")
    p.add_argument("--angle", type=float, metavar="DEG", help="incline tilt (default: config, 15)")
    p.add_argument("--axis", type=float, metavar="DEG",
                   help="horizontal axis of the tilt or the cylinder, from world x toward y (default 0)")
    p.add_argument("--radius", type=float, metavar="M", help="cylinder or sphere radius (default 0.2)")
    p.add_argument("--stiffness", type=float, metavar="N_PER_M",
                   help="surface normal stiffness (default 2000)")
    p.add_argument("--friction", type=float, metavar="MU", help="Coulomb friction (default 0.3)")
    p.add_argument("--speed", type=float, default=0.02, metavar="M_PER_S", help="sweep speed (default 0.02)")
    p.add_argument("--delay-ms", type=float, metavar="MS", help="F/T sensing delay (default 0)")
    p.add_argument("--noise", type=float, metavar="N",
                   help="F/T force noise std; torque noise scales with it")
    p.add_argument("--hold", type=float, default=2.0, metavar="S",
                   help="still hold before the sweep (default 2)")
    p.add_argument("--stroke", type=float, default=0.10, metavar="M",
                   help="sweep stroke length across the centre (default 0.10)")
    p.add_argument("--controller", choices=DRIVERS, default="adaptive",
                   help="adaptive (default), or a baseline: fixed gains, plain depth impedance")
    p.add_argument("--lock", choices=LOCKS, default="wrench",
                   help="surface lock: the controller's own (wrench), or, to see what bounds the accuracy, one "
                   "reading the simulator's true normal or setting the reference to it while sliding (sim only)")
    p.add_argument("--robot", choices=["sim", "fr3", "panda"], default="sim",
                   help="sim (default: scored against the simulator's truth) or a real arm / the stand-in (measured)")
    p.add_argument("--robot-ip", help="the arm's address (fr3, panda)")
    p.add_argument("--ft", metavar="URL", help="the wrist F/T sensor: netft://HOST[:PORT] or franka://")
    p.add_argument("--json", action="store_true", help="print one JSON object on the last line")


def scenario_from_args(args: argparse.Namespace):
    from .episode import Scenario

    return Scenario(
        surface=args.surface, angle_deg=args.angle, axis_deg=args.axis, radius_m=args.radius,
        stiffness_n_per_m=args.stiffness, friction=args.friction, speed_m_s=args.speed,
        delay_ms=args.delay_ms, noise_n=args.noise, hold_s=args.hold, stroke_m=args.stroke,
        driver=args.controller, lock=args.lock,
    )


def _cell(value, fmt: str) -> str:
    vals = value if isinstance(value, tuple) else (value,)
    if any(v is None for v in vals):
        return "n/a"
    try:
        return fmt.format(*vals)
    except (ValueError, TypeError):
        return " / ".join(str(v) for v in vals)


def format_table(r: dict) -> str:
    from .episode import passed, targets

    s = r["scenario"]
    geom = ""
    if r["surface"] == "incline":
        geom = f" {r['incline_deg']:g} deg"
    elif r["radius_m"] is not None:
        geom = f" R {r['radius_m']:g} m"
    lines = [
        f"touchteleop check control: {r['driver']} controller, {r['surface']}{geom}, "
        f"k {r['k_true']:g} N/m, mu {r['friction']:g}, sweep {s['stroke_m']:g} m at {s['speed_m_s']:g} m/s, "
        f"hold {s['hold_s']:g} s, F/T delay {r['delay_ms']:g} ms, noise {r['noise_n']:g} N, "
        f"F* {r['target_n']:g} N",
        "force is the simulator's contact force; alignment against the analytic surface normal",
    ]
    if r["error"]:
        lines.append(f"episode failed: {r['error']}")
    checks = targets(r)
    lines.append(f"{'':34s}{'value':>16s} {'unit':6s} {'target':>16s}  result")
    for label, keys, fmt, unit in ROWS:
        value = tuple(r[k] for k in keys) if isinstance(keys, tuple) else r[keys]
        target, verdict = "", ""
        if isinstance(keys, str) and keys in checks:
            limit, ok = checks[keys]
            target = TARGET_TEXT[keys].format(limit)
            verdict = "n/a" if ok is None else ("pass" if ok else "FAIL")
        lines.append(f"{label:34s}{_cell(value, fmt):>16s} {unit:6s} {target:>16s}  {verdict}")
    lines.append(f"overall: {'pass' if passed(r) else 'FAIL'}")
    return "\n".join(lines)


def json_safe(v):
    """Floats rounded for the JSON line; a figure that could not be measured becomes null."""
    if isinstance(v, float):
        return round(v, 5) if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    return v


def run(args: argparse.Namespace) -> int:
    if getattr(args, "robot", "sim") != "sim":
        if getattr(args, "lock", "wrench") != "wrench":
            raise ValueError("--lock reads the simulator's ground truth: it runs with --robot sim only")
        from .hardware import run as run_hardware

        return run_hardware(args, list(getattr(args, "set", None) or []))
    from .episode import passed, run_scenario, targets

    sc = scenario_from_args(args)
    cfg = sc.config(getattr(args, "config", None), list(getattr(args, "set", None) or []))
    r = run_scenario(cfg, sc)
    r["targets"] = {k: {"limit": lim, "pass": ok} for k, (lim, ok) in targets(r).items()}
    r["pass"] = passed(r)
    print(format_table(r), flush=True)
    if args.json:
        print(json.dumps(json_safe(r), allow_nan=False))
    return 1 if r["error"] else 0
