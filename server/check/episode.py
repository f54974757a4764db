"""One headless force-control episode, scored against the simulator's ground truth.

The same ``Controller`` and ``SimRobot`` the console runs, without the renderer, the web
server or the wall clock: the loop is read -> control -> command -> advance, 1 ms per step,
as in the runtime. The check command, the control benchmark and the tests all use it.

A scored episode (``run_scenario``) is

1. **approach**: the controller settles, tares, approaches at its own speed, touches, aligns
   and runs the stiffness-estimation ramp (the fixed-gain baseline skips the ramp), until it
   regulates the target force; the reference stays at the start point (the surface's centre,
   its crest when curved, so the estimate sees the spring's true k there);
2. **hold**: ``hold_s`` still at the touch point;
3. **lead_in**: the reference moves, at the sweep speed, half a stroke to one side;
4. **stroke**: a straight stroke of ``stroke_m`` back across the centre at the sweep speed,
   across the tilt axis of an incline and across the axis of a cylinder.

The reference moves on a trapezoidal speed profile (``REF_ACCEL_M_S2``), and each segment
waits at its end until the controller's own reference is there (the controller slows it on a
tight curve, ``curve_turn_max_deg_s``). What is scored is
the simulator's own account (``SimRobot.true_*``), never the controller's reading:

* ``k_true``: the spring stiffness (at the crest of a curved surface the normal stiffness is
  k; see ``touchteleop.sim.surfaces``); ``k_est`` the controller's estimate;
* ``peak_force_n``: the largest true contact force, sampled every step, from the start to
  the end of the first touch (the end of the align phase, before the estimation ramp);
  ``overshoot_pct`` = 100 (peak / F* - 1). It includes the impact impulse of the stiff
  contact accelerating the surface body (its ``surface.mass_kg``), a millisecond or two;
  ``peak_force_10ms_n`` is the peak of the 10 ms moving mean, for comparison;
* ``settle_s``: from the start of regulation until the true force enters the +-5 % band of
  F* for good, within the hold (null if it is outside the band at the end of the hold);
* ``rms_force_err_n``, ``max_force_err_n``: true force minus F* over lead-in and stroke;
* ``contact_losses``: the controller's own contact hysteresis applied to the true force:
  once contact is made (above ``contact.threshold_n`` for ``contact.dwell_on_s``), the
  number of times the true force stays below the release force ``contact.release_n`` for
  at least ``LOSS_MIN_S`` (contact must be made again before the next one counts);
  ``separated_ms`` is the total time with no contact at all after the first touch;
* ``align_err_deg_static``: angle between the tool axis and the analytic inward normal at the
  true contact point (the surface's displacement on its spring taken out), mean over the
  last ``STATIC_WINDOW_S`` of the hold; ``align_err_deg_sliding``: its maximum over lead-in
  and stroke (``..._sliding_mean`` its mean);
* ``speed_sliding_m_s``: the speed the tip slid at, the median of its travel over ``SPEED_WINDOW_S``
  windows while sliding (the curve governor's, where it slows the reference);
* ``max_torque_nm``, ``max_torque_rate_nm_s``: the largest applied joint torque (after the
  actuator limits) and its largest change per step, over the whole episode.

Besides the adaptive controller there are two baselines a user might otherwise use:
``fixed`` (the same controller with the estimator off: gains for its nominal stiffness) and
``impedance`` (``DepthImpedance``: plain Cartesian impedance pressing a fixed depth into the
surface as modelled).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from ..config import Config, load_config
from ..control.baseline import DepthImpedance
from ..control.controller import Controller, ControlOutput, home_configuration
from ..control.model import ArmModel
from ..sim.robot import SimRobot
from ..sim.surfaces import SurfaceGeometry
from .drivers import DRIVERS, LOCKS
from .truth_lock import install_lock

REF_ACCEL_M_S2 = 0.5  # reference acceleration at the start and end of each sweep segment
LOSS_MIN_S = 0.005  # a contact loss lasts at least this long (shorter gaps count in separated_ms)
PEAK_FILTER_S = 0.010  # peak_force_10ms_n: peak of the 10 ms moving mean (impact spikes averaged)
SPEED_WINDOW_S = 0.02  # sliding speed: the tip's travel over this long
ARRIVE_TIMEOUT_S = 2.0  # longest wait for the controller's reference to reach a segment's end
STATIC_WINDOW_S = 0.5  # static alignment: mean over the end of the hold
SETTLE_BAND = 0.05  # +-5 % of F*
IMPEDANCE_FIRST_TOUCH_S = 0.5  # its first touch: the descent plus this long at full depth


# ----- the episode -----------------------------------------------------------------------

@dataclass
class Episode:
    """Robot + driver (controller or baseline) stepped together, with ground-truth records.

    ``modes``, ``true_force_n`` and ``tip_z_m`` grow by one entry per step; with ``record``
    on, the per-step trace the scoring needs is kept too (label, alignment error, target).
    """

    cfg: Config
    robot: SimRobot
    controller: Controller | DepthImpedance
    ref_xy: np.ndarray
    record: bool = False
    label: str = "approach"
    last: ControlOutput | None = None
    modes: list[str] = field(default_factory=list)
    true_force_n: list[float] = field(default_factory=list)
    tip_z_m: list[float] = field(default_factory=list)
    tip_pos_m: list[np.ndarray] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    align_err_deg: list[float] = field(default_factory=list)
    target_force_n: list[float] = field(default_factory=list)
    max_torque_nm: np.ndarray = field(default_factory=lambda: np.zeros(7))
    max_torque_rate_nm_s: float = 0.0
    _prev_tau: np.ndarray | None = None

    @property
    def t_s(self) -> float:
        return float(self.robot.data.time)

    @property
    def phase(self) -> str:
        return self.last.phase if self.last is not None else "none"

    def step(self) -> ControlOutput:
        state = self.robot.read()
        out = self.controller.step(state, self.ref_xy)
        self.robot.command(out.tau_nm)
        self.robot.advance()
        self.last = out
        applied = self.robot.applied_torque_nm()
        self.max_torque_nm = np.maximum(self.max_torque_nm, np.abs(applied))
        if self._prev_tau is not None:
            rate = float(np.abs(applied - self._prev_tau).max()) / self.cfg.sim.timestep_s
            self.max_torque_rate_nm_s = max(self.max_torque_rate_nm_s, rate)
        self._prev_tau = applied
        self.modes.append(f"{out.mode}/{out.phase}")
        tip = self.robot.true_tip_pos()
        if self.record:
            normal_n, _, point = self.robot.true_contact()
            self.true_force_n.append(normal_n)
            self.labels.append(self.label)
            self.target_force_n.append(out.target_force_n)
            self.align_err_deg.append(alignment_error_deg(self.robot, point))
            self.tip_pos_m.append(tip)
        else:
            self.true_force_n.append(self.robot.true_contact_force_n())
        self.tip_z_m.append(float(tip[2]))
        return out

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.cfg.sim.timestep_s))):
            self.step()


def alignment_error_deg(robot: SimRobot, contact_point_m: np.ndarray) -> float:
    """Angle (deg) between the tool axis and the analytic inward normal at the contact point."""
    cos = float(np.clip(np.dot(robot.true_tool_axis(), robot.true_inward_normal(contact_point_m)), -1.0, 1.0))
    return math.degrees(math.acos(cos))


def new_episode(cfg: Config, driver: str = "adaptive", record: bool = False) -> Episode:
    """The robot at home (tool over the workspace centre) and a fresh driver."""
    if driver not in DRIVERS:
        raise ValueError(f"driver must be one of {DRIVERS}, not {driver!r}")
    arm = ArmModel(cfg)
    q0 = home_configuration(cfg, arm)
    robot = SimRobot(cfg, q0)
    if driver == "impedance":
        ctrl: Controller | DepthImpedance = DepthImpedance(cfg, arm, q0, robot.scene.surface)
    else:
        if driver == "fixed" and cfg.controller.estimator.enabled:
            raise ValueError("the fixed-gain baseline needs controller.estimator.enabled=false")
        ctrl = Controller(cfg, arm, q0)
    return Episode(cfg, robot, ctrl, arm.tip_pose(q0).translation[:2].copy(), record=record)


def run_until_regulate(cfg: Config, timeout_s: float, driver: str = "adaptive",
                       record: bool = False) -> Episode:
    """A new episode stepped until the driver regulates the target force."""
    ep = new_episode(cfg, driver, record)
    while ep.phase != "regulate":
        ep.step()
        if ep.t_s > timeout_s:
            raise AssertionError(f"no regulated contact within {timeout_s} s (mode {ep.modes[-1]})")
    return ep


# ----- a scored scenario -----------------------------------------------------------------

@dataclass
class Scenario:
    """What ``touchteleop check control`` runs; None keeps the configured value."""

    surface: str = "flat"
    angle_deg: float | None = None  # incline tilt
    axis_deg: float | None = None  # incline tilt axis / cylinder axis
    radius_m: float | None = None
    stiffness_n_per_m: float | None = None
    friction: float | None = None
    speed_m_s: float = 0.02
    delay_ms: float | None = None
    noise_n: float | None = None  # force noise std; torque noise scaled with it
    hold_s: float = 2.0
    stroke_m: float = 0.10
    driver: str = "adaptive"
    lock: str = "wrench"  # the surface lock: the controller's own, or one reading the truth (``truth_lock``)
    contact_timeout_s: float = 15.0

    def overrides(self, base: Config | None = None) -> list[str]:
        """Config overrides (``section.key=value``) for this scenario."""
        if self.driver not in DRIVERS:
            raise ValueError(f"driver must be one of {DRIVERS}, not {self.driver!r}")
        if self.lock not in LOCKS:
            raise ValueError(f"lock must be one of {LOCKS}, not {self.lock!r}")
        if self.lock != "wrench" and self.driver == "impedance":
            raise ValueError("the impedance baseline has no surface lock to replace")
        if self.speed_m_s <= 0 or self.stroke_m < 0 or self.hold_s < 0:
            raise ValueError("speed must be positive, stroke and hold not negative")
        out = [f"surface.type={self.surface}"]
        pairs = (("surface.incline_deg", self.angle_deg), ("surface.axis_deg", self.axis_deg),
                 ("surface.radius_m", self.radius_m), ("surface.stiffness_n_per_m", self.stiffness_n_per_m),
                 ("surface.friction", self.friction), ("sensor.delay_ms", self.delay_ms))
        out += [f"{k}={v}" for k, v in pairs if v is not None]
        if self.noise_n is not None:
            s = (base or Config()).sensor
            ratio = s.noise_torque_nm / s.noise_force_n if s.noise_force_n > 0 else 0.04
            out += [f"sensor.noise_force_n={self.noise_n}", f"sensor.noise_torque_nm={self.noise_n * ratio}"]
        if self.driver == "fixed":
            out.append("controller.estimator.enabled=false")
        return out

    def config(self, config_path: str | None = None, extra: list[str] | None = None) -> Config:
        base = load_config(config_path, extra)
        return load_config(config_path, list(extra or []) + self.overrides(base))


def sweep_direction(geo: SurfaceGeometry) -> np.ndarray:
    """Horizontal unit direction of the stroke: across the incline's tilt axis / the cylinder's axis."""
    return np.array([-geo.axis[1], geo.axis[0]])


def _segment(p0: np.ndarray, p1: np.ndarray, speed: float, accel: float, dt: float) -> list[np.ndarray]:
    """Reference points, one per step, from p0 to p1 on a trapezoidal speed profile."""
    dist = float(np.linalg.norm(p1 - p0))
    if dist == 0.0:
        return []
    v = min(speed, math.sqrt(dist * accel))
    t_acc = v / accel
    d_acc = 0.5 * accel * t_acc**2
    t_total = 2 * t_acc + (dist - 2 * d_acc) / v
    n = max(int(math.ceil(t_total / dt)), 1)
    pts = []
    for i in range(1, n + 1):
        t = min(i * dt, t_total)
        if t < t_acc:
            s = 0.5 * accel * t * t
        elif t <= t_total - t_acc:
            s = d_acc + v * (t - t_acc)
        else:
            s = dist - 0.5 * accel * (t_total - t) ** 2
        pts.append(p0 + (p1 - p0) * (s / dist))
    return pts


def run_scenario(cfg: Config, sc: Scenario) -> dict:
    """Run one scored episode (``cfg`` already carries the scenario's overrides)."""
    wall0 = time.perf_counter()
    ep = new_episode(cfg, sc.driver, record=True)
    install_lock(ep.controller, ep.robot, sc.lock)
    result: dict = {"scenario": asdict(sc), "error": None}
    try:
        while ep.phase != "regulate":
            ep.step()
            if ep.t_s > sc.contact_timeout_s or ep.last.mode == "estop":
                raise RuntimeError(f"no regulated contact within {sc.contact_timeout_s:g} s "
                                   f"(mode {ep.modes[-1]})")
        i_regulate = len(ep.labels)
        ep.label = "hold"
        ep.run(sc.hold_s)
        i_hold_end = len(ep.labels)
        geo = ep.robot.scene.surface
        centre, along = geo.crest_m[:2], sweep_direction(geo)
        start, end = centre - 0.5 * sc.stroke_m * along, centre + 0.5 * sc.stroke_m * along
        dt = cfg.sim.timestep_s
        for label, p0, p1 in (("lead_in", ep.ref_xy.copy(), start), ("stroke", start, end)):
            ep.label = label
            for p in _segment(p0, p1, sc.speed_m_s, REF_ACCEL_M_S2, dt):
                ep.ref_xy = p
                ep.step()
            for _ in range(int(ARRIVE_TIMEOUT_S / dt)):  # a reference slowed on a curve is still on its way
                if ep.controller.reference.arrived(p1):
                    break
                ep.step()
    except RuntimeError as exc:
        result["error"] = str(exc)
        i_regulate = i_hold_end = None
    result.update(score(ep, cfg, i_regulate, i_hold_end))
    result["sim_s"] = ep.t_s
    result["wall_s"] = time.perf_counter() - wall0
    return result


def count_losses(force_n: np.ndarray, make_n: float, make_steps: int, release_n: float,
                 loss_steps: int) -> int:
    """Contact losses in a force record, with the controller's hysteresis applied to the truth.

    Contact is made once the force stays above ``make_n`` for ``make_steps`` samples (so a
    one-step impact impulse does not make it); a loss is then a run of at least
    ``loss_steps`` samples below ``release_n``; contact must be made again before the next
    loss counts.
    """
    losses, run, made = 0, 0, False
    for f in force_n:
        if not made:
            run = run + 1 if f > make_n else 0
            if run >= make_steps:
                made, run = True, 0
            continue
        run = run + 1 if f < release_n else 0
        if run >= loss_steps:
            losses += 1
            made, run = False, 0
    return losses


def _moving_mean(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or x.size < n:
        return x
    c = np.cumsum(np.concatenate([[0.0], x]))
    return (c[n:] - c[:-n]) / n


def _finite(x) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def score(ep: Episode, cfg: Config, i_regulate: int | None, i_hold_end: int | None) -> dict:
    """Ground-truth figures of a recorded episode (see the module docstring)."""
    dt = cfg.sim.timestep_s
    target = cfg.controller.force.target_n
    force = np.asarray(ep.true_force_n)
    labels = np.asarray(ep.labels)
    align = np.asarray(ep.align_err_deg)
    k_true = cfg.surface.stiffness_n_per_m
    estimate = getattr(ep.controller, "estimate", None)
    k_est = estimate.stiffness_n_per_m if estimate is not None else None
    touched = np.flatnonzero(force > 0.0)
    i_touch = int(touched[0]) if touched.size else None

    # first touch: to the end of the align phase (controllers) / the descent plus a while (impedance)
    peak = peak_10ms = None
    if i_touch is not None:
        if isinstance(ep.controller, DepthImpedance):
            end = (i_regulate + int(IMPEDANCE_FIRST_TOUCH_S / dt)) if i_regulate is not None else len(force)
        else:
            later = [i for i, m in enumerate(ep.modes) if m in ("contact/estimate", "contact/regulate")]
            end = later[0] if later else len(force)
        first = force[:max(end, i_touch + 1)]
        peak = float(first.max())
        peak_10ms = float(_moving_mean(first, int(round(PEAK_FILTER_S / dt))).max())

    settle = None
    static = None
    if i_regulate is not None and i_hold_end is not None and i_hold_end > i_regulate:
        hold = force[i_regulate:i_hold_end]
        outside = np.flatnonzero(np.abs(hold - target) > SETTLE_BAND * target)
        if outside.size == 0:
            settle = 0.0
        elif outside[-1] < len(hold) - 1:
            settle = (outside[-1] + 1) * dt
        n_static = min(int(STATIC_WINDOW_S / dt), i_hold_end - i_regulate)
        static = float(align[i_hold_end - n_static:i_hold_end].mean())

    sliding = np.isin(labels, ("lead_in", "stroke"))
    rms = mx = align_slide = align_slide_mean = mean_slide = min_slide = speed_slide = None
    if sliding.any():
        err = force[sliding] - target
        rms, mx = float(np.sqrt(np.mean(err**2))), float(np.abs(err).max())
        mean_slide, min_slide = float(force[sliding].mean()), float(force[sliding].min())
        align_slide, align_slide_mean = float(align[sliding].max()), float(align[sliding].mean())
        tip = np.asarray(ep.tip_pos_m)[sliding]
        n = min(max(int(round(SPEED_WINDOW_S / dt)), 1), len(tip) - 1)
        speed_slide = float(np.median(np.linalg.norm(tip[n:] - tip[:-n], axis=1))) / (n * dt) if n > 0 else 0.0

    losses, separated_ms = 0, 0.0
    if i_touch is not None:
        after = force[i_touch:]
        separated_ms = float(np.count_nonzero(after <= 0.0) * dt * 1e3)
        contact = cfg.controller.contact
        losses = count_losses(after, contact.threshold_n, max(int(round(contact.dwell_on_s / dt)), 1),
                              contact.release_n, int(round(LOSS_MIN_S / dt)))
    machine = getattr(ep.controller, "machine", None)
    tau_max = np.asarray(cfg.controller.tau_max_nm)
    return {
        "driver": "impedance" if isinstance(ep.controller, DepthImpedance) else (
            "adaptive" if cfg.controller.estimator.enabled else "fixed"),
        "surface": cfg.surface.type,
        "incline_deg": cfg.surface.incline_deg if cfg.surface.type == "incline" else 0.0,
        "radius_m": cfg.surface.radius_m if cfg.surface.type in ("cylinder", "sphere") else None,
        "friction": cfg.surface.friction,
        "delay_ms": cfg.sensor.delay_ms,
        "noise_n": cfg.sensor.noise_force_n,
        "target_n": target,
        "k_true": k_true,
        "k_est": _finite(k_est),
        "k_err_pct": _finite(100.0 * (k_est / k_true - 1.0)) if k_est is not None else None,
        "peak_force_n": peak,
        "peak_force_10ms_n": peak_10ms,
        "overshoot_pct": _finite(100.0 * (peak / target - 1.0)) if peak is not None else None,
        "settle_s": settle,
        "rms_force_err_n": rms,
        "max_force_err_n": mx,
        "mean_force_sliding_n": mean_slide,
        "min_force_sliding_n": min_slide,
        "speed_sliding_m_s": speed_slide,
        "contact_losses": losses,
        "separated_ms": separated_ms,
        "controller_losses": machine.losses if machine is not None else None,
        "align_err_deg_static": static,
        "align_err_deg_sliding": align_slide,
        "align_err_deg_sliding_mean": align_slide_mean,
        "max_torque_nm": float(ep.max_torque_nm.max()),
        "max_torque_ratio": float((ep.max_torque_nm / tau_max).max()),
        "max_torque_rate_nm_s": ep.max_torque_rate_nm_s,
        "estop": any(m.startswith("estop") for m in ep.modes),
        "first_touch_s": i_touch * dt if i_touch is not None else None,
        "regulate_s": i_regulate * dt if i_regulate is not None else None,
    }


# ----- the targets ---------------------------------------------------------------

def targets(r: dict) -> dict[str, tuple[float | None, bool | None]]:
    """Each target: (limit, passed); passed None where it does not apply or was not measured."""
    k = r["k_true"]
    curved = r["surface"] in ("cylinder", "sphere")
    rms_lim = rms_limit_n(k, r["scenario"]["speed_m_s"])
    k_lim = 10.0 if k <= 10000 else 30.0
    align_lim = 5.0 if curved else 3.0

    def le(value, limit):
        return None if value is None else bool(value <= limit)

    return {
        "rms_force_err_n": (rms_lim, le(r["rms_force_err_n"], rms_lim)),
        "overshoot_pct": (20.0, le(r["overshoot_pct"], 20.0)),
        "contact_losses": (0, None if r["error"] else bool(r["contact_losses"] == 0)),
        "k_err_pct": (k_lim, le(abs(r["k_err_pct"]), k_lim) if r["k_err_pct"] is not None else None),
        "align_err_deg_static": (align_lim, le(r["align_err_deg_static"], align_lim)),
        "align_err_deg_sliding": (align_lim, le(r["align_err_deg_sliding"], align_lim)),
    }


TARGETS_TEXT = ("RMS force error while sliding <= 0.1 N up to 10 kN/m and <= 0.2 N above at up to 0.05 m/s, "
                "<= 0.3 N at 0.1 m/s; first-contact overshoot <= 20 % over F* = 5 N; zero contact losses; "
                "|k_est / k - 1| <= 10 % up to 10 kN/m and <= 30 % above; alignment <= 3 deg on flat and "
                "inclined, <= 5 deg on curved surfaces")


def rms_limit_n(stiffness_n_per_m: float, speed_m_s: float) -> float:
    """Sliding RMS force error target: 0.1 N up to 10 kN/m and 0.2 N above at up to 0.05 m/s, 0.3 N faster."""
    if speed_m_s > 0.05 + 1e-9:
        return 0.3
    return 0.1 if stiffness_n_per_m <= 10000 else 0.2


def passed(r: dict) -> bool:
    """A run passes when it finished and every target that applies to it passed."""
    if r["error"]:
        return False
    checks = targets(r)
    if r["driver"] == "adaptive" and checks["k_err_pct"][1] is None:
        return False  # the adaptive controller must produce an estimate
    return all(ok is not False for _, ok in checks.values())
