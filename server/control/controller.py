"""The force controller: numbers in (joint state, wrist wrench, x-y reference), torques out.

One ``step`` per control period. The wrench is weight-compensated, tared over the first
``tare_s`` in free space (which also measures the force noise), low-pass filtered, and turned
into the normal force F_n = f . e_n along the task frame's pressing direction e_n (the
reference tool axis); the surface lock reads the contact normal from it with the tool's inertia
(m a and I alpha from the model's motion) taken out as well. The mode machine (``contact``)
decides what drives the normal depth reference z_d:

* free: hover ``hover_height_m`` above the nominal surface height, tool straight down;
* approach: z_d moves along e_n at ``approach_speed_m_s``;
* contact / align: hold ``align_force_n`` and turn the tool onto the contact normal;
* contact / estimate: down from the align force to the ramp's start (at the ramp's rate, then
  ``ramp_settle_s`` still), the force ramp of the stiffness estimator, then gains from k_est;
  until then the gains are the prior's, which hold the stability bound on every stiffness the
  controller accepts (``gains``, ``bound``); with the estimator off they stay;
* contact / regulate: the admittance holds F* (or its profile) while the operator steers, and stops
  its reference while the force reads under the release threshold (no chasing a surface that went);
* hold: after a contact loss, back off ``retract_m`` and stand still, then re-approach;
* estop: gravity and joint braking only (latched).

The tangential reference is the operator's x-y (limited and filtered by ``reference``), frozen at
the touch point while aligning and estimating so the estimate sees indentation only; the
tangential impedance damps the tip's velocity against the reference's. The orientation follows
the surface lock's reference with its turn rate fed forward, and the joints' nominal
friction is fed forward along the reference's motion (``friction``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..robot.interface import RobotLimits, RobotState
from .admittance import NormalAdmittance, NormalGains
from .alignment import SurfaceAlignment
from .bound import LoopTiming
from .contact import Mode, ModeMachine, Phase
from .filters import LowPass, RunningStats
from .gains import GainSchedule
from .governor import CurveGovernor, CurveLimit
from .hybrid import HybridTorque
from .limits import TorqueLimiter
from .model import ArmModel
from .reference import TangentialReference
from .stiffness import EstimationError, StiffnessEstimate, StiffnessEstimator
from .vec import cross3
from .wrench import ToolCompensation

log = logging.getLogger("touchteleop.control")

TOOL_DOWN = np.diag([1.0, -1.0, -1.0])  # tool z along world -z, hand x along world x


@dataclass
class ControlOutput:
    tau_nm: np.ndarray
    tip_pos_m: np.ndarray
    tip_rot: np.ndarray
    ref_pos_m: np.ndarray
    mode: str = Mode.FREE.value
    phase: str = Phase.NONE.value
    normal_force_n: float = 0.0  # measured (filtered) force along e_n, positive pressing
    target_force_n: float = 0.0
    in_contact: bool = False
    pressing_axis: np.ndarray | None = None  # e_n, world: the estimated inward surface normal
    wrench_tool: np.ndarray | None = None  # contact wrench, sensor frame (N, N m)
    tilt_deg: float = 0.0  # alignment error the controller measures
    k_est_n_per_m: float | None = None
    gains: NormalGains | None = None
    curve_speed_m_s: float | None = None  # the curve governor holds the reference to this speed (None: it does not)


def _wrench_filter_s(cfg: Config) -> float:
    return 1.0 / (2.0 * math.pi * cfg.controller.force.wrench_filter_hz)


def gain_schedule(cfg: Config, model: ArmModel, q_rad: np.ndarray) -> GainSchedule:
    """The stable normal gains for this arm at ``q_rad`` and this sensor. Solving the table takes
    0.6 s here, so a robot loop solves it before its first period, never inside one: a real arm
    stops after 20 missed 1 ms packets."""
    c = cfg.controller
    timing = LoopTiming.from_seconds(cfg.sim.timestep_s, c.force.sensing_delay_max_s, _wrench_filter_s(cfg))
    mass_kg = model.compute(q_rad, np.zeros(model.nq)).apparent_mass_kg(TOOL_DOWN[:, 2])
    return GainSchedule(c.force, mass_kg, timing)


class Controller:
    """Hybrid impedance-admittance force controller with adaptive stiffness; no MuJoCo, no HTTP."""

    def __init__(self, cfg: Config, model: ArmModel, q0_rad: np.ndarray, limits: RobotLimits | None = None,
                 tau0_nm: np.ndarray | None = None, gains: GainSchedule | None = None) -> None:
        """``limits``: the arm's own joint and torque limits (default: the model's joint range, the config's
        torque); ``tau0_nm``: the torque the arm applies now (default: holding still at ``q0_rad``);
        ``gains``: the schedule solved beforehand (default: solved here, see ``gain_schedule``)."""
        self.cfg = cfg
        c = cfg.controller
        self.dt_s = cfg.sim.timestep_s
        self.model = model
        q_lower, q_upper = (limits.q_lower_rad, limits.q_upper_rad) if limits else (model.q_lower, model.q_upper)
        self.torque_law = HybridTorque(c, q0_rad, q_lower, q_upper)
        arm = model.compute(q0_rad, np.zeros(model.nq))
        # starts from the torque the arm holds still with: gravity, or zero where the robot adds it
        self.limiter = TorqueLimiter(c, self.dt_s, arm.gravity_nm if tau0_nm is None else tau0_nm, limits)
        self.compensation = ToolCompensation(cfg)
        # the tool centre point to the tool's centre of mass, sensor axes
        self._com_from_centre_m = self.compensation.com_m - np.array([0.0, 0.0, model.centre_offset_m])
        self._tool_velocity: np.ndarray | None = None  # (v_com, omega) of the last period, world
        self._no_inertia = np.zeros(6)
        self._turn_rate_filter = LowPass(c.rot_feedforward_filter_s, self.dt_s)
        self._ref_xy_prev: np.ndarray | None = None  # filtered tangential reference of the last period
        self._jac_damping = 1e-6 * np.eye(6)  # regularises the least-norm inverse of the Jacobian
        self._v_ref = np.zeros(6)
        self._tare = RunningStats(6)
        self._noise = RunningStats(1)
        self.tared = False
        self.force_noise_std_n = 0.0
        wrench_filter_s = _wrench_filter_s(cfg)
        self._wrench_filter = LowPass(wrench_filter_s, self.dt_s)
        self._inertia_filter = LowPass(wrench_filter_s, self.dt_s)
        self.machine = ModeMachine(c.contact, c.estimator.enabled, math.radians(c.align.aligned_deg), self.dt_s)
        self.alignment = SurfaceAlignment(c.align, alignment_lever_m(cfg), cfg.tool.contact_radius_m, self.dt_s,
                                          TOOL_DOWN, 1.0 / c.curve_radius_min_m)
        self.gain_schedule = gains if gains is not None else gain_schedule(cfg, model, q0_rad)
        self.admittance = NormalAdmittance(self.gain_schedule.prior, c.force)
        self.estimator = StiffnessEstimator(c.estimator)
        self.estimate: StiffnessEstimate | None = None
        self.hover_z_m = centre_height_m(cfg, c.hover_height_m)
        self._surface_centre_z_m = centre_height_m(cfg, 0.0)  # the centre with the tip on the nominal surface
        self.admittance.hold(-self.hover_z_m)
        self.reference = TangentialReference(c, arm.centre_pos_m[:2], self.dt_s)
        self.governor = CurveGovernor(c)
        self._curve_speed_m_s: float | None = None  # the governor's limit while it holds the reference back
        self._hold_xy: np.ndarray | None = None
        self._retract_z_m = 0.0  # where a hold backs off to (depth)
        self._prev = (Mode.FREE, Phase.NONE)
        self._target_n = 0.0
        self._target_from_n = 0.0
        self._approach_start_m = 0.0
        self._estimate_t0 = 0.0
        self._regulate_t0 = 0.0
        self._engage_requested = c.contact.auto_engage

    # ----- commands ---------------------------------------------------------------------
    def engage(self) -> None:
        """Ask for the approach (it starts once the sensor is tared)."""
        self._engage_requested = True

    def disengage(self, t_s: float) -> None:
        """Back to free hover (the tool rises at the approach speed)."""
        self._engage_requested = False
        self.machine.disengage(t_s)

    @property
    def mode(self) -> Mode:
        return self.machine.mode

    @property
    def phase(self) -> Phase:
        return self.machine.phase

    # ----- the control period -----------------------------------------------------------
    def step(self, state: RobotState, ref_xy_m: np.ndarray) -> ControlOutput:
        c = self.cfg.controller
        t, q, dq = state.t_s, state.q_rad, state.dq_rad_s
        arm = self.model.compute(q, dq)
        twist = arm.jacobian @ dq
        inertial = self._tool_inertia(arm, twist)
        wrench = self._contact_wrench(t, state.wrench_sensor, arm.sensor_rot, inertial)
        force_w = arm.sensor_rot @ wrench[:3]
        axis = self.alignment.axis.copy()
        f_n = float(force_w @ axis)
        # the surface lock reads the normal from the wrench with the tool's inertia taken out; the
        # force loop keeps the reading as it is: the inertia is computed now and the reading is
        # delay_ms old, and at a contact's ringing frequency that mismatch feeds a phase-free
        # acceleration into the loop (on stiff surfaces with a sensing delay the force error grows)
        align_wrench = wrench - self._inertia_filter(inertial) if self.tared else wrench
        align_force_w, align_moment_w = arm.sensor_rot @ align_wrench[:3], arm.sensor_rot @ align_wrench[3:]
        z, zd = float(axis @ arm.centre_pos_m), float(axis @ twist[:3])

        if self.machine.mode != Mode.ESTOP and self.torque_law.guard.must_stop(q, dq):
            log.error("joint speed over %.2f rad/s: emergency stop", c.dq_estop_rad_s)
            self.machine.estop(t)
        if self.machine.mode == Mode.ESTOP:
            tau = self.torque_law.stop_torque(arm, dq, c.dq_damping_nms_rad)
            return self._output(self.limiter.apply(tau), arm, arm.tip_pos_m, f_n, wrench)
        if self.machine.mode == Mode.FREE and self._engage_requested and self.tared \
                and t >= c.contact.engage_delay_s:
            self.machine.engage(t)
        travel = z - self._approach_start_m
        self.machine.update(t, f_n, travel, self.alignment.tilt_rad)
        self._on_transition(t, arm, z, f_n)
        self.alignment.begin_period()
        self._run_mode(t, arm, twist, z, f_n, align_force_w, align_moment_w)

        new_axis = self.alignment.axis  # alignment may have turned it: re-anchor the depth
        self.admittance.shift(float((new_axis - axis) @ arm.centre_pos_m))
        z, zd = float(new_axis @ arm.centre_pos_m), float(new_axis @ twist[:3])
        f_pd = self.admittance.pd_force(z, zd)
        ref_xy = self._tangential_ref(ref_xy_m)
        pos_ref = np.array([ref_xy[0], ref_xy[1], arm.centre_pos_m[2]])
        omega_ff = self._turn_rate_filter(self.alignment.omega_ref_rad_s) if c.rot_feedforward else None
        v_ref = self._reference_twist(ref_xy, new_axis, omega_ff)
        vel_ff = v_ref[:3] if c.ref_velocity_feedforward else None
        task = self.torque_law.wrench(arm, twist, new_axis, pos_ref, self.alignment.rot_ref, f_pd, omega_ff, vel_ff)
        jac = arm.jacobian
        dq_desired = jac.T @ np.linalg.solve(jac @ jac.T + self._jac_damping, v_ref)
        tau = self.limiter.apply(self.torque_law.torque(arm, q, dq, task, dq_desired))
        ref_point = pos_ref + (self.admittance.z_d - z + self.cfg.tool.contact_radius_m) * new_axis  # its lowest point
        return self._output(tau, arm, ref_point, float(force_w @ new_axis), wrench)

    # ----- pieces -----------------------------------------------------------------------
    def _reference_twist(self, ref_xy: np.ndarray, axis: np.ndarray, omega_ff: np.ndarray | None) -> np.ndarray:
        """Twist (world) of the reference motion: the tangential reference's velocity, across the
        pressing axis, and the orientation's feed-forward turn rate.

        The tangential impedance damps the tip's velocity against it, and the joint friction is
        compensated along its joint motion (least norm) rather than along the measured velocity,
        which would feed energy in wherever the plant's friction is below the nominal (the
        compensation's slope at rest acts as negative damping) and chatter about zero speed.
        """
        v_ref = self._v_ref
        v_ref[:] = 0.0
        if self._ref_xy_prev is not None:
            v_ref[:2] = (ref_xy - self._ref_xy_prev) / self.dt_s
            v_ref[:3] -= float(v_ref[:3] @ axis) * axis
        self._ref_xy_prev = ref_xy.copy()
        if omega_ff is not None:
            v_ref[3:] = omega_ff
        return v_ref

    def _tool_inertia(self, arm, twist: np.ndarray) -> np.ndarray:
        """The tool's inertial wrench in the reading (sensor frame), from the model's motion.

        The accelerations are backward differences of the tool's velocities: the reading was
        taken over the period that ends now, at the acceleration that period had.
        """
        if not self.cfg.controller.force.tool_inertia_compensation:
            return self._no_inertia
        omega = twist[3:]
        v_com = twist[:3] + cross3(omega, arm.sensor_rot @ self._com_from_centre_m)
        prev, self._tool_velocity = self._tool_velocity, np.concatenate([v_com, omega])
        if prev is None:
            return self._no_inertia
        acc = (self._tool_velocity - prev) / self.dt_s
        return self.compensation.inertial_wrench(arm.sensor_rot, acc[:3], omega, acc[3:])

    def _contact_wrench(self, t: float, raw: np.ndarray, rot: np.ndarray, inertial: np.ndarray) -> np.ndarray:
        """Weight-compensated, tared, filtered contact wrench (sensor frame); the tare also takes the
        inertia out (the arm settles while it averages)."""
        if not self.tared:
            self._tare.add(self.compensation.weight_compensated(raw, rot) - inertial)
            if t >= self.cfg.controller.contact.tare_s:
                self.compensation.set_bias(self._tare.mean)
                self._wrench_filter.reset(np.zeros(6))
                self.tared = True
            return np.zeros(6)
        filtered = self._wrench_filter(self.compensation.contact_wrench(raw, rot))
        if self.machine.mode == Mode.FREE:  # noise of the filtered normal force, contact-free
            self._noise.add(filtered[2:3])
            self.force_noise_std_n = float(self._noise.std[0])
        return filtered

    def _on_transition(self, t: float, arm, z: float, f_n: float) -> None:
        c = self.cfg.controller
        now = (self.machine.mode, self.machine.phase)
        if now == self._prev:
            return
        mode, phase = now
        log.info("mode %s/%s -> %s/%s at t=%.3f s (F_n %.2f N)", *(m.value for m in self._prev),
                 mode.value, phase.value, t, f_n)
        if mode == Mode.APPROACH:
            self._approach_start_m = z
            self._hold_xy = None
        elif mode == Mode.HOLD:
            # stop pressing where the tool is, then walk back off (``_run_mode``): a step back would be clipped
            # to the inner PD's force limit, 1 mm at 20 kN/m
            self.admittance.hold(z)
            self._retract_z_m = z - c.contact.retract_m
            self._hold_xy = arm.centre_pos_m[:2].copy()
        elif mode == Mode.FREE:
            self._hold_xy = None
            self.admittance.hold(self.admittance.z_d)
        elif mode == Mode.CONTACT:
            if self._prev[0] != Mode.CONTACT:
                self.governor.start(self.alignment.sliding_s)
            if self._prev[0] == Mode.APPROACH:  # bumpless: z_d stays, the descent stops
                self.admittance.reset(self.admittance.z_d)
                self.admittance.z0 = z
                self._target_n = f_n
            if phase in (Phase.ALIGN, Phase.ESTIMATE) and self._hold_xy is None:
                self._hold_xy = arm.centre_pos_m[:2].copy()
            if phase == Phase.ESTIMATE:
                self.estimator.reset()
                e = c.estimator
                rate = (e.ramp_end_n - e.ramp_start_n) / e.ramp_s
                self._estimate_t0 = t + abs(self._target_n - e.ramp_start_n) / rate + e.ramp_settle_s
            elif phase == Phase.REGULATE:
                self._hold_xy = None
                self._regulate_t0 = t
                self._target_from_n = self._target_n = f_n  # from the force as it is: on soft surfaces it lags the ramp
        self._prev = now

    def _run_mode(self, t: float, arm, twist: np.ndarray, z: float, f_n: float,
                  force_w: np.ndarray, moment_w: np.ndarray) -> None:
        c = self.cfg.controller
        mode, phase = self.machine.mode, self.machine.phase
        dt = self.dt_s
        if mode == Mode.FREE:
            self._target_n = 0.0
            hover = np.array([arm.centre_pos_m[0], arm.centre_pos_m[1], self.hover_z_m])
            self._walk_depth_to(float(self.alignment.axis @ hover))
            return
        if mode == Mode.APPROACH:
            self.admittance.move(self._approach_speed(arm), dt)
            return
        if mode == Mode.HOLD:
            self._walk_depth_to(self._retract_z_m)
            return
        if phase == Phase.ALIGN:
            self._target_n = self._toward(self._target_n, c.contact.align_force_n)
            self.alignment.update(force_w, moment_w, arm.tip_rot[:, 2], twist[:3], c.align.rate_gain_1_s,
                                  may_slide=False)
        elif phase == Phase.ESTIMATE:
            if t < self._estimate_t0:  # first down from align_force_n to the ramp's start, and settle
                self._target_n = self._toward(self._target_n, c.estimator.ramp_start_n)
            else:
                self._target_n = self._ramp_target(t)
                self.estimator.add(t, f_n, z - self.admittance.z0)
            e = c.estimator
            elapsed = t - self._estimate_t0
            if (elapsed >= e.ramp_s and f_n >= e.ramp_end_n) or elapsed >= e.ramp_s + e.ramp_hold_max_s:
                self._finish_estimation(t, arm, z)
        else:
            previous_n = self._target_n
            self._target_n = self._regulate_target(t)
            self.alignment.update(force_w, moment_w, arm.tip_rot[:, 2], twist[:3], c.align.still_gain_1_s,
                                  stiffness_n_per_m=self.estimate.stiffness_n_per_m if self.estimate else None,
                                  curve_learnt=not self.governor.unknown(self.alignment.sliding_s))
            if f_n < c.contact.release_n:  # the surface went away or bounced off: no chasing it while the mode
                self.admittance.pause()  # machine decides (a stiff inner loop follows a chase at full speed)
            else:
                self.admittance.step_force(self._target_n - f_n, dt, self._target_depth_rate(previous_n))
            return
        self.admittance.step_force(self._target_n - f_n, dt)

    def _walk_depth_to(self, z_m: float) -> None:
        """Move the depth reference toward a depth and hold it there: out at the lift speed, in at the approach's."""
        c = self.cfg.controller.contact
        err = z_m - self.admittance.z_d
        speed = c.lift_speed_m_s if err < 0 else c.approach_speed_m_s
        step = min(abs(err), speed * self.dt_s)
        self.admittance.hold(self.admittance.z_d + math.copysign(step, err))

    def _target_depth_rate(self, previous_n: float) -> float:
        """The depth rate (m/s) a moving force target asks for once the surface is known: dF*/dt times the
        compliance of the inner spring K_p in series with k_est. Fed forward, the drift integral need not
        learn the blend to F* (and unlearn it after, undershooting: -0.25 N at the end of a 0.5 s hold on
        a 30 deg incline); before an estimate the compliance is unknown and nothing is fed."""
        if self.estimate is None:
            return 0.0
        g = self.admittance.gains
        return (self._target_n - previous_n) / self.dt_s * (1.0 / g.kp_n_per_m + 1.0 / self.estimate.stiffness_n_per_m)

    def _approach_speed(self, arm) -> float:
        """The first approach descends fast until its depth reference is ``approach_slow_zone_m`` above
        the nominal surface, then slowly to the contact (the impact peak goes as the speed); once the
        surface is known, or where it is not below, every approach is slow."""
        c = self.cfg.controller.contact
        if not self.machine.surface_known:
            nominal = np.array([arm.centre_pos_m[0], arm.centre_pos_m[1], self._surface_centre_z_m])
            if float(self.alignment.axis @ nominal) - self.admittance.z_d > c.approach_slow_zone_m:
                return c.approach_fast_speed_m_s
        return c.approach_speed_m_s

    def _toward(self, value: float, goal: float) -> float:
        """Move a force target toward a goal at the rate of the estimation ramp."""
        e = self.cfg.controller.estimator
        step = (e.ramp_end_n - e.ramp_start_n) / e.ramp_s * self.dt_s
        return value + max(-step, min(step, goal - value))

    def _ramp_target(self, t: float) -> float:
        e = self.cfg.controller.estimator
        s = min((t - self._estimate_t0) / e.ramp_s, 1.0)
        return e.ramp_start_n + s * (e.ramp_end_n - e.ramp_start_n)

    def _regulate_target(self, t: float) -> float:
        """F* (or its profile), reached by a linear blend over ``profile_ramp_s``."""
        f = self.cfg.controller.force
        elapsed = t - self._regulate_t0
        goal = f.target_n
        if f.target_profile:
            knots = np.asarray(f.target_profile, dtype=float)
            goal = float(np.interp(elapsed, knots[:, 0], knots[:, 1]))
        s = min(elapsed / self.cfg.controller.contact.profile_ramp_s, 1.0)
        return self._target_from_n + s * (goal - self._target_from_n)

    def _finish_estimation(self, t: float, arm, z: float) -> None:
        try:
            self.estimate = self.estimator.estimate(self.force_noise_std_n)
            mass = arm.apparent_mass_kg(self.alignment.axis)
            gains = self.gain_schedule.for_stiffness(self.estimate.stiffness_n_per_m, mass)
            log.info("k_est %.0f N/m (bands %s, %d samples); M %.2f kg -> Kp %.0f N/m, Kd %.1f N s/m, "
                     "B_a %.1f N s/m, M_a %.3f kg", self.estimate.stiffness_n_per_m,
                     self.estimate.band_stiffness_n_per_m, self.estimate.samples, mass,
                     gains.kp_n_per_m, gains.kd_ns_per_m, gains.ba_ns_per_m, gains.ma_kg)
        except EstimationError as exc:
            log.warning("stiffness estimation failed (%s): keeping the prior gains", exc)
            gains = self.gain_schedule.prior
        self.admittance.set_gains(gains, z)
        self.machine.estimation_done(t)

    def _tangential_ref(self, ref_xy_m: np.ndarray) -> np.ndarray:
        """Operator reference, limited (``reference``, slower on a curve: ``governor``) and filtered; the touch
        point while it is held."""
        goal = self._hold_xy if self._hold_xy is not None else ref_xy_m
        limit = CurveLimit()  # off the surface a curve does not matter
        if self.machine.mode == Mode.CONTACT:
            limit = self.governor.step(self.alignment.turn_per_m, self.reference.heading(goal),
                                       self.alignment.sliding_s)
        ref = self.reference.step(goal, limit.speed_m_s, limit.accel_m_s2)
        speed = limit.speed_m_s
        held = speed is not None and self.reference.speed_m_s >= speed * (1.0 - 1e-9)
        self._curve_speed_m_s = speed if held else None
        return ref

    def _output(self, tau: np.ndarray, arm, ref_point: np.ndarray, f_n: float, wrench: np.ndarray) -> ControlOutput:
        return ControlOutput(
            tau_nm=tau, tip_pos_m=arm.tip_pos_m, tip_rot=arm.tip_rot, ref_pos_m=ref_point,
            mode=self.machine.mode.value, phase=self.machine.phase.value, normal_force_n=f_n,
            target_force_n=self._target_n if self.machine.mode == Mode.CONTACT else 0.0,
            in_contact=self.machine.detector.in_contact and self.machine.mode == Mode.CONTACT,
            pressing_axis=self.alignment.axis.copy(), wrench_tool=wrench,
            tilt_deg=math.degrees(self.alignment.tilt_rad),
            k_est_n_per_m=self.estimate.stiffness_n_per_m if self.estimate else None,
            gains=self.admittance.gains,
            curve_speed_m_s=self._curve_speed_m_s if self.machine.mode == Mode.CONTACT else None,
        )


def centre_height_m(cfg: Config, clearance_m: float) -> float:
    """Height of the tool centre point with the tool straight down and its lowest point
    ``clearance_m`` above the nominal surface."""
    return cfg.surface.height_m + clearance_m + cfg.tool.contact_radius_m


def alignment_lever_m(cfg: Config) -> float:
    """Sensor to the tip's centre of curvature (the tool model's rounded tip)."""
    if cfg.controller.align.lever_m > 0.0:
        return cfg.controller.align.lever_m
    from ..sim.scene import tool_centre_offset_m  # the tool's geometry, as the model uses it

    return tool_centre_offset_m(cfg)


def home_configuration(cfg: Config, model: ArmModel) -> np.ndarray:
    """Joint angles that put the tool at the hover height over the workspace centre."""
    ws = cfg.workspace
    target = np.array([(ws.x_min_m + ws.x_max_m) / 2, (ws.y_min_m + ws.y_max_m) / 2,
                       cfg.surface.height_m + cfg.controller.hover_height_m])
    return model.solve_ik(target, TOOL_DOWN, np.asarray(cfg.sim.q_home_rad))
