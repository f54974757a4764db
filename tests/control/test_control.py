"""Force controller against the simulator's ground truth: conventions, model, modes, safety."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from control_episodes import run_until_regulate, sweep

from touchteleop.config import AlignConfig, ContactConfig, FrictionCompConfig, load_config
from touchteleop.control.alignment import SurfaceAlignment
from touchteleop.control.contact import ContactDetector, Mode, ModeMachine, Phase
from touchteleop.control.controller import TOOL_DOWN, alignment_lever_m
from touchteleop.control.friction import JointFrictionCompensation
from touchteleop.control.model import ArmModel
from touchteleop.control.vec import cross3
from touchteleop.control.wrench import ToolCompensation
from touchteleop.sim.robot import SimRobot

IDEAL = ["sim.plant_mismatch=false", "sensor.noise_force_n=0", "sensor.noise_torque_nm=0", "sensor.bias=[0,0,0,0,0,0]"]


def _static_reading(robot: SimRobot, push_on_tip_n: np.ndarray) -> np.ndarray:
    """Sensor reading with the arm held still (qacc = 0) and a world force applied at the tip."""
    m, d = robot.model, robot.data
    tip = robot.scene.tool_tip_site
    body = m.site_bodyid[tip]
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    d.xfrc_applied[:] = 0
    d.xfrc_applied[body, :3] = push_on_tip_n
    d.xfrc_applied[body, 3:] = np.cross(d.site_xpos[tip] - d.xipos[body], push_on_tip_n)
    d.qvel[:] = 0
    d.qacc[:] = 0
    mujoco.mj_inverse(m, d)
    return d.sensordata[:6].copy()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tool_weight_compensated_and_known_load_reads_positive_pressing(seed: int) -> None:
    """At several orientations the compensated wrench is zero; a known push along the tool reads +F."""
    cfg = load_config(None, IDEAL + ["surface.height_m=-0.5"])  # surface out of reach
    arm = ArmModel(cfg)
    q = np.asarray(cfg.sim.q_home_rad) + np.random.default_rng(seed).uniform(-0.4, 0.4, 7)
    robot = SimRobot(cfg, q)
    comp = ToolCompensation(cfg)
    rot = arm.sensor_rotation(q)
    assert np.allclose(comp.contact_wrench(_static_reading(robot, np.zeros(3)), rot), 0.0, atol=1e-6)
    axis = rot[:, 2]  # tool axis, toward the tip
    w = comp.contact_wrench(_static_reading(robot, -4.0 * axis), rot)  # surface pushes back: tool presses 4 N
    assert w[2] == pytest.approx(4.0, abs=1e-6)
    assert np.allclose(w[[0, 1, 3, 4, 5]], 0.0, atol=1e-6)
    side = rot[:, 0]  # a sideways load at the tip: force along -x, moment about the sensor L x F
    w = comp.contact_wrench(_static_reading(robot, -1.0 * side), rot)
    lever = cfg.tool.shaft_length_m + cfg.tool.tip_radii_m[2]
    assert w[0] == pytest.approx(1.0, abs=1e-6)
    assert w[4] == pytest.approx(lever * 1.0, abs=1e-6)


@pytest.mark.parametrize("seed", [0, 1])
def test_tool_inertia_is_taken_out_of_the_reading(seed: int) -> None:
    """Arm accelerating, nothing touching: weight and inertia compensated, the wrench reads zero."""
    cfg = load_config(None, IDEAL + ["surface.height_m=-0.5"])
    arm = ArmModel(cfg)
    rng = np.random.default_rng(seed)
    q = np.asarray(cfg.sim.q_home_rad) + rng.uniform(-0.4, 0.4, 7)
    dq, ddq = rng.uniform(-1.0, 1.0, 7), rng.uniform(-8.0, 8.0, 7)
    robot = SimRobot(cfg, q)
    m, d = robot.model, robot.data
    d.qpos[robot.scene.arm_qpos_adr] = q
    d.qvel[:] = 0
    d.qvel[robot.scene.arm_dof_adr] = dq
    d.qacc[:] = 0
    d.qacc[robot.scene.arm_dof_adr] = ddq
    d.xfrc_applied[:] = 0
    mujoco.mj_inverse(m, d)
    raw = d.sensordata[:6].copy()
    # the tool's motion from the controller's model: sensor-frame acceleration, then its centre of mass
    pin.forwardKinematics(arm.model, arm.data, q, dq, ddq)
    pin.updateFramePlacements(arm.model, arm.data)
    frame, world = arm.sensor_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    rot = arm.data.oMf[frame].rotation
    vel = pin.getFrameVelocity(arm.model, arm.data, frame, world)
    acc = pin.getFrameClassicalAcceleration(arm.model, arm.data, frame, world)
    comp = ToolCompensation(cfg)
    r = rot @ comp.com_m
    omega, alpha = vel.angular, acc.angular
    acc_com = acc.linear + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    still = comp.contact_wrench(raw, rot)
    moving = still - comp.inertial_wrench(rot, acc_com, omega, alpha)
    assert np.abs(still).max() > 0.05  # the inertia is there in the reading ...
    assert np.allclose(moving, 0.0, atol=1e-6)  # ... and the compensation takes it all out


def test_cross3_is_the_cross_product() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        assert np.allclose(cross3(a, b), np.cross(a, b), rtol=0, atol=1e-15)


def _pressing_wrench(align: SurfaceAlignment, normal_in: np.ndarray, force_n: float, friction_w: np.ndarray):
    """World force the tool exerts and its moment about the sensor, through the tip sphere's contact point."""
    axis = align.axis
    point = align.lever_m * axis + align.radius_m * normal_in  # from the sensor
    force = force_n * normal_in + friction_w
    return force, np.cross(point, force)


def test_alignment_filter_runs_while_the_reference_is_held() -> None:
    """Still with the reference held, then a sweep: the first estimate is the settled one, not one noisy sample."""
    cfg = load_config()
    a = cfg.controller.align
    align = SurfaceAlignment(a, alignment_lever_m(cfg), cfg.tool.contact_radius_m, 0.001, TOOL_DOWN,
                             1.0 / cfg.controller.curve_radius_min_m)
    rng = np.random.default_rng(0)
    axis = align.axis.copy()
    force, moment = _pressing_wrench(align, axis, 5.0, np.zeros(3))
    noise_f, noise_m = cfg.sensor.noise_force_n, cfg.sensor.noise_torque_nm
    for _ in range(500):  # held: still, gain 0
        align.update(force + rng.normal(0, noise_f, 3), moment + rng.normal(0, noise_m, 3), axis, np.zeros(3), 0.0)
    assert np.allclose(align.axis, axis)  # held
    align.update(force + rng.normal(0, noise_f, 3), moment + rng.normal(0, noise_m, 3), axis,
                 np.array([0.0, 0.05, 0.0]), 0.0)
    assert align.sliding
    assert math.degrees(math.acos(float(align.normal_w @ axis))) < 1.0


def _sliding_lock(cfg) -> SurfaceAlignment:
    return SurfaceAlignment(cfg.controller.align, alignment_lever_m(cfg), cfg.tool.contact_radius_m, 0.001, TOOL_DOWN,
                            1.0 / cfg.controller.curve_radius_min_m)


def test_path_reading_takes_the_along_path_tilt_from_the_tip_motion() -> None:
    """A wrench that reads the normal 2 deg off along the sweep: on a stiff surface the tip's path, which
    runs across the true normal, takes most of that out; with the stiffness unknown it stays."""
    cfg = load_config()
    true_normal = TOOL_DOWN[:, 2]
    path = np.array([1.0, 0.0, 0.0])  # across the true normal
    tilted = pin.exp3(math.radians(2.0) * cross3(true_normal, path)) @ true_normal  # off along the path
    along_deg = {}
    for stiffness in (None, 50000.0):
        align = _sliding_lock(cfg)
        force, moment = _pressing_wrench(align, tilted, 5.0, np.zeros(3))
        align.update(force, moment, align.axis, 0.05 * path, 0.0, stiffness_n_per_m=stiffness)
        assert align.sliding
        along_deg[stiffness] = math.degrees(math.asin(float(align.normal_w @ path)))
    assert abs(along_deg[None]) == pytest.approx(2.0, abs=0.05)
    assert abs(along_deg[50000.0]) < 0.5


def test_path_weight_falls_where_the_surface_gives_or_the_tip_barely_moves() -> None:
    cfg = load_config()
    align = _sliding_lock(cfg)
    stiff, soft = align.path_weight(0.05, 5.0, 50000.0), align.path_weight(0.05, 5.0, 500.0)
    assert stiff > 0.75 and soft < 0.05
    assert align.path_weight(0.005, 5.0, 50000.0) < 0.5 * stiff


def test_sliding_follows_the_tilt_across_its_path_at_the_quieter_gain() -> None:
    """The same tilt error along and across the sweep: across it the reference turns at the cross gain."""
    cfg = load_config()
    a = cfg.controller.align
    path = np.array([1.0, 0.0, 0.0])
    rates = {}
    for name, turn_axis in (("along", cross3(TOOL_DOWN[:, 2], path)), ("across", path)):
        align = _sliding_lock(cfg)
        tilted = pin.exp3(math.radians(3.0) * turn_axis) @ align.axis
        force, moment = _pressing_wrench(align, tilted, 5.0, np.zeros(3))
        align.update(force, moment, align.axis, 0.05 * path, 0.0)
        rates[name] = float(np.linalg.norm(align.omega_ref_rad_s))
    assert rates["along"] == pytest.approx(a.sliding_gain_1_s * math.radians(3.0), rel=0.05)
    assert rates["across"] == pytest.approx(a.sliding_cross_gain_1_s * math.radians(3.0), rel=0.05)


def test_while_the_curve_is_being_learnt_the_wrench_is_read_through_the_shorter_filter() -> None:
    """Sliding, the normal steps 3 deg along the path: with the curve still being learnt (nothing learnt leads
    the filter's lag) the lock reads the new normal at ``unknown_curve_filter_s``, once learnt at the longer
    ``filter_time_constant_s``."""
    cfg = load_config()
    a = cfg.controller.align
    path = np.array([1.0, 0.0, 0.0])
    dt = 0.001
    read = {}
    for learnt in (False, True):
        align = _sliding_lock(cfg)
        force, moment = _pressing_wrench(align, align.axis, 5.0, np.zeros(3))
        align.update(force, moment, align.axis, 0.05 * path, 0.0, curve_learnt=learnt)
        stepped = pin.exp3(math.radians(3.0) * cross3(TOOL_DOWN[:, 2], path)) @ TOOL_DOWN[:, 2]
        force, moment = _pressing_wrench(align, stepped, 5.0, np.zeros(3))
        for _ in range(round(a.unknown_curve_filter_s / dt)):
            align.update(force, moment, align.axis, 0.05 * path, 0.0, curve_learnt=learnt)
        read[learnt] = math.degrees(math.acos(min(float(align.normal_w @ TOOL_DOWN[:, 2]), 1.0)))
    assert a.unknown_curve_filter_s < a.filter_time_constant_s
    assert read[False] == pytest.approx(3.0 * (1 - math.exp(-1)), abs=0.3)  # one time constant of the short filter
    assert read[True] < 0.65 * read[False]


def test_first_alignment_keeps_its_rate_limit_while_the_tip_rolls() -> None:
    """Turning about the tip moves the tip point; in the first alignment that is not a sweep."""
    cfg = load_config()
    a = AlignConfig()
    rates = {}
    for may_slide in (False, True):
        align = SurfaceAlignment(a, alignment_lever_m(cfg), cfg.tool.contact_radius_m, 0.001, TOOL_DOWN,
                             1.0 / cfg.controller.curve_radius_min_m)
        tilted = pin.exp3(np.array([math.radians(15.0), 0.0, 0.0])) @ align.axis
        force, moment = _pressing_wrench(align, tilted, 3.0, np.zeros(3))
        align.update(force, moment, align.axis, np.array([0.0, 0.01, 0.0]), a.rate_gain_1_s, may_slide)
        rates[may_slide] = math.degrees(float(np.linalg.norm(align.omega_ref_rad_s)))
    assert rates[False] <= a.rate_max_deg_s + 1e-9
    assert rates[True] > a.rate_max_deg_s  # a sweep would have raised the limit


def test_friction_compensation_acts_only_along_the_reference_motion() -> None:
    c = FrictionCompConfig()
    comp = JointFrictionCompensation(c, 7)
    assert np.allclose(comp.torque(np.zeros(7)), 0.0)  # a still reference: nothing fed in
    dq = np.array([0.5, -0.5, 0.01, 0.0, 1.0, -1.0, 0.2])
    tau = comp.torque(dq)
    assert np.all(np.sign(tau[dq != 0]) == np.sign(dq[dq != 0]))  # along the motion
    assert np.all(np.abs(tau) <= np.asarray(c.viscous_nms_rad) * np.abs(dq) + np.asarray(c.coulomb_nm) + 1e-12)
    assert np.allclose(JointFrictionCompensation(c.model_copy(update={"enabled": False}), 7).torque(dq), 0.0)
    sim = load_config().sim  # the nominal values stay below the plant's, so the arm stays passive
    assert np.all(np.asarray(c.viscous_nms_rad) <= np.asarray(sim.joint_damping_nms_rad))
    assert np.all(np.asarray(c.coulomb_nm) <= np.asarray(sim.joint_frictionloss_nm))


def test_stiff_contact_stays_calm_on_a_plant_without_losses() -> None:
    """No joint damping or friction at all in the plant: the feed-forward must not make a 30 kN/m contact ring."""
    cfg = load_config(None, ["sim.plant_mismatch=false", "surface.stiffness_n_per_m=30000"])
    ep = run_until_regulate(cfg, timeout_s=7.0)
    ep.run(1.5)
    target = cfg.controller.force.target_n
    hold = np.asarray(ep.true_force_n[-800:])
    assert np.sqrt(np.mean((hold - target) ** 2)) <= 0.1  # fed along the measured velocity: 0.19 N
    s = sweep(ep, (0.0, 1.0), 0.05, 0.04)
    assert s.losses == 0 and np.sqrt(np.mean((s.true_force_n - target) ** 2)) <= 0.3  # measured velocity: 0.42 N
    assert not any(m.startswith("estop") for m in ep.modes)


def test_pinocchio_model_matches_mujoco() -> None:
    cfg = load_config(None, IDEAL)
    arm = ArmModel(cfg)
    rng = np.random.default_rng(3)
    robot = SimRobot(cfg, np.asarray(cfg.sim.q_home_rad))
    m, d = robot.model, robot.data
    for _ in range(3):
        q = np.asarray(cfg.sim.q_home_rad) + rng.uniform(-0.5, 0.5, 7)
        dq = rng.uniform(-0.5, 0.5, 7)
        d.qpos[robot.scene.arm_qpos_adr] = q
        d.qvel[:] = 0
        d.qvel[robot.scene.arm_dof_adr] = dq
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        dofs = robot.scene.arm_dof_adr
        s = arm.compute(q, dq)
        assert np.allclose(s.mass_matrix, full[np.ix_(dofs, dofs)], atol=1e-9)
        assert np.allclose(s.gravity_nm + s.coriolis_nm, d.qfrc_bias[dofs], atol=1e-9)
        assert np.allclose(s.tip_pos_m, d.site_xpos[robot.scene.tool_tip_site], atol=1e-12)
        assert np.allclose(s.centre_pos_m, d.geom_xpos[robot.scene.tip_geom], atol=1e-12)  # the tip sphere's centre


def test_contact_detector_hysteresis_does_not_chatter() -> None:
    """A noisy force hovering around the threshold switches a bounded number of times."""
    c = ContactConfig()
    det = ContactDetector(c)
    rng = np.random.default_rng(0)
    t = np.arange(0, 5.0, 0.001)
    force = 0.5 * (c.threshold_n + c.release_n) + rng.normal(0.0, 0.15, t.size)  # in the band
    for ti, fi in zip(t, force):
        det.update(float(ti), float(fi))
    assert det.switches <= 4
    det.reset(False)
    for ti in t[:20]:
        det.update(float(ti), c.threshold_n + 0.1)
    assert det.in_contact  # a clean press does make contact after the dwell


def test_alignment_ends_when_the_tilts_mean_is_aligned_not_on_a_dip_nor_never_on_noise() -> None:
    cfg = ContactConfig(align_time_min_s=0.0, align_settle_s=0.2)
    aligned = math.radians(1.0)
    machine = ModeMachine(cfg, estimate=True, aligned_rad=aligned, dt_s=0.001)
    machine.engage(0.0)
    t = 0.0
    while machine.phase != Phase.ALIGN:  # press through the dwell
        t += 0.001
        machine.update(t, 3.0, 0.0, math.radians(30.0))
    t_align = t
    for i in range(500):  # 3 deg, with a 10 ms dip to 0.2 deg every 100 ms: not aligned
        t += 0.001
        machine.update(t, 3.0, 0.0, math.radians(0.2 if i % 100 < 10 else 3.0))
    assert machine.phase == Phase.ALIGN
    t_noisy = t
    while machine.phase == Phase.ALIGN:  # 0.5 deg with a 2 deg reading one period in ten: aligned on the mean
        t += 0.001
        machine.update(t, 3.0, 0.0, math.radians(2.0 if round(t * 1000) % 10 == 0 else 0.5))
        assert t - t_align < cfg.align_time_max_s
    assert machine.mode == Mode.CONTACT and machine.phase == Phase.ESTIMATE
    assert 0.5 * cfg.align_settle_s <= t - t_noisy <= cfg.align_settle_s + 0.01  # once the mean has caught up


def test_the_first_approach_descends_fast_and_meets_the_surface_slowly() -> None:
    from touchteleop.check.episode import new_episode

    cfg = load_config()
    c = cfg.controller.contact
    ep = new_episode(cfg)
    while not ep.modes or ep.modes[-1] != "contact/align":
        ep.step()
        assert ep.t_s < 5.0, "no contact"
    z = np.array(ep.tip_z_m)
    speed = -np.gradient(z, cfg.sim.timestep_s)
    above = z - cfg.surface.height_m
    fast = speed[(above > c.approach_slow_zone_m + 0.003) & (above < cfg.controller.hover_height_m - 0.002)]
    assert fast.size and np.median(fast) == pytest.approx(c.approach_fast_speed_m_s, rel=0.15)
    touch = int(np.argmax(np.array(ep.true_force_n) > 0.0))
    assert speed[touch - 20:touch].max() < 1.3 * c.approach_speed_m_s  # the impact is that of the slow speed
    contact_s = touch * cfg.sim.timestep_s - c.engage_delay_s
    slow_only_s = cfg.controller.hover_height_m / c.approach_speed_m_s
    assert contact_s < 0.7 * slow_only_s, f"{contact_s:.2f} s to the surface"


def test_flat_contact_holds_target_and_respects_limits() -> None:
    """Default scenario (noise + mismatched plant): approach, estimate, hold 5 N still."""
    cfg = load_config()
    ep = run_until_regulate(cfg, timeout_s=7.0)
    ep.run(1.5)
    hold = np.asarray(ep.true_force_n[-800:])
    target = cfg.controller.force.target_n
    assert np.sqrt(np.mean((hold - target) ** 2)) <= 0.25
    assert np.all(ep.max_torque_nm <= np.asarray(cfg.controller.tau_max_nm) + 1e-9)
    assert ep.max_torque_rate_nm_s <= cfg.controller.tau_rate_max_nm_s * (1 + 1e-9)
    switches = sum(1 for a, b in zip(ep.modes, ep.modes[1:]) if a.split("/")[0] != b.split("/")[0])
    assert switches <= 3  # free -> approach -> contact, no chattering


def test_lost_contact_never_lunges_down() -> None:
    """The surface vanishes under a 5 N press: the tool must not dive after it."""
    cfg = load_config()
    ep = run_until_regulate(cfg, timeout_s=7.0)
    ep.run(0.5)
    z_at_loss = ep.tip_z_m[-1]
    ep.robot.set_surface_enabled(False)
    ep.run(1.0)
    dz = z_at_loss - min(ep.tip_z_m[-1000:])
    assert "hold/none" in ep.modes[-1000:]
    assert dz <= 0.003  # never more than 3 mm below where the surface was
    down_speed = -np.diff(ep.tip_z_m[-1000:]) / cfg.sim.timestep_s
    assert down_speed.max() <= cfg.controller.force.zd_speed_max_m_s


def test_first_touch_overshoot_within_20_percent() -> None:
    cfg = load_config()
    ep = run_until_regulate(cfg, timeout_s=7.0)
    first_touch = [f for f, m in zip(ep.true_force_n, ep.modes) if m in ("approach/none", "contact/align")]
    assert max(first_touch) <= 1.2 * cfg.controller.force.target_n


@pytest.mark.parametrize("surface, rms_max_n, tilt_max_deg",
                         [("flat", 0.25, 3.0), ("incline", 0.4, 3.0), ("cylinder", 0.4, 5.0)])
def test_sliding_holds_the_normal_force(surface: str, rms_max_n: float, tilt_max_deg: float) -> None:
    """Default plant (friction 0.3, noise, mismatch): a 50 mm/s sweep, started at once, keeps contact,
    force and the tool on the true normal (a cylinder's turning 14 deg/s under it)."""
    cfg = load_config(None, [f"surface.type={surface}"])  # the incline rises 15 deg along +y
    ep = run_until_regulate(cfg, timeout_s=7.0)
    ep.run(0.3)
    s = sweep(ep, (0.0, 1.0), 0.05, 0.04)
    target = cfg.controller.force.target_n
    assert s.losses == 0 and s.true_force_n.min() > 0.0
    assert np.sqrt(np.mean((s.true_force_n - target) ** 2)) <= rms_max_n
    assert s.tilt_deg.max() <= tilt_max_deg
