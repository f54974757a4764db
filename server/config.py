"""One typed source of truth for every parameter of the console.

Every number used in a code path lives here with its unit in the name and a documented
default (the paper's values where the paper gives one, see DESIGN.md). A config is loaded
from a JSON or TOML file and/or overridden with dotted ``section.key=value`` pairs, so the
CLI, the tests and the benchmarks all speak the same language.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .tasks.conditions import Condition


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


SurfaceType = Literal["flat", "incline", "cylinder", "sphere"]


class SurfaceConfig(_Section):
    """The work surface in front of the robot: a body on a spring of known normal stiffness.

    The surface body rides on a slide joint along its normal (flat, incline) or along world z
    through its crest (cylinder, sphere) with ``stiffness = stiffness_n_per_m`` and is
    gravity-compensated, so at the crest indentation = F / k. Its contact is made stiff
    (``contact_timeconst_s``, ``contact_impedance``, geom priority) so the contact's own
    compliance adds under ~1 % at 50 kN/m. On a curved surface away from the crest the
    normal stiffness is k / cos^2(phi), phi the angle of the normal from vertical.
    """

    type: SurfaceType = "flat"
    height_m: float = Field(0.02, description="world z of the top face at the centre (crest of a curve)")
    center_xy_m: tuple[float, float] = (0.44, 0.0)
    size_xy_m: tuple[float, float] = Field((0.42, 0.86), description="plate extent along its own x, y")
    thickness_m: float = 0.02
    incline_deg: float = Field(15.0, ge=0.0, le=30.0, description="tilt of an incline about its axis")
    axis_deg: float = Field(
        0.0, description="horizontal axis of the incline tilt or of the cylinder, from world x toward y"
    )
    radius_m: float = Field(0.2, ge=0.05, le=2.0, description="cylinder or sphere radius")
    stiffness_n_per_m: float = Field(2000.0, ge=300.0, le=50000.0, description="normal spring stiffness")
    mass_kg: float = Field(1.0, gt=0.0, description="moving mass of the surface body (gravity-compensated)")
    damping_ratio: float = Field(1.0, ge=0.0, description="of the surface body alone on its spring")
    contact_timeconst_s: float = Field(0.002, gt=0.0, description="solref time constant (>= 2 timesteps)")
    contact_impedance: float = Field(
        0.95, gt=0.0, lt=1.0, description="solimp dmax, from contact_width_m of penetration on (near 1 = stiff)"
    )
    contact_impedance_at_touch: float = Field(
        0.9, gt=0.0, lt=1.0, description="solimp d0, at zero penetration: below contact_impedance the tip holds a "
        "micrometre of penetration; at it, nanometres, and a step of straight-line motion over a curve lifted "
        "it clear (single steps without contact, then a double force)"
    )
    contact_width_m: float = Field(0.001, gt=0.0, description="solimp width: the penetration where dmax is reached")
    friction: float = Field(0.3, ge=0.0, description="Coulomb friction coefficient (applied by sim.friction)")
    friction_slip_speed_m_s: float = Field(
        0.001, gt=0.0, description="slip speed over which the friction force reaches its level (tanh)"
    )
    rgba: tuple[float, float, float, float] = (0.62, 0.66, 0.70, 1.0)


class ToolConfig(_Section):
    """The swab: a shaft welded to the hand and a rounded (ellipsoidal) tip."""

    shaft_length_m: float = Field(0.10, description="hand face to the tip's centre")
    shaft_radius_m: float = 0.008
    tip_radii_m: tuple[float, float, float] = Field((0.014, 0.014, 0.010), description="visual ellipsoid")
    contact_radius_m: float = Field(
        0.012, gt=0.0, description="the tip touches as a sphere of this radius, lowest point at the tip"
    )
    mass_kg: float = 0.12
    sensor_offset_m: float = Field(0.005, description="F/T site below the hand origin")


class SimConfig(_Section):
    """The simulated plant (MuJoCo)."""

    timestep_s: float = Field(0.001, gt=0.0)
    table_height_m: float = Field(0.0, description="world z of the table top (robot base)")
    q_home_rad: tuple[float, ...] = (0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785)
    light_shadows: bool = Field(False, description="shadows triple the software-GL render cost")
    plant_mismatch: bool = Field(
        True, description="apply the joint damping, armature and friction loss below (unknown to the controller)"
    )
    joint_damping_nms_rad: tuple[float, ...] = (0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1)
    joint_armature_kgm2: tuple[float, ...] = (0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05)
    joint_frictionloss_nm: tuple[float, ...] = Field(
        (0.2, 0.2, 0.2, 0.2, 0.1, 0.1, 0.1), description="Coulomb friction torque of each arm joint"
    )
    friction_smoothing_rad_s: float = Field(
        0.02, gt=0.0, description="joint speed over which the friction torque reaches its level (tanh)"
    )


class SensorConfig(_Section):
    """The simulated wrist force/torque sensor's imperfections (seeded, so runs repeat)."""

    noise_force_n: float = Field(0.05, ge=0.0, description="white noise std per force axis")
    noise_torque_nm: float = Field(0.002, ge=0.0, description="white noise std per torque axis")
    bias: tuple[float, float, float, float, float, float] = Field(
        (0.4, -0.3, 0.8, 0.01, -0.02, 0.005), description="constant offset (N, N m), removed by the tare"
    )
    delay_ms: float = Field(
        0.0, ge=0.0, le=50.0, description="transport delay, rounded to whole timesteps; at most the controller's "
        "controller.force.sensing_delay_max_s"
    )
    seed: int = 0


RobotKind = Literal["sim", "fr3", "panda"]


class RobotConfig(_Section):
    """Which arm the console drives, and what it asks of a real one.

    ``sim`` is the embedded MuJoCo Panda (the default, in-process, unchanged); ``fr3`` an FR3
    through pylibfranka (system 5.9 or later), ``panda`` a Panda through panda-py (libfranka
    0.9.x). A real arm adds gravity to the command itself, so the controller sends torque
    without it, and the torque-rate limiter starts from zero torque.
    """

    kind: RobotKind = "sim"
    ip: str = Field("", description="the arm's address (fr3, panda); the stand-in listens on 127.0.0.1")
    realtime: Literal["auto", "enforce", "ignore"] = Field(
        "auto", description="libfranka's real-time check: auto = enforce unless the arm is on loopback (a stand-in)"
    )
    collision_torque_lower_nm: tuple[float, ...] = Field(
        (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0), description="contact below this per joint is not reported"
    )
    collision_torque_upper_nm: tuple[float, ...] = Field(
        (40.0, 40.0, 36.0, 36.0, 32.0, 28.0, 24.0), description="a reflex stops the arm above this per joint"
    )
    collision_force_lower_n: tuple[float, ...] = Field((20.0, 20.0, 20.0, 25.0, 25.0, 25.0))
    collision_force_upper_n: tuple[float, ...] = Field(
        (40.0, 40.0, 40.0, 45.0, 45.0, 45.0), description="N, N m at the end effector: a reflex above this"
    )
    sensor_mass_kg: float = Field(0.065, ge=0.0, description="F/T sensor and its adapters (set_load adds the tool)")
    q_lower_rad: tuple[float, ...] | None = Field(None, description="None = the kind's datasheet limits")
    q_upper_rad: tuple[float, ...] | None = None
    late_tick_s: float = Field(0.0015, gt=0.0, description="a control period longer than this counts as late")
    home_speed_rad_s: float = Field(0.3, gt=0.0, description="peak joint speed of the move to the home posture")
    home_time_min_s: float = Field(2.0, gt=0.0, description="the move home takes at least this long")
    home_stiffness_nm_rad: tuple[float, ...] = Field(
        (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0), description="joint PD of the move home (gravity: the arm's)"
    )
    home_damping_nms_rad: tuple[float, ...] = Field((50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0))
    home_tolerance_rad: float = Field(0.01, gt=0.0, description="home is reached within this on every joint")
    panda_period_s: float = Field(
        0.001, gt=0.0, description="panda: how often the torque is refreshed (panda-py's own loop runs at 1 kHz)"
    )


class FtConfig(_Section):
    """The wrist force/torque sensor of a real arm: by URL, with its mounting and its limits.

    ``netft://HOST[:PORT]`` is an ATI Net F/T or Axia over RDT (UDP, port 49152 by default),
    ``franka://`` the arm's own external wrench estimate (coarser: it carries the model's
    friction and dynamics errors), ``""`` the simulated arm's own sensor (``sensor`` above).
    The transform takes the sensor's frame to the tool frame the controller uses (z along the
    tool toward the tip, origin at the sensor): f_tool = R f, m_tool = R m + p x f_tool.
    """

    url: str = Field("", description='netft://HOST[:PORT], franka://, or "" for the simulated sensor')
    counts_per_force: float = Field(0.0, ge=0.0, description="counts per N; 0 = read cfgcpf from netftapi2.xml")
    counts_per_torque: float = Field(0.0, ge=0.0, description="counts per N m; 0 = read cfgcpt from netftapi2.xml")
    calibration_url: str = Field("", description='"" = http://HOST/netftapi2.xml')
    http_timeout_s: float = Field(2.0, gt=0.0)
    stale_ms: float = Field(5.0, gt=0.0, description="no new sample for this long is a fault")
    saturation_force_n: float = Field(
        60.0, gt=0.0, description="any force axis beyond this is a fault (keep it below the calibrated range)"
    )
    saturation_torque_nm: float = Field(2.5, gt=0.0, description="any torque axis beyond this is a fault")
    sensor_to_tool_rpy_deg: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="R, fixed-axis x-y-z")
    sensor_to_tool_xyz_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="p, tool frame")
    force_sign: Literal[1, -1] = Field(
        1, description="1: the reading is what the flange exerts on the tool; -1: what the tool exerts on it"
    )
    start_timeout_s: float = Field(2.0, gt=0.0, description="the first sample must arrive within this")
    franka_filter_s: float = Field(0.0, ge=0.0, description="franka://: extra low-pass of the estimate (0 = none)")


class LoopConfig(_Section):
    """The 1 kHz loop's process, on every backend when served (``touchteleop.robot.process``)."""

    cpus: tuple[int, ...] = Field((), description="pin the loop process to these CPUs (empty: leave it to the OS)")
    rt_priority: int = Field(0, ge=0, le=99, description="SCHED_FIFO priority of the loop process (0: normal)")
    max_catchup_steps: int = Field(50, ge=1, description="simulator: past this many periods behind, drop wall time")
    start_timeout_s: float = Field(60.0, gt=0.0, description="connecting, the sensor's first sample, the model")
    command_timeout_s: float = Field(
        1.0, gt=0.0, description="no command from the console this long (hung, or its follow thread died): the "
        "loop ramps the force off and lifts the tool until commands come again"
    )


class StandinConfig(_Section):
    """``touchteleop standin``: franky-sim (MuJoCo FR3 on the libfranka protocol) + a Net F/T server."""

    host: str = Field("127.0.0.1", description="franky-sim binds TCP 1337 and its UDP port here")
    netft_port: int = Field(49152, ge=1, le=65535, description="RDT UDP port (the real sensor's)")
    http_port: int = Field(0, ge=0, le=65535, description="netftapi2.xml; 0 = a free port")
    counts_per_force: float = Field(1000000.0, gt=0.0, description="the served calibration (a Net F/T's cfgcpf)")
    counts_per_torque: float = Field(1000000.0, gt=0.0, description="cfgcpt")
    force_noise_n: float = Field(0.03, ge=0.0, description="white noise added to the site's force")
    torque_noise_nm: float = Field(0.001, ge=0.0)
    seed: int = 0
    realtime: float = Field(1.0, gt=0.0, description="franky-sim's pacing: 1 = wall clock")


class CaptureConfig(_Section):
    """Reading a real camera (touchteleop.camera.capture): timeouts, reconnects, staleness."""

    open_timeout_s: float = Field(5.0, gt=0.0, description="give up opening a stream after this")
    read_timeout_s: float = Field(2.0, gt=0.0, description="a stream silent this long has stopped: reconnect")
    reconnect_period_s: float = Field(1.0, gt=0.0, description="wait between reconnect attempts")
    stale_after_s: float = Field(1.0, gt=0.0, description="/healthz calls the camera stale past this frame age")
    file_fps: float = Field(30.0, gt=0.0, le=240.0, description="playback rate of a video file that does not say")


class CameraConfig(_Section):
    """The overhead camera. The simulated one looks straight down, image plane parallel to the
    surface (``width`` .. ``height_above_surface_m``); a real one is described by its
    calibration file (docs/camera-calibration.md), whose image size and pose then apply."""

    source: str = Field("sim", min_length=1, description="sim, a V4L2 device (/dev/video0 or an index), "
                        "an rtsp:// or http(s):// URL, or a video file (looped)")
    calibration: str = Field("", description="calibration file (intrinsics and pose); required by a real camera")
    capture: CaptureConfig = CaptureConfig()
    width: int = Field(1280, ge=64, le=3840)
    height: int = Field(720, ge=48, le=2160)
    fovy_deg: float = Field(14.0, gt=1.0, lt=120.0)
    center_xy_m: tuple[float, float] = (0.44, 0.0)
    height_above_surface_m: float = Field(2.5, gt=0.2)


class VerifyConfig(_Section):
    """``touchteleop calibrate verify``: how it drags the tool to each corner and when it has arrived."""

    step_m: float = Field(0.02, gt=0.0, description="finger steps on the surface (well inside the jump guard)")
    send_period_s: float = Field(0.05, gt=0.0, description="between finger moves")
    settle_m: float = Field(0.0015, gt=0.0, description="the tool has arrived within this of the accepted target")
    settle_timeout_s: float = Field(10.0, gt=0.0, description="give up waiting for the tool after this")
    margin_m: float = Field(0.01, ge=0.0, description="corners this close to the workspace's edge are left out")
    retries: int = Field(5, ge=1, description="the finger's point re-sent this often if the target is not it")


class CalibrationConfig(_Section):
    """When ``touchteleop calibrate`` accepts a fit (docs/camera-calibration.md)."""

    dir: str = Field("calibration", description="the calibration page's captured views and calibration file")
    board: str = Field("charuco:9x6:0.04:0.03:DICT_5X5_100", description="the calibration page's board SPEC to start")

    min_views: int = Field(6, ge=3, description="views that must show the board for the intrinsics")
    min_corners: int = Field(10, ge=6, description="board corners a view must show (not on one line)")
    max_rms_px: float = Field(1.0, gt=0.0, description="intrinsics refused above this RMS reprojection error")
    min_tilt_deg: float = Field(15.0, gt=0.0, lt=80.0, description="a view counts as tilted from this board tilt")
    min_tilted_views: int = Field(3, ge=2, description="tilted views (about different axes) the focal length needs")
    max_reproj_px: float = Field(2.0, gt=0.0, description="extrinsics view refused above this RMS error")
    min_touch_points: int = Field(4, ge=3, description="board corners touched with the tool tip")
    min_touch_spread_m: float = Field(0.02, gt=0.0, description="touched corners' spread across their line (std)")
    max_touch_residual_m: float = Field(0.003, gt=0.0, description="touch point refused this far off the fitted board")
    verify: VerifyConfig = VerifyConfig()


class RenderConfig(_Section):
    fps: float = Field(30.0, gt=0.0, le=120.0)
    jpeg_quality: int = Field(80, ge=10, le=100)
    msaa_samples: int = Field(
        0, ge=0, le=16, description="off-screen multisampling; 4 triples the software-GL render time at 1280x720"
    )
    on_input: bool = Field(True, description="an accepted input renders the next frame at once, not at the next slot")
    max_fps: float = Field(
        40.0, gt=0.0, le=240.0,
        description="rendering on input never exceeds this rate: at about 19 ms to render and encode a 1280x720 "
        "frame, 40 fps leaves the physics its core on 2"
    )
    nice: int = Field(
        10, ge=0, le=19, description="the render process lowers its own priority by this (os.nice): when the CPU is "
        "short, the view's frames wait, not the arm's control loop"
    )


class VideoConfig(_Section):
    """The video stream: which codecs the server offers, the H.264 encoder, and per-client adaptation.

    Every frame is encoded once per codec in use (in the render process, which holds the
    image) and the same bytes go to every client of that codec. H.264 is libx264 through PyAV
    (ultrafast, zerolatency, constrained baseline, Annex B with SPS/PPS on every keyframe), as
    WebCodecs and Foxglove decode it. A client that falls behind skips frames: a JPEG client
    just gets the newest one, an H.264 client waits for the next keyframe (it asks for one)."""

    codecs: tuple[Literal["h264", "jpeg"], ...] = Field(
        ("h264", "jpeg"), min_length=1, description="offered in hello, preferred first; a client picks one"
    )
    h264_bitrate_bps: int = Field(2_500_000, ge=100_000, description="the stream's bit rate on a fast link")
    h264_min_bitrate_bps: int = Field(
        600_000, ge=50_000, description="adaptation never goes below this: slower clients skip frames instead"
    )
    h264_vbv_s: float = Field(0.2, gt=0.0, le=2.0, description="rate-control buffer: the largest burst, in seconds")
    h264_preset: str = "ultrafast"
    h264_tune: str = "zerolatency"
    h264_threads: int = Field(1, ge=0, le=8, description="libx264 threads (0: auto); the render process's own")
    keyframe_interval_s: float = Field(2.0, gt=0.0, description="a periodic keyframe, so any client resyncs")
    keyframe_min_interval_s: float = Field(
        0.25, gt=0.0, description="keyframes on demand (a joining or resyncing client) at most this often"
    )
    keyframe_request_interval_s: float = Field(
        2.0, ge=0.0, description="a client that fell behind asks for a keyframe at once; one that keeps falling behind "
        "asks ever less often (doubling from keyframe_min_interval_s), at most this far apart"
    )
    max_frames_in_flight: int = Field(
        4, ge=1, le=64, description="frames sent but not acknowledged before a client skips frames"
    )
    max_frames_queued: int = Field(
        8, ge=1, le=64, description="H.264 deltas waiting for the client's send: a stall this short costs no resync"
    )
    max_age_in_flight_s: float = Field(
        0.25, gt=0.0, description="nor older than this: a slow link gets fewer frames, never a queue"
    )
    throughput_window_s: float = Field(1.0, gt=0.0, description="acknowledged bytes over this window estimate a link")
    adapt_period_s: float = Field(0.5, gt=0.0, description="how often the shared H.264 bit rate is revised")
    adapt_headroom: float = Field(0.7, gt=0.0, le=1.0, description="bit rate = headroom x the slowest link's estimate")


class WorkspaceConfig(_Section):
    """Clamp bounds of the tool reference in world metres (paper: 280 x 720 mm)."""

    x_min_m: float = 0.30
    x_max_m: float = 0.58
    y_min_m: float = -0.36
    y_max_m: float = 0.36

    @model_validator(mode="after")
    def _ordered(self) -> WorkspaceConfig:
        if not (self.x_min_m < self.x_max_m and self.y_min_m < self.y_max_m):
            raise ValueError("workspace bounds must satisfy min < max")
        return self


class ScreenMappingConfig(_Section):
    """The paper's PPM mapping (published operator code: 13 in 3840x2160 screen)."""

    width_px: int = 3840
    height_px: int = 2160
    diagonal_mm: float = 13.0 * 25.4
    k: float = 950.0 / 205.0
    c1_mm: float = -110.92
    c2_mm: float = -217.194
    origin_xy_m: tuple[float, float] = Field(
        (0.5789, 0.3396),
        description="world point of the formula's (0, 0): puts the screen centre on the workspace centre",
    )

    @property
    def ppm(self) -> float:
        """Pixels per millimetre of the modelled screen."""
        return math.hypot(self.width_px, self.height_px) / self.diagonal_mm


class MappingConfig(_Section):
    mode: Literal["collocated", "screen"] = "collocated"
    d_max_m: float = Field(0.10, gt=0.0, description="jump guard: farther inputs are ignored")
    capture_radius_m: float = Field(
        0.02, gt=0.0, description="a stroke that starts out of reach picks the tool up only where the finger "
        "passes this close to it"
    )
    screen: ScreenMappingConfig = ScreenMappingConfig()


class ForceConfig(_Section):
    """Normal force loop: admittance M_a zdd_d + B_a zd_d + K_a (z_d - z0) = F* - F, inner PD.

    Kp = alpha k, Kd = 2 zeta sqrt(M (Kp + k_hi)) with M the arm's apparent mass along the normal
    and k_hi the stiffest surface the gains must hold; B_a is the smallest admittance damping that
    keeps the loop's gain margin with the reading ``sensing_delay_max_s`` late, on every stiffness
    the gains must hold and for an apparent mass up to ``mass_margin`` M (``touchteleop.control.bound``);
    M_a = B_a tau_filter. Before the surface is known (approach, alignment, estimation ramp) the
    gains are for the nominal stiffness and must hold [prior_stiffness_min, prior_stiffness_max]
    (also the fixed-gain baseline's, for the whole run); afterwards they are for k_est and hold
    k_est (1 +- estimate_error). An integral on the force error learns the rate at which the
    surface's depth drifts under a sweep, so a slope or a residual tilt leaves no steady error.
    """

    target_n: float = Field(5.0, gt=0.0, le=30.0, description="F*: the normal force held in contact")
    target_profile: tuple[tuple[float, float], ...] = Field(
        (), description="optional (t_s, force_n) knots, piecewise linear from the end of estimation"
    )
    alpha: float = Field(
        12.0, gt=0.0, description="Kp = alpha k_est (within kp_min, kp_max): the contact feels k / (Kp + k) of the "
        "arm's own disturbances (unmodelled joint friction and inertia, the tool's turn), so a stiff inner loop keeps "
        "them off it; on the 0.1 m cylinder at 2 kN/m and 50 mm/s the sliding RMS was 0.177 N at 1, 0.093 at 4, "
        "0.068 at 12 (measured)"
    )
    zeta: float = Field(1.0, ge=0.7, le=1.0, description="inner-loop damping ratio")
    nominal_stiffness_n_per_m: float = Field(3000.0, gt=0.0, description="design stiffness of the prior gains")
    prior_stiffness_min_n_per_m: float = Field(
        300.0, gt=0.0, description="softest surface the prior gains hold (the config refuses softer ones)"
    )
    prior_stiffness_max_n_per_m: float = Field(
        50000.0, gt=0.0, description="stiffest surface the prior gains hold (the config refuses stiffer ones)"
    )
    sensing_delay_max_s: float = Field(
        0.005, ge=0.0, le=0.05, description="s; the longest F/T delay (transport, filtering outside the "
        "controller) the loop is designed for; the simulated sensor's may not exceed it"
    )
    gain_margin: float = Field(
        2.0, ge=1.0, description="the force loop stays stable with its feedback this many times stronger on a "
        "surface damped at surface_damping_ratio"
    )
    surface_damping_ratio: float = Field(
        0.1, ge=0.0, le=1.0, description="of 2 sqrt(k M): the damping a surface pressed through a swab is assumed "
        "to have for gain_margin (the simulated plate has ~0.35)"
    )
    undamped_gain_margin: float = Field(
        1.4, ge=1.0, description="the gain margin that must hold on a surface with no damping at all; also the "
        "room for a surface stiffer along the normal than where it was estimated (the simulated cylinder, a body on "
        "a vertical spring, is 1 / cos^2 stiffer on its flank: 25 % at the 0.1 m one's stroke end): at 1.2 the 0.1 m "
        "cylinder at 500 N/m with 5 ms and 20 mm/s rang at its turn-rounds, 0.27 N RMS against 0.04 at 1.4 (measured)"
    )
    mass_margin: float = Field(
        1.5, ge=1.0, description="the arm's apparent mass along the normal may be up to this times the model's "
        "(rotor inertia, the surface's moving mass)"
    )
    estimate_error: float = Field(
        0.15, ge=0.0, lt=1.0, description="after estimation the gains hold k_est (1 +- this)"
    )
    kp_min_n_per_m: float = Field(300.0, gt=0.0)
    kp_max_n_per_m: float = Field(
        20000.0, gt=0.0, description="the stiffest inner loop; stiffer helped the stiff curved rows in simulation "
        "(the 0.1 m cylinder at 50 kN/m, 5 ms: 0.286 N at 20 kN/m, 0.236 at 60), but the simulator has no joint "
        "elasticity or torque latency, so a stiffer loop is not known to hold on an arm"
    )
    filter_time_constant_s: float = Field(0.01, ge=0.0, description="tau_filter = M_a / B_a")
    k_a_n_per_m: float = Field(0.0, ge=0.0, description="admittance spring; > 0 leaves a steady force error")
    drift_integral_ratio: float = Field(
        4.0,
        ge=0.0,
        description="T_i / tau_force of the integral on the surface's depth drift, tau_force = B_a / k (the force "
        "loop's time constant; 4 = critically damped, 0 = off)",
    )
    zd_speed_max_m_s: float = Field(0.03, gt=0.0, description="saturation of the admittance reference speed")
    pd_force_max_n: float = Field(20.0, gt=0.0, description="saturation of the inner PD force along the normal")
    wrench_filter_hz: float = Field(100.0, gt=0.0, description="first-order low-pass of the measured wrench")
    tool_inertia_compensation: bool = Field(
        True, description="take the tool's inertia (m a, I alpha from the model's motion) out of the wrench the "
        "surface lock reads the normal from"
    )


class ContactConfig(_Section):
    """Mode machine: free -> approach -> contact (align, estimate, regulate); hold after a loss."""

    tare_s: float = Field(
        0.45, gt=0.0, description="contact-free F/T averaging at start (zero and noise); its force error times the "
        "sensor-to-tip lever biases the normal read from the wrench (0.2 s: ~1 deg at 5 N)"
    )
    auto_engage: bool = Field(True, description="start the approach by itself once settled in free mode")
    engage_delay_s: float = Field(0.5, ge=0.0, description="free-mode settling time before auto-engage")
    approach_speed_m_s: float = Field(0.005, gt=0.0, description="impact peak ~ v sqrt(k m): keep it slow")
    approach_fast_speed_m_s: float = Field(
        0.02, gt=0.0, description="m/s; the first approach's descent from the hover height down to "
        "approach_slow_zone_m above the nominal surface (surface.height_m), before the slow part"
    )
    approach_slow_zone_m: float = Field(
        0.004, ge=0.0, description="m; the last stretch above the nominal surface the first approach covers "
        "slowly (a surface up to this much above nominal is still met at approach_speed_m_s)"
    )
    lift_speed_m_s: float = Field(
        0.03, gt=0.0, description="leaving the surface (release, e-stop): ramps the force off fast"
    )
    approach_travel_max_m: float = Field(0.05, gt=0.0, description="give up (back to free) past this")
    threshold_n: float = Field(0.8, gt=0.0, description="F_th: contact when the force exceeds it")
    release_n: float = Field(0.3, ge=0.0, description="contact lost below it (hysteresis)")
    dwell_on_s: float = Field(0.004, ge=0.0, description="force must stay above F_th this long")
    dwell_off_s: float = Field(0.015, ge=0.0, description="force must stay below release this long")
    hold_s: float = Field(0.3, ge=0.0, description="after a loss: hold still this long, then re-approach")
    retract_m: float = Field(0.002, ge=0.0, description="after a loss: back off this far along the normal")
    align_force_n: float = Field(
        3.0, gt=0.0, description="N; held while aligning at first contact: the normal read from the wrench errs "
        "as 1 / F (at 1 N the static error reached 4-5 deg)"
    )
    align_time_min_s: float = Field(0.3, ge=0.0)
    align_settle_s: float = Field(
        0.2, gt=0.0, description="s; the alignment ends once the tilt error's mean over this long is below "
        "align.aligned_deg (one noisy dip does not end it, nor does a noisy reading keep it going)"
    )
    align_settle_force_share: float = Field(
        0.9, gt=0.0, le=1.0, description="the tilt's mean counts only while the force is at least this share of "
        "align_force_n (on a soft surface the force is still coming up, the tool still rolling, when it reads aligned)"
    )
    align_time_max_s: float = Field(
        4.0, gt=0.0, description="s; the first alignment turns at most align.rate_max_deg_s, so it needs the "
        "steepest incline accepted (30 deg) over that rate and the settling: at 2 s it ended 10 deg short on 30 deg"
    )
    profile_ramp_s: float = Field(0.3, gt=0.0, description="target ramp from the estimation end to F*")


class AlignConfig(_Section):
    """Surface lock: turn the tool onto the contact normal read from the wrench and the rounded tip's
    geometry (intrinsic contact sensing, friction-free) at first contact (still), then keep it there
    slowly when still and follow the normal while sliding."""

    lever_m: float = Field(0.0, ge=0.0, description="sensor to the tip's centre of curvature; 0 = from the tool")
    rate_gain_1_s: float = Field(8.0, gt=0.0, description="tilt rate per radian of tilt error while still")
    sliding_gain_1_s: float = Field(
        15.0, ge=0.0, description="the same while sliding (0 = hold); higher follows the normal sooner but passes "
        "the estimate's noise on to the tool"
    )
    sliding_quiet_gain_1_s: float = Field(
        0.5, ge=0.0, description="the sliding gain while the tilt error is below sliding_quiet_deg: on flat ground the "
        "estimate's noise turns the tool, and each turn is a depth drift under the sweep (at 2 /s the sliding RMS on "
        "a flat 50 kN/m plate was 0.108 N, at 0.5 /s 0.086, measured)"
    )
    sliding_quiet_deg: float = Field(
        1.0, ge=0.0, description="deg; below it the sliding gain is the quiet one (the wrench normal's noise; with the "
        "path reading it scales with the blended normal's noise, sqrt(1 - path weight))"
    )
    sliding_full_deg: float = Field(2.5, ge=0.0, description="deg; above it the sliding gain is the full one (scaled "
                                    "as sliding_quiet_deg)")
    still_gain_1_s: float = Field(
        2.0, ge=0.0, description="the same when still after the first alignment (0 = hold): slow, so the "
        "estimate's noise averages out"
    )
    rate_max_deg_s: float = Field(
        10.0,
        gt=0.0,
        description="at 1 N the friction-free normal reads ~3 deg of noise per 50 ms: limits noise-driven turns",
    )
    rate_force_ref_n: float = Field(
        1.0, gt=0.0, description="N; rate_max_deg_s holds up to this normal force, above it the limit grows in "
        "proportion (noise ~ 1/F)"
    )
    rate_cap_deg_s: float = Field(
        60.0, gt=0.0, description="deg/s; the force-scaled rate limit never exceeds this (a 0.1 m cylinder's normal "
        "turns at 33 deg/s under a 50 mm/s sweep, 66 at 0.1 m/s)"
    )
    sliding_integral_1_s2: float = Field(
        56.25, ge=0.0, description="1/s^2; learning gain of the curvature feed-forward K v_t while sliding (an "
        "integral under a steady sweep; sliding_gain^2/4 = critically damped, 0 = off)"
    )
    deadband_deg: float = Field(0.3, ge=0.0)
    still_speed_m_s: float = Field(0.004, gt=0.0, description="tangential speed below which the tool is still")
    filter_time_constant_s: float = Field(0.05, ge=0.0, description="low-pass of the tilt error")
    unknown_curve_filter_s: float = Field(
        0.02, ge=0.0, description="the same while sliding before the contact's curvature is learnt (the curve "
        "governor's unknown phase): nothing learnt leads the filter's lag then, its time constant times the normal's "
        "turn (the 0.1 m cylinder at 2 kN/m asked for 0.1 m/s, first-sweep alignment 5.3 deg at 0.05 s, 4.0 at 0.02, "
        "measured; its price on soft flat ground is in the README)"
    )
    lead_filter_lag: bool = Field(
        True, description="while sliding, turn the filtered normal on by the curvature rate K v_t times the "
        "filter's time constant (its lag)"
    )
    sliding_cross_gain_1_s: float = Field(
        0.5, ge=0.0, description="the sliding gain for the tilt across the tip's path (at most the sliding gain): a "
        "sweep's depth drift comes from the tilt along it, and across it the wrench's noise is all there is to follow "
        "on most surfaces (the 0.1 m cylinder at 50 kN/m with 5 ms, sliding RMS: 0.255 N with the path reading, 0.167 "
        "with the tilt across the path held too, measured)"
    )
    path_normal: bool = Field(
        True, description="while sliding on a surface of known stiffness, read the normal's component along the "
        "tip's path from the path (a tip in contact moves across the normal), blended with the wrench's by their noise"
    )
    path_speed_noise_m_s: float = Field(
        0.00025, gt=0.0, description="the tip's speed along the normal the path cannot tell from a tilt (vibration, "
        "the model's error): the path's error is this over the sliding speed (0.3 deg at 50 mm/s on 50 kN/m, measured)"
    )
    wrench_normal_noise_deg: float = Field(
        0.7, gt=0.0, description="the filtered wrench normal's error (0.5-0.8 deg on the 0.1 m cylinder at 50 mm/s, "
        "measured): weighs the path's reading against it"
    )
    min_force_n: float = Field(0.5, gt=0.0, description="no alignment below this normal force")
    aligned_deg: float = Field(1.0, gt=0.0, description="alignment done below this tilt error")


class EstimatorConfig(_Section):
    """Adaptive stiffness: force ramp, samples, force bands, RANSAC with intercept, weights."""

    enabled: bool = Field(True, description="off = fixed gains for the nominal stiffness (a baseline)")
    ramp_start_n: float = 1.0
    ramp_end_n: float = 10.0
    ramp_s: float = Field(1.0, gt=0.0)
    ramp_hold_max_s: float = Field(0.5, ge=0.0, description="extra time at ramp_end_n if the force lags")
    ramp_settle_s: float = Field(
        0.1, ge=0.0, description="s; still at ramp_start_n (after coming down from the align force) before the "
        "ramp and its samples start"
    )
    sample_hz: float = Field(200.0, gt=0.0, le=1000.0, description="paper: 100 Hz")
    bands_n: tuple[float, float, float, float] = (1.0, 3.0, 7.0, 10.0)
    weights: tuple[float, float, float] = (0.25, 0.5, 0.25)
    ransac_iters: int = Field(100, ge=1)
    ransac_threshold_n: float = Field(0.05, gt=0.0, description="inlier floor on the force residual")
    ransac_noise_factor: float = Field(3.0, gt=0.0, description="inlier threshold = factor x force noise std")
    min_samples: int = Field(8, ge=2, description="per band; fewer and the band is left out")
    min_band_span: float = Field(
        0.5, ge=0.0, le=1.0, description="of a band's width: the force its samples must cover, or the band is left "
        "out (a ramp the force lags ends early, and a slope read over a sliver of force is the surface's dynamics)"
    )
    rate_term: bool = Field(
        True, description="fit F = k delta + c delta_dot + b per band (damping and lag at the ramp's start "
        "are not read as stiffness)"
    )
    seed: int = 0


class FrictionCompConfig(_Section):
    """Joint losses the controller compensates (nominal values).

    The plant's own (``sim.joint_*``) stay unknown to the controller; these are a datasheet's
    round figures, deliberately below them (see ``touchteleop.control.friction``)."""

    enabled: bool = Field(True, description="feed the nominal joint losses forward along the reference's joint motion")
    viscous_nms_rad: tuple[float, ...] = Field(
        (0.2, 0.2, 0.2, 0.2, 0.07, 0.07, 0.07), description="N m s/rad per joint: viscous part, b dq*"
    )
    coulomb_nm: tuple[float, ...] = Field(
        (0.15, 0.15, 0.15, 0.15, 0.07, 0.07, 0.07), description="N m per joint: Coulomb part, F_c tanh(dq* / dq_s)"
    )
    speed_rad_s: float = Field(0.05, gt=0.0, description="dq_s: joint speed over which the Coulomb part builds up")


class ControllerConfig(_Section):
    """Gains and limits of the torque controller (hybrid impedance-admittance)."""

    hover_height_m: float = Field(0.01, description="tool tip above the nominal surface in free mode")
    k_pos_n_m: float = Field(2000.0, description="tangential (and free-mode) Cartesian stiffness")
    k_rot_nm_rad: float = Field(
        120.0, description="N m/rad; tilting the tool at the home posture moves four joints, whose rotor inertia "
        "makes it ~5x the model's 0.25 kg m^2: at 60 the tool lagged its turning reference by 2-3 deg"
    )
    damping_ratio: float = 1.0
    apparent_mass_kg: float = Field(3.0, description="used only to set tangential damping from stiffness")
    apparent_inertia_kgm2: float = 0.05
    rot_feedforward: bool = Field(
        True, description="the orientation damps its rate error against the surface lock's reference turn rate, not "
        "the absolute rate, which holds the tool back by rate D_r / K_r (0.1 m cylinder, 2 kN/m, 50 mm/s: the tool "
        "behind its reference by 1.59 deg on average and up to 4.0 without, 0.77 and 3.0 with, measured)"
    )
    ref_velocity_feedforward: bool = Field(
        True, description="the tangential impedance damps the tip's velocity against the reference's, not its absolute "
        "velocity (which drags the tool behind a moving reference and presses it sideways)"
    )
    rot_feedforward_filter_s: float = Field(
        0.1, ge=0.0, description="low-pass of that feed-forward turn rate: it carries the surface lock's noise (0.2 m "
        "cylinder, 50 kN/m, 50 mm/s: sliding RMS 0.204 N at 0.05 s, 0.188 at 0.1 s, measured)"
    )
    k_null_nm_rad: float = 8.0
    d_null_nms_rad: float = 1.5
    tau_max_nm: tuple[float, ...] = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
    tau_rate_max_nm_s: float = Field(1000.0, description="Franka practice: 1 N m per ms")
    ref_filter_tau_s: float = Field(0.02, ge=0.0, description="first-order filter of the tangential reference")
    ref_speed_max_m_s: float = Field(0.1, gt=0.0, description="tangential reference speed limit (control.reference)")
    ref_accel_max_m_s2: float = Field(2.0, gt=0.0, description="tangential reference acceleration limit")
    curve_turn_max_deg_s: float = Field(
        30.0, ge=0.0, description="deg/s; on a curve the reference slows so the surface normal turns at most this "
        "fast under the tool (speed <= this / the learnt curvature; 0 = off). The surface lock follows 29 deg/s (a "
        "0.1 m cylinder under 50 mm/s) to 4.4-5.5 deg; at 57 deg/s (0.1 m/s) it fell behind and lost the contact "
        "from 30 kN/m, from 10 kN/m with 5 ms of F/T delay (measured)"
    )
    curve_turn_accel_max_deg_s2: float = Field(
        64.0, ge=0.0, description="deg/s^2; on a learnt curve the reference's acceleration is held so the normal's "
        "turn speeds up, slows and turns round at most this fast (acceleration <= this / the learnt curvature; 0 = "
        "off). Turning round faster, the tool's turn lags and it overshoots the reference to catch up (measured: "
        "the 0.1 m cylinder at 10 kN/m and 50 mm/s 0.135 -> 0.098 N)"
    )
    curve_radius_min_m: float = Field(
        0.1, gt=0.0, description="the tightest curve the controller is specified for: at the start of a contact, "
        "until the surface lock's curvature learning has settled, the surface is taken to curve this tightly"
    )
    joint_limit_margin_rad: float = Field(0.1, gt=0.0, description="repulsion starts this far from a limit")
    joint_limit_k_nm_rad: float = Field(40.0, ge=0.0, description="repulsion stiffness inside the margin")
    dq_soft_rad_s: float = Field(1.5, gt=0.0, description="extra joint damping above this speed")
    dq_damping_nms_rad: float = Field(5.0, ge=0.0)
    dq_estop_rad_s: float = Field(2.5, gt=0.0, description="estop (gravity + damping only) above this")
    force: ForceConfig = ForceConfig()
    contact: ContactConfig = ContactConfig()
    align: AlignConfig = AlignConfig()
    estimator: EstimatorConfig = EstimatorConfig()
    friction: FrictionCompConfig = FrictionCompConfig()


class ServerConfig(_Section):
    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    static_dir: str = Field("", description="defaults to web/static beside the package")
    token: str = Field("", description="access token; empty = a random one made at start")
    spectators_without_token: bool = Field(False, description="let token-less clients watch read-only")
    allowed_origins: tuple[str, ...] = Field((), description="extra WebSocket origins besides the page's own")
    certfile: str = Field("", description="TLS certificate (PEM); with keyfile, serves https/wss")
    keyfile: str = ""
    max_clients: int = Field(32, ge=1, description="concurrent WebSocket connections")
    max_message_bytes: int = Field(1024, gt=0, description="larger client messages are refused")
    max_body_bytes: int = Field(
        65536, gt=0, description="larger REST request bodies are refused (413) before they are read"
    )
    ws_max_bytes: int = Field(65536, gt=0, description="larger frames close the connection (1009)")
    rate_limit_msgs_s: float = Field(240.0, gt=0.0, description="sustained client message rate")
    rate_burst_msgs: int = Field(120, ge=1, description="messages allowed in a burst above the rate")
    rate_limit_quiet_s: float = Field(
        1.0, gt=0.0, description="a limiting episode (one rate_limited error) ends after this long with nothing dropped"
    )
    send_timeout_s: float = Field(10.0, gt=0.0, description="a client that does not read for this long is dropped")


class SafetyConfig(_Section):
    """Operator presence, deadman and e-stop: pressing unattended is never the resting state."""

    heartbeat_period_s: float = Field(0.1, gt=0.0, description="how often the operator's page beats")
    heartbeat_timeout_s: float = Field(
        0.4, gt=0.0, description="the shortest silence that holds the reference: a lost beat and a real link's "
        "jitter stay below it (the learnt tolerance is never shorter)"
    )
    heartbeat_timeout_max_s: float = Field(
        1.0, gt=0.0, description="the longest the tolerance learnt from the operator's beats grows to"
    )
    heartbeat_margin: float = Field(
        1.25, ge=1.0, description="tolerance = this x the longest gap between the last heartbeat_window beats"
    )
    heartbeat_window: int = Field(100, ge=1, description="beats the tolerance is learnt from (10 s at 10 Hz)")
    unattended_release_s: float = Field(2.0, ge=0.0, description="then this long more: ramp off and lift")
    listen_period_s: float = Field(
        0.05, gt=0.0, description="how often the web layer's event loop says it is listening"
    )
    listen_stall_max_s: float = Field(
        1.0, ge=0.0, description="a stalled event loop has not heard the beats in its socket: its stall is not "
        "counted as the operator's silence, up to this long"
    )
    reclaim_window_s: float = Field(30.0, ge=0.0, description="the same browser may reclaim control this long")
    spectator_estop: bool = Field(True, description="spectators may press the e-stop too")


    @model_validator(mode="after")
    def _ordered(self) -> SafetyConfig:
        if self.heartbeat_timeout_max_s < self.heartbeat_timeout_s:
            raise ValueError("safety.heartbeat_timeout_max_s must not be below safety.heartbeat_timeout_s")
        return self


class LinkConfig(_Section):
    """Simulated network impairment between operator and robot (both directions)."""

    input_delay_ms: float = Field(0.0, ge=0.0, le=5000.0)
    input_jitter_ms: float = Field(0.0, ge=0.0, le=1000.0)
    input_loss: float = Field(0.0, ge=0.0, lt=1.0)
    output_delay_ms: float = Field(0.0, ge=0.0, le=5000.0)
    output_jitter_ms: float = Field(0.0, ge=0.0, le=1000.0)
    output_loss: float = Field(0.0, ge=0.0, lt=1.0)
    output_rate_mbit: float = Field(0.0, ge=0.0, description="bandwidth cap on each client's frames (0: none)")
    output_queue_bytes: int = Field(
        65536, ge=1024, description="the capped link's queue; a full one makes the sender wait, as TCP does"
    )
    seed: int = 0


class SinusoidTaskConfig(_Section):
    """The paper's sinusoidal path, y = A sin(2 pi x / wavelength), centred on the task origin."""

    amplitude_m: float = Field(0.10, gt=0.0, description="half the peak-to-peak height")
    wavelength_m: float = Field(0.20, gt=0.0)
    periods: float = Field(2.0, gt=0.0, description="two periods over 400 mm")
    speed_m_s: float = Field(0.015, gt=0.0, description="autonomous playback, true arc-length speed")


class FillTaskConfig(_Section):
    """The rectangle to fill and its lawnmower plan (passes along the long side, serpentine)."""

    size_m: tuple[float, float] = Field((0.40, 0.20), description="length (task x) and width (task y)")
    pass_spacing_m: float = Field(0.075, gt=0.0, description="distance between neighbouring passes")
    speed_m_s: float = Field(0.025, gt=0.0, description="autonomous playback, true arc-length speed")
    plan_margin_m: float = Field(
        0.002, ge=0.0, description="footprint radius held in reserve where the plan must reach an edge"
    )


class PlaybackConfig(_Section):
    """One-click autonomy: a smooth approach, then constant arc-length speed along the path."""

    approach_speed_m_s: float = Field(0.03, gt=0.0, description="peak speed of the minimum-jerk approach")
    approach_time_min_s: float = Field(0.5, gt=0.0, description="shortest approach, however close")
    ramp_s: float = Field(0.2, gt=0.0, description="speed ramp at start, pause, resume and end of the path")


class TasksConfig(_Section):
    """Swabbing tasks: placement on the surface, geometry, scoring and playback.

    The swab footprint is a disk of ``swab_diameter_m``, 100 mm by default: the paper's
    10 cm sampling disk. It is also what the paper's lawnmower needs: passes 75 mm apart
    are 3/4 of a 100 mm swab (25 mm overlap for tracking error), and a serpentine leaves
    75 mm of edge between pass ends that no turn joins, which both ends must reach (below
    about 80 mm the rectangle cannot be covered at all). The paper's "~60 cm^2 target
    patch" cannot be taken literally (one 10 cm imprint is 78.5 cm^2, the 400 x 200 mm
    rectangle 800 cm^2): coverage and excess are shares of each task's own target area,
    the rectangle or, for a path, the band the footprint sweeps along it (951 cm^2 for the
    sinusoid). By plan alone the three passes spill 25 mm over both long edges, so even an
    exact autonomous fill scores about 35 % excess.
    """

    file: str = Field("", description="JSON file of extra task definitions (see touchteleop.tasks.paths)")
    origin_surface_m: tuple[float, float] | None = Field(
        None, description="task frame origin in surface coordinates; None = the workspace centre"
    )
    yaw_deg: float = Field(
        90.0, description="task x axis from surface x toward y: 400 mm tasks run along the 720 mm side"
    )
    blend_radius_m: float = Field(0.01, ge=0.0, description="fillet radius at the corners of a path")
    sample_spacing_m: float = Field(0.0005, gt=0.0, description="point spacing of the dense path polyline")
    swab_diameter_m: float = Field(0.10, gt=0.0, description="disk painted by the swab (see above)")
    grid_cell_m: float = Field(0.002, gt=0.0, description="coverage grid cell, in surface coordinates")
    swab_force_share: float = Field(0.5, gt=0.0, le=1.0, description="swabbed only at >= share x target force")
    contact_on_n: float = Field(0.8, gt=0.0, description="contact begins above this normal force")
    contact_off_n: float = Field(0.3, ge=0.0, description="contact is lost below this (hysteresis)")
    timeout_s: float = Field(900.0, gt=0.0, description="a trial that runs longer is stopped and scored")
    results_dir: str = Field("results", description="each trial's record is saved here as JSON")
    live_hz: float = Field(4.0, gt=0.0, le=50.0, description="live score, HUD and swept-area updates per second")
    mask_cell_m: float = Field(0.01, gt=0.0, description="cell of the swept-area image sent to the page")
    contact_wait_s: float = Field(15.0, gt=0.0, description="headless: longest wait for contact before a trial")
    sinusoid: SinusoidTaskConfig = SinusoidTaskConfig()
    rectangle: FillTaskConfig = FillTaskConfig()
    playback: PlaybackConfig = PlaybackConfig()

    @model_validator(mode="after")
    def _hysteresis(self) -> TasksConfig:
        if self.contact_off_n >= self.contact_on_n:
            raise ValueError("tasks.contact_off_n must be below tasks.contact_on_n")
        return self


class JoystickConfig(_Section):
    """Joystick baseline: velocity = deflection x speed (radial: no faster on a diagonal), integrated into a
    reference."""

    speed_m_s: float = Field(0.025, gt=0.0, description="tool speed at full deflection, in any direction")
    deadzone: float = Field(0.1, ge=0.0, lt=1.0, description="share of full deflection (its length) read as zero")
    stale_s: float = Field(0.25, gt=0.0, description="a stick not refreshed this long reads as centred")
    send_hz: float = Field(40.0, gt=0.0, le=120.0, description="page: stick messages per second while deflected")
    axes: tuple[int, int] = Field((2, 3), description="page: gamepad axes for x and y (standard mapping: right stick)")
    invert_y: bool = Field(True, description="page: gamepad y is down-positive; invert it to get y up the view")
    key_deflection: float = Field(1.0, gt=0.0, le=1.0, description="page: deflection of an arrow key")


class TouchOperatorConfig(_Section):
    """Scripted touch operator: a finger led along the path, with lag, drift and tremor."""

    speed_m_s: float = Field(0.03, gt=0.0, description="finger speed along the path")
    lag_s: float = Field(0.15, ge=0.0, description="first-order lag of the finger behind its aim")
    tremor_m: float = Field(0.0008, ge=0.0, description="rms of the fast tremor")
    tremor_hz: float = Field(9.0, gt=0.0, description="corner frequency of the tremor (first-order noise)")
    drift_m: float = Field(0.005, ge=0.0, description="rms of the slow sideways drift")
    drift_hz: float = Field(0.4, gt=0.0, description="corner frequency of the drift")
    max_lead_m: float = Field(0.02, gt=0.0, description="the finger waits when this far ahead of the tool")
    send_hz: float = Field(60.0, gt=0.0, description="pointer events per second")


class JoystickOperatorConfig(_Section):
    """Scripted joystick operator: aims the stick at a point ahead on the path, late and noisily."""

    reaction_s: float = Field(0.2, ge=0.0, description="the tool position it reacts to is this old")
    lookahead_m: float = Field(0.015, gt=0.0, description="aim point ahead of the tool along the path")
    gain_per_m: float = Field(80.0, gt=0.0, description="deflection per metre of aim error")
    noise: float = Field(0.2, ge=0.0, description="std of the deflection noise (thumb wobble)")
    noise_hz: float = Field(0.5, gt=0.0, description="corner frequency of the deflection noise")
    send_hz: float = Field(60.0, gt=0.0, description="stick messages per second")
    finish_m: float = Field(0.005, gt=0.0, description="lets go once the tool is this close to the end")


class OperatorsConfig(_Section):
    """Scripted operators for tests and benchmarks; they make no claim about people."""

    touch: TouchOperatorConfig = TouchOperatorConfig()
    joystick: JoystickOperatorConfig = JoystickOperatorConfig()
    seed: int = 0


class StudyCalibration(_Section):
    """Mean figures of one condition and task, measured on real headless trials (``check task``)."""

    condition: Condition
    task: str
    completion_s: float = Field(gt=0.0)
    coverage_pct: float = Field(ge=0.0, le=100.0)
    excess_pct: float = Field(ge=0.0)
    path_rms_mm: float | None = Field(None, ge=0.0)
    force_rms_err_n: float | None = Field(None, ge=0.0)


class SyntheticSignal(_Section):
    """How ``study simulate`` draws one physiological feature: a mean per condition (C1, C2, C3)."""

    feature: str
    means: tuple[float, float, float]
    participant_sd: float = Field(ge=0.0, description="spread of a participant's own baseline")
    condition_sd: float = Field(ge=0.0, description="spread of a participant's mean in one condition")
    noise_sd: float = Field(ge=0.0, description="spread of one window about that mean")


class StudySimulateConfig(_Section):
    """Demo data (``touchteleop study simulate``): every value it writes is flagged synthetic.

    ``--fast`` draws trial metrics around ``calibration`` (the means of scripted-operator trials
    run with ``touchteleop check task`` on the default configuration; rerun it to recalibrate):
    a participant's completion times scale by a log-normal skill factor, each trial adds
    relative noise; C3 is a playback, so it only gets ``autonomous_cv``. TLX and trust
    checklist answers and the raw physiological streams (GSR at ``study.physio.gsr_rate_hz``,
    OpenFace frames, thermal regions; their features computed as ``study import`` does) are
    synthetic in every mode: nobody answered them and nobody wore the sensors. The checklist
    answers are drawn from the trust model itself, with parameters from its priors.
    """

    participants: int = Field(20, ge=1)
    seed: int = 0
    skill_log_sd: float = Field(0.25, ge=0.0, description="log-normal spread of a participant's speed")
    completion_cv: float = Field(0.2, ge=0.0, description="per-trial relative noise of completion time")
    autonomous_cv: float = Field(0.01, ge=0.0, description="per-trial relative noise of a C3 playback")
    coverage_sd_pct: float = Field(2.0, ge=0.0, description="per-trial noise of coverage (manual conditions)")
    excess_sd_pct: float = Field(2.0, ge=0.0, description="per-trial noise of excess (manual conditions)")
    calibration: tuple[StudyCalibration, ...] = (
        StudyCalibration(condition="C1", task="sinusoid", completion_s=36.4, coverage_pct=98.7, excess_pct=2.7,
                         path_rms_mm=2.28, force_rms_err_n=0.047),
        StudyCalibration(condition="C2", task="sinusoid", completion_s=31.3, coverage_pct=97.6, excess_pct=5.8,
                         path_rms_mm=4.29, force_rms_err_n=0.163),
        StudyCalibration(condition="C3", task="sinusoid", completion_s=61.7, coverage_pct=99.7, excess_pct=0.2,
                         path_rms_mm=0.21, force_rms_err_n=0.043),
        StudyCalibration(condition="C1", task="rectangle", completion_s=48.1, coverage_pct=100.0, excess_pct=36.3,
                         force_rms_err_n=0.042),
        StudyCalibration(condition="C2", task="rectangle", completion_s=40.2, coverage_pct=100.0, excess_pct=39.7,
                         force_rms_err_n=0.302),
        StudyCalibration(condition="C3", task="rectangle", completion_s=47.4, coverage_pct=100.0, excess_pct=35.5,
                         force_rms_err_n=0.087),
    )
    tlx_means: tuple[float, float, float] = Field(
        (60.0, 42.0, 22.0), description="synthetic raw TLX per condition (C1, C2, C3), 0-100"
    )
    tlx_participant_sd: float = Field(10.0, ge=0.0, description="a participant's offset on every subscale")
    tlx_condition_sd: float = Field(8.0, ge=0.0, description="a participant's offset in one condition")
    tlx_item_sd: float = Field(10.0, ge=0.0, description="one subscale answer about that level")
    trust_item_sd: float = Field(0.7, ge=0.0, description="one checklist answer about the drawn trust level (points)")
    clock_start_s: float = Field(1.7e9, gt=0.0, description="Unix time of the first synthetic session's raw streams")
    session_gap_s: float = Field(7200.0, gt=0.0, description="synthetic sessions start this far apart")
    gsr_tonic_us: tuple[float, float] = Field((2.0, 10.0), description="range of a participant's tonic level (uS)")
    scr_amplitude_us: tuple[float, float] = Field((0.1, 0.6), description="range of one SCR's amplitude (uS)")
    gsr_noise_us: float = Field(0.005, ge=0.0, description="sensor noise of the synthetic conductance")
    scr_rise_s: float = Field(0.75, gt=0.0, description="rise time constant of a synthetic SCR (Bateman function)")
    scr_decay_s: float = Field(2.0, gt=0.0, description="decay time constant of a synthetic SCR (above the rise)")
    scr_gap_min_s: float = Field(5.0, gt=0.0, description="synthetic SCRs closer than this would run together")
    blink_frames: int = Field(5, ge=1, description="frames of AU45 per synthetic blink (about 170 ms at 30 fps)")
    blink_gap_min_s: float = Field(0.5, gt=0.0, description="shortest time between two synthetic blinks")
    openface_fps: float = Field(30.0, gt=0.0, description="frame rate of the synthetic OpenFace output")
    thermal_hz: float = Field(8.0, gt=0.0, description="rate of the synthetic thermal region export")
    thermal_noise_c: float = Field(0.05, ge=0.0, description="per-frame noise of a region's temperature")
    signal_windows: int = Field(6, ge=1, description="feature windows per participant and condition")
    signal_window_s: float = Field(30.0, gt=0.0, description="length of one feature window")
    signals: tuple[SyntheticSignal, ...] = (
        SyntheticSignal(feature="gsr_peak_rate", means=(6.0, 4.5, 3.0), participant_sd=1.5,
                        condition_sd=1.0, noise_sd=1.5),
        SyntheticSignal(feature="blink_rate", means=(11.0, 14.0, 17.0), participant_sd=3.0,
                        condition_sd=2.5, noise_sd=3.0),
        SyntheticSignal(feature="nose_temp", means=(33.9, 34.2, 34.4), participant_sd=0.6,
                        condition_sd=0.3, noise_sd=0.3),
        SyntheticSignal(feature="periorbital_temp", means=(35.3, 35.1, 35.0), participant_sd=0.4,
                        condition_sd=0.2, noise_sd=0.2),
        SyntheticSignal(feature="forehead_temp", means=(34.6, 34.5, 34.45), participant_sd=0.4,
                        condition_sd=0.2, noise_sd=0.2),
    )


class TrustNorm(_Section):
    """What a good run of one task looks like, for the trust model's performance evidence."""

    task: str
    completion_s: float = Field(gt=0.0, description="a good run's time: no time penalty at or below it")
    excess_pct: float = Field(ge=0.0, description="a good run's excess: no excess penalty at or below it")
    excess_span_pct: float = Field(30.0, gt=0.0, description="excess above the norm that scores zero")


class StudyTrustConfig(_Section):
    """The trust index (TI): this project's Bayesian fusion model, after Guo and Yang (2021).

    Trust is a Beta belief whose pseudo-counts grow with each trial's performance evidence
    and each condition's physiological evidence; the model is written down in docs/trust.md
    with these priors and weights. It is this project's implementation, not the paper's
    validated model (which is not public). Per participant the parameters are fitted with
    emcee to the trust checklist answers; without answers they are drawn from the priors.
    """

    prior_mean_a: float = Field(3.0, gt=0.0, description="Beta(a, b) prior on the initial trust mu0")
    prior_mean_b: float = Field(2.0, gt=0.0, description="Beta(a, b) prior on the initial trust mu0")
    prior_strength_median: float = Field(5.0, gt=0.0, description="log-normal prior on nu0 = alpha0 + beta0")
    prior_strength_log_sd: float = Field(0.5, gt=0.0)
    weight_median: float = Field(1.0, gt=0.0, description="log-normal prior on w_s, w_f and w_phys")
    weight_log_sd: float = Field(0.75, gt=0.0)
    carryover: float = Field(
        1.0, ge=0.0, le=1.0, description="share of the evidence kept into the next condition (1: Guo and Yang)"
    )
    performance_weights: dict[str, float] = Field(
        default_factory=lambda: {"coverage": 0.4, "excess": 0.2, "time": 0.2, "contact": 0.2},
        description="weights of a trial's performance components (docs/trust.md)",
    )
    norms: tuple[TrustNorm, ...] = Field(
        (
            TrustNorm(task="sinusoid", completion_s=61.7, excess_pct=0.2),
            TrustNorm(task="rectangle", completion_s=47.4, excess_pct=35.5),
        ),
        description="per task: the autonomous playback's figures (study.simulate.calibration, C3)",
    )
    physio_weights: dict[str, float] = Field(
        default_factory=lambda: {"gsr_peak_rate": -0.4, "nose_temp": 0.3, "forehead_temp": 0.2, "blink_rate": 0.1},
        description="signed weights of the z-scored features in the physiological trust score",
    )
    walkers: int = Field(96, ge=12, description="emcee walkers (at least twice the 5 parameters; made even)")
    steps: int = Field(400, ge=50, description="emcee steps per walker")
    burn: int = Field(150, ge=0, description="steps discarded first (about 4 autocorrelation times)")
    draws: int = Field(2000, ge=100, description="posterior draws kept per participant")
    seed: int = 0
    credible: float = Field(0.95, gt=0.0, lt=1.0, description="level of the credible intervals")
    contrasts: tuple[tuple[str, str], ...] = Field(
        (("C1", "C2"), ("C3", "C2"), ("C3", "C1")), description="posterior contrasts a - b of TI"
    )


class PhysioConfig(_Section):
    """Raw physiological streams into features (``study import``; docs/physio.md)."""

    window_s: float = Field(30.0, gt=0.0, description="feature windows cut from each condition's span")
    min_window_s: float = Field(10.0, gt=0.0, description="a shorter remainder at a span's end is dropped")
    gsr_rate_hz: float = Field(128.0, gt=0.0, description="Shimmer GSR+ sampling rate, used when a file has none")
    scr_min_amplitude_us: float = Field(0.01, ge=0.0, description="SCRs smaller than this (uS) are not counted")
    openface_min_confidence: float = Field(0.8, ge=0.0, le=1.0, description="frames tracked less surely are ignored")
    blink_merge_frames: int = Field(1, ge=0, description="AU45 gaps up to this many frames join one blink")
    temperature_reference: str = Field("C2", description="facial temperatures are shown relative to it, as the paper")


class StudyConfig(_Section):
    """User study: design, NASA-TLX, physiological features, cognitive-load index, report.

    ``load_index_weights`` is a convention of this project, not a validated instrument: each
    feature is z-normalised within its participant (all of that participant's windows) and
    the index is the weighted sum of those z-scores, averaged per condition. The signs say
    which way a feature moves with load, after the paper and the literature it cites: phasic
    GSR peaks rise with arousal (+), blinks are suppressed under visual load (-), the nose
    tip cools under mental stress (-), periorbital and forehead skin warm (+). The weights'
    magnitudes sum to 1, so the index is in z units.
    """

    db: str = Field("study.db", description="SQLite database of the study")
    conditions: tuple[Condition, ...] = Field(tuple(Condition), description="C1 joystick, C2 touch, C3 autonomous")
    tasks: tuple[str, ...] = Field(("sinusoid", "rectangle"), description="the tasks each condition runs")
    design: Literal["williams", "random"] = Field("williams", description="balanced Latin square or shuffled")
    seed: int = Field(0, description="the random design's seed, stored with each plan")
    tlx_step: int = Field(5, ge=1, le=20, description="subscale resolution on the 0-100 form")
    load_index_weights: dict[str, float] = Field(
        default_factory=lambda: {"gsr_peak_rate": 0.3, "blink_rate": -0.3, "nose_temp": -0.2,
                                 "periorbital_temp": 0.1, "forehead_temp": 0.1},
        description="signed weights of the z-scored features (see above)",
    )
    completion_threshold_s: float = Field(180.0, gt=0.0, description="the ECDF's mark: share finished by then")
    plot_dpi: int = Field(120, ge=50, le=600)
    bootstrap_resamples: int = Field(9999, ge=100, description="paired-difference CIs (scipy.stats.bootstrap)")
    confidence: float = Field(0.95, gt=0.0, lt=1.0, description="level of the bootstrap intervals")
    trust: StudyTrustConfig = StudyTrustConfig()
    physio: PhysioConfig = PhysioConfig()
    simulate: StudySimulateConfig = StudySimulateConfig()


class InspectorConfig(_Section):
    """3D inspector (viser): arm, surface, task frame, forces and estimated normal, read-only.

    viser serves its page and WebSocket itself with no hook for authentication, so the
    inspector binds to loopback only, whatever the console binds to: remote experimenters
    reach it through an SSH tunnel. Off by default with ``serve`` (``--inspector-port``).
    """

    enabled: bool = Field(False, description="start the inspector with the console")
    host: Literal["127.0.0.1", "::1", "localhost"] = Field("127.0.0.1", description="loopback only")
    port: int = Field(8001, ge=0, le=65535, description="0 = any free port; if busy, viser takes the next one")
    rate_hz: float = Field(20.0, gt=0.0, le=60.0, description="scene updates per second")
    force_scale_m_per_n: float = Field(0.01, gt=0.0, description="force arrow length per newton")
    min_force_n: float = Field(0.05, ge=0.0, description="force arrows below this are hidden")
    normal_length_m: float = Field(0.5, gt=0.0, description="normal arrows, long enough to clear the wrist")
    frame_axes_length_m: float = Field(0.06, gt=0.0, description="task frame axes")
    frame_axes_radius_m: float = Field(0.002, gt=0.0)
    arrow_shaft_radius_m: float = Field(0.003, gt=0.0)
    arrow_head_radius_m: float = Field(0.008, gt=0.0)
    arrow_head_length_m: float = Field(0.015, gt=0.0)
    surface_opacity: float = Field(0.6, gt=0.0, le=1.0, description="see-through: force arrows point into it")
    link_rgb: tuple[int, int, int] = Field((236, 236, 234), description="Franka white")
    dark_link_rgb: tuple[int, int, int] = Field((56, 56, 61), description="Franka dark grey")
    dark_links: tuple[str, ...] = Field(("panda_link0", "panda_link7"), description="as in the camera view")
    tool_rgb: tuple[int, int, int] = (89, 92, 102)
    tip_rgb: tuple[int, int, int] = (242, 242, 224)
    measured_rgb: tuple[int, int, int] = Field((220, 50, 47), description="measured contact force")
    target_rgb: tuple[int, int, int] = Field((40, 180, 90), description="target force")
    normal_rgb: tuple[int, int, int] = Field((240, 160, 20), description="estimated surface normal")
    true_normal_rgb: tuple[int, int, int] = Field((120, 120, 200), description="analytic surface normal")
    grid_size_m: float = Field(2.0, gt=0.0, description="floor grid at the table top")
    grid_cell_m: float = Field(0.1, gt=0.0)
    view_from_m: tuple[float, float, float] = Field((1.05, -0.75, 0.5), description="initial camera position")


class RecordConfig(_Section):
    """MCAP recordings of trials and sessions (``touchteleop.record``).

    A writer thread of its own takes small tuples from a bounded queue (the control loop
    offers at most one per state snapshot, 200 Hz; a full queue drops and counts, it never
    blocks), encodes JSON messages with Foxglove well-known schemas where one fits, and closes
    a chunk and flushes the file every ``flush_period_s``, so a killed server loses at most
    about that much and the file stays readable.
    """

    dir: str = Field("recordings", description="every recording is written here (one .mcap per trial or session)")
    trials: bool = Field(True, description="record every trial of the console automatically, one file each")
    headless_trials: bool = Field(
        False, description="also record headless trials (check task, study simulate): about 0.3 MB per sim second"
    )
    queue_size: int = Field(4096, ge=16, description="items the writer thread may lag behind; more are dropped")
    chunk_size_bytes: int = Field(262144, ge=1024, description="a chunk closes when it grows past this")
    flush_period_s: float = Field(0.5, gt=0.0, le=1.0, description="close the chunk and flush at least this often")
    compression: Literal["none", "zstd", "lz4"] = Field(
        "none", description="chunk compression (zstd, lz4 need the zstandard, lz4 packages); JPEG gains nothing"
    )
    image_every: int = Field(1, ge=0, description="record every Nth camera frame (0: no images; JPEG only)")
    video_codec: Literal["h264", "jpeg"] = Field(
        "h264", description="the camera as foxglove.CompressedVideo (H.264, every frame) or CompressedImage (JPEG)"
    )
    replay_keep: int = Field(4, ge=1, description="recordings whose replay timeline stays indexed in memory")


class PageConfig(_Section):
    """What the console page shows (sent to it in ``hello.config``)."""

    force_gauge_max_n: float = Field(
        12.0, gt=0.0, description="full scale of the bar's force gauge, fixed so equal forces look equal: the "
        "10 N stiffness ramp and twice F* fit on it"
    )
    slow_rtf: float = Field(
        0.9, gt=0.0, le=1.0, description="below this real-time factor the page says the simulation runs slow"
    )
    slow_notice_s: float = Field(2.0, ge=0.0, description="the factor must stay below slow_rtf this long first")


class Config(_Section):
    sim: SimConfig = SimConfig()
    robot: RobotConfig = RobotConfig()
    ft: FtConfig = FtConfig()
    loop: LoopConfig = LoopConfig()
    standin: StandinConfig = StandinConfig()
    surface: SurfaceConfig = SurfaceConfig()
    tool: ToolConfig = ToolConfig()
    sensor: SensorConfig = SensorConfig()
    camera: CameraConfig = CameraConfig()
    calibration: CalibrationConfig = CalibrationConfig()
    render: RenderConfig = RenderConfig()
    video: VideoConfig = VideoConfig()
    workspace: WorkspaceConfig = WorkspaceConfig()
    mapping: MappingConfig = MappingConfig()
    controller: ControllerConfig = ControllerConfig()
    server: ServerConfig = ServerConfig()
    safety: SafetyConfig = SafetyConfig()
    link: LinkConfig = LinkConfig()
    tasks: TasksConfig = TasksConfig()
    joystick: JoystickConfig = JoystickConfig()
    operators: OperatorsConfig = OperatorsConfig()
    study: StudyConfig = StudyConfig()
    inspector: InspectorConfig = InspectorConfig()
    record: RecordConfig = RecordConfig()
    page: PageConfig = PageConfig()

    @model_validator(mode="after")
    def _inside_the_force_envelope(self) -> Config:
        """Refuse a simulated plant the force loop's gains are not bounded for (``touchteleop.control.bound``)."""
        f = self.controller.force
        if self.sensor.delay_ms > 1e3 * f.sensing_delay_max_s + 1e-9:
            raise ValueError(
                f"sensor.delay_ms {self.sensor.delay_ms:g} is over the {1e3 * f.sensing_delay_max_s:g} ms the force "
                "loop is designed for (controller.force.sensing_delay_max_s): a later reading makes its gains unstable "
                "on stiff surfaces")
        k = self.surface.stiffness_n_per_m
        if not f.prior_stiffness_min_n_per_m <= k <= f.prior_stiffness_max_n_per_m:
            raise ValueError(
                f"surface.stiffness_n_per_m {k:g} is outside the {f.prior_stiffness_min_n_per_m:g}-"
                f"{f.prior_stiffness_max_n_per_m:g} N/m the force loop's first touch is bounded for "
                "(controller.force.prior_stiffness_*)")
        return self


def load_config(path: str | Path | None = None, overrides: list[str] | None = None) -> Config:
    """Build a Config from an optional JSON/TOML file and ``a.b=value`` overrides.

    Override values are parsed as JSON where they parse (numbers, lists, booleans) and taken
    as strings otherwise. Unknown keys and bad values raise ``ValueError`` naming them.
    """
    data: dict = {}
    if path is not None:
        p = Path(path)
        text = p.read_text()
        data = tomllib.loads(text) if p.suffix == ".toml" else json.loads(text)
    for item in overrides or []:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"override {item!r} is not of the form section.key=value")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        node = data
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"override {key!r}: {part!r} is not a section")
        node[leaf] = value
    return Config.model_validate(data)
