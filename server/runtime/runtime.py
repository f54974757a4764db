"""The Runtime: owns the robot and the controller, follows the control loop, publishes the state.

Two ways to run, chosen when it is built:

* served (``start``: the web console, the inspector): the arm's 1 kHz loop, controller and
  robot together, runs in a process of its own on every backend, the embedded simulator
  included (``robot.process``: pylibfranka holds the GIL while it waits for the arm, and a busy
  console beside the loop, the web server's event loop and the frame fan-out, would stretch
  its periods and be stretched by it). The runtime talks to it through shared memory
  (``robot.twin.ArmTwin``): the command mailbox (target x-y, engaged, the re-arm count)
  written at the snapshot rate, and the ring of state blocks (``RobotState``,
  ``ControlOutput``, where the limited reference is, the simulator's ground truth, the loop's
  wall clock), every one of which ``_follow_loop`` takes in order, 200 Hz of the arm's time:
  supervision, the trial slot, the stick, the snapshot. The safety rules are applied here, on
  this side, exactly as headless; only engaging (and the target) crosses to the loop. A fault
  of the arm or its sensor shows as mode ``fault`` with the robot's own text; the operator's
  re-arm (``Supervisor.rearms``) runs its recovery.
* headless (``headless=True``, ``step``): the simulator and the controller in this process, no
  threads and no renderer, as fast as it computes and deterministic, for command-line trials
  (``check task``, ``study simulate``) and the tests that step it; every
  ``SNAPSHOT_EVERY_STEPS`` ticks it supervises and publishes, and the trial slot and the stick
  tick every period.

Each snapshot is filled in place (``snapshot``); the frame source draws it (the render process,
``render``) or sees it (a real camera, ``camera_feed``, by ``camera.source``), encodes each frame
once per codec in use (the clients' and the recorder's), and each frame goes to ``frame_sink``
(the web layer's fan-out) with the state it shows. An accepted pointer input wakes the renderer
once the snapshot carrying it is published, so its frame need not wait for the next fixed slot
(``render.on_input``, at most ``render.max_fps``). The camera model (``camera.model``: the sim
camera's, or a calibration file's) maps touches and is served.

Data flows one way: input (``inputs``) -> mapping -> target -> controller (its reference
limiter, ``control.reference``, then the force loop) -> robot -> state snapshot -> frames. The
stick and an autonomous trial (``trials``) write the same target as the pointer.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable

import cv2
import numpy as np

from ..camera.capture import SourceSpec
from ..camera.model import CameraModel, camera_model
from ..config import Config
from ..control.contact import Mode, Phase
from ..control.controller import Controller, ControlOutput, home_configuration
from ..control.model import ArmModel
from ..mapping import InputMapper, MappedInput
from ..protocol import (
    PROTOCOL_VERSION,
    CameraView,
    ContactView,
    FrameHeader,
    PointerMsg,
    PublicConfig,
    RobotView,
    SafetyView,
    State,
    StickMsg,
    SurfaceView,
    TaskInfo,
    VideoView,
    frame_messages,
)
from ..record import Recorder
from ..robot.interface import RobotState
from ..robot.mailbox import STATE_EVERY_TICKS
from ..robot.panda_description import ARM_JOINTS
from ..robot.twin import ArmTwin
from ..safety import SafetyMode, Supervisor
from ..sim.robot import SimRobot
from ..sim.scene import build_scene
from ..tasks.joystick import StickInput
from ..tasks.slot import TrialSlot
from ..video.encoder import EncodedFrame
from ..video.pipeline import VideoControl
from .camera_feed import CameraFeed
from .inputs import OperatorInput
from .render import RenderProcess
from .snapshot import RealTimeFactor, SnapshotRing, StateSnapshot

log = logging.getLogger("touchteleop.runtime")

SNAPSHOT_EVERY_STEPS = STATE_EVERY_TICKS  # 200 Hz state snapshots for the renderer and the API, as the loop sends
SNAPSHOT_RING = 256
RTF_WINDOW = 200  # snapshots the real-time factor is measured over (1 s)
FPS_WINDOW = 120  # frames the frame rate is measured over
JOIN_TIMEOUT_S = 3.0
REPLAY_VIEW = ("camera", "surface", "workspace", "d_max")  # the public config a recording keeps (with the tasks)

FrameSink = Callable[[int, dict[str, tuple[bytes, bool]]], None]  # frame id, codec -> (binary message, key)


class Runtime:
    """The robot, its controller and their loops; the web layer and the CLI drive it.

    ``headless``: the simulator and the controller here, stepped by the caller (``step``);
    otherwise the arm's loop process is started now (a ValueError says why it cannot be) and
    ``start`` follows it."""

    def __init__(self, cfg: Config, headless: bool = False) -> None:
        self.cfg = cfg
        self.dt_s = cfg.sim.timestep_s
        self.headless = headless
        self.arm = ArmModel(cfg)
        q0 = home_configuration(cfg, self.arm)
        tip0 = self.arm.tip_pose(q0).translation
        source = SourceSpec.parse(cfg.camera.source)  # a bad source or calibration is refused before the loop starts
        self.camera = camera_model(cfg)
        self.mapper = InputMapper(cfg, self.camera)
        if headless:
            if cfg.robot.kind != "sim":
                raise ValueError("a headless runtime runs the embedded simulator only (robot.kind=sim)")
            self.robot: SimRobot | ArmTwin = SimRobot(cfg, q0)
            self.controller: Controller | None = Controller(cfg, self.arm, q0)
        else:
            self.robot = ArmTwin(cfg, build_scene(cfg), tip0[:2])
            self.controller = None
        self.supervisor = Supervisor(cfg.safety)
        self.safety = SafetyMode.RELEASED  # no operator yet: never pressing unattended
        self._engaged = False
        self._rearms_seen = 0
        if self.controller is not None:
            self.controller.disengage(0.0)
        self.trials = TrialSlot(cfg, cfg.controller.force.target_n)
        # Until a real camera is calibrated the web layer refuses the stick; its integrator needs some axes.
        axes_of = self.camera if self.camera.calibrated else CameraModel.sim(cfg)
        self.inputs = OperatorInput(self.mapper, StickInput(cfg, axes_of, tip0[:2]), tip0[:2])
        self.frame_sink: FrameSink | None = None  # set by the web layer; frames are dropped without one
        self._steps = 0
        self._sim_t_s = 0.0
        self._followed_t_s = 0.0  # the arm's time at the state block followed last
        self._regulating = False
        self._ring = SnapshotRing(SNAPSHOT_RING, self.robot.n_joints)
        self._rtf = RealTimeFactor(RTF_WINDOW)
        self._qpos = np.zeros(self.robot.nq)
        size = (self.camera.width, self.camera.height)
        self.render: RenderProcess | CameraFeed = (
            RenderProcess(cfg, self.robot.nq, self._on_frame) if source.kind == "sim"
            else CameraFeed(cfg, source, size, self._on_frame))
        self._last_jpeg: bytes | None = None  # the calibration page's picture of the sim
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.render_ms = 0.0
        self.encode_ms = 0.0
        self.frame_bytes: dict[str, int] = {}  # codec -> size of its last frame
        self._client_codecs: set[str] = set()  # the page hub says which codecs its clients take
        self._recording_video = False
        self._recordings_seen = 0
        self._wake_seq = 0  # an accepted input not yet in a published snapshot: wake the renderer then
        self.frames_rendered = 0
        self._frame_seqs: OrderedDict[int, int] = OrderedDict()  # frame id -> input seq it reflects
        self._frame_times: deque[float] = deque(maxlen=FPS_WINDOW)
        public = self.public_config().model_dump(mode="json")
        view = {k: v for k, v in public.items() if k in REPLAY_VIEW} | {"tasks": self.trials.overlays()}
        self.recorder = Recorder(cfg.record, list(ARM_JOINTS), size, view)
        first = self.robot.read() if headless else RobotState(0.0, q0.copy(), np.zeros(len(q0)), np.zeros(6))
        self._publish_snapshot(first, tip0, tip0, None)

    # ----- lifecycle -------------------------------------------------------------------
    def start(self, render: bool = True) -> None:
        """Follow the arm's loop process, and show it (unless ``render`` is False: no view wanted)."""
        if self.headless:
            raise RuntimeError("a headless runtime is stepped (step), not started")
        self._thread = threading.Thread(target=self._follow_loop, name="follow-loop", daemon=True)
        self._thread.start()
        if render:
            self.render.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=JOIN_TIMEOUT_S)
        if not self.headless:
            self.robot.close()
        self.render.stop()
        self.recorder.close()

    # ----- input side (called from the web layer) ---------------------------------------
    def pointer(self, client_id: str, msg: PointerMsg) -> MappedInput | None:
        """Apply one pointer event; returns the mapping outcome, or None if it was ignored."""
        if self.supervisor.estopped or self.fault is not None:
            return None
        result = self.inputs.pointer(client_id, msg)
        if result is not None and result.accepted and self.cfg.render.on_input:
            self._wake_seq = msg.seq
        return result

    def stick(self, client_id: str, msg: StickMsg) -> bool:
        """Store one stick deflection (integrated by the control loop); False if ignored."""
        if self.supervisor.estopped or self.fault is not None:
            return False
        self.inputs.stick(client_id, msg)
        return True

    def release(self, client_id: str) -> None:
        """A client went away: end its stroke and centre its stick (the reference stays)."""
        self.inputs.release(client_id)

    def attend(self) -> None:
        """Callers without a page (``inspect --attend``, headless runs): count as a present operator
        now, one that asks the robot to press (the web layer has its own verbs)."""
        self.supervisor.operator_seen(time.monotonic())
        self.supervisor.allow_contact("the headless caller")

    # ----- state ------------------------------------------------------------------------
    def state(self) -> dict:
        """The latest snapshot in its wire form (``GET /api/state``)."""
        with self._ring.lock:
            return self._ring.latest.to_wire()

    def snapshot(self) -> StateSnapshot:
        """A copy of the latest snapshot, typed (for readers off the hot path)."""
        with self._ring.lock:
            return self._ring.latest.copy()

    @property
    def fault(self) -> str | None:
        """The arm's or its sensor's fault, in the robot's words (None: none, or headless)."""
        return None if self.headless else self.robot.fault

    def link_gauges(self) -> dict[str, float]:
        """The control link's health for /metrics (none headless: no loop of its own)."""
        if self.headless:
            return {}
        link = self.robot.link
        return {"control_command_success_rate": link["success_rate"], "control_ticks_total": link["ticks"],
                "control_late_ticks_total": link["late_ticks"], "control_worst_period_seconds": link["worst_period_s"],
                "control_states_dropped_total": self.robot.dropped, "robot_fault": int(self.robot.fault is not None)}

    def loop_timing(self, window_s: float) -> dict:
        """The 1 kHz loop's wall-clock period statistics and its process id (none headless: it is not paced)."""
        return {"pid": None, "periods": 0} if self.headless else self.robot.timing(window_s)

    @property
    def sim_time_s(self) -> float:
        return self._sim_t_s

    @property
    def regulating(self) -> bool:
        """The force controller is in contact and holding the target force."""
        return self._regulating

    @property
    def tip_xy_m(self) -> np.ndarray:
        with self.inputs.lock:
            return self.inputs.tip_xy_m.copy()

    @property
    def video(self) -> VideoControl:
        """What the renderer encodes: codecs, keyframe requests, the bit rate, a wake-up."""
        return self.render.video

    def set_client_codecs(self, codecs: set[str]) -> None:
        """The codecs the connected clients chose (from the web layer): encode those (and the recorder's)."""
        self._client_codecs = set(codecs)
        self._want_codecs()

    def _want_codecs(self) -> None:
        wanted = set(self._client_codecs)
        if self._recording_video:
            wanted.add(self.cfg.record.video_codec)
        self.video.want(wanted)

    @property
    def render_backend(self) -> str | None:
        return self.render.backend

    @property
    def render_error(self) -> str | None:
        return self.render.error

    def camera_stats(self) -> dict | None:
        """A real camera's capture counters (fps, frame age, drops, reconnects); None for the sim."""
        return self.render.stats() if isinstance(self.render, CameraFeed) else None

    def latest_image(self) -> np.ndarray | None:
        """The newest frame as a BGR image (the camera's own, or the sim render's JPEG decoded)."""
        if isinstance(self.render, CameraFeed):
            return self.render.latest_image()
        jpeg = self._last_jpeg
        return None if jpeg is None else cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)

    def frame_seq(self, frame_id: int) -> int:
        """The last input sequence number that frame ``frame_id`` reflects (0 if unknown)."""
        return self._frame_seqs.get(frame_id, 0)

    def fps(self) -> float:
        """Frames rendered per second over the last couple of seconds."""
        times = self._frame_times
        return (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 and times[-1] > times[0] else 0.0

    def public_config(self) -> PublicConfig:
        """What a client needs to draw the overlays and drive (``hello.config``, ``GET /api/config``)."""
        c = self.cfg
        return PublicConfig(
            protocol=PROTOCOL_VERSION,
            camera=CameraView(**self.mapper.camera.public()),
            surface=SurfaceView(type=c.surface.type, height_m=c.surface.height_m,
                                center_xy_m=list(c.surface.center_xy_m), size_xy_m=list(c.surface.size_xy_m)),
            workspace=c.workspace, mapping=c.mapping, d_max=c.mapping.d_max_m, render=c.render,
            safety=SafetyView(heartbeat_period_s=c.safety.heartbeat_period_s,
                              spectator_estop=c.safety.spectator_estop,
                              heartbeat_timeout_s=c.safety.heartbeat_timeout_s,
                              unattended_release_s=c.safety.unattended_release_s),
            tasks=[TaskInfo(**t) for t in self.trials.catalogue()],
            joystick=c.joystick,
            page=c.page,
            contact=ContactView(target_force_n=c.controller.force.target_n,
                                hover_height_m=c.controller.hover_height_m, aligned_deg=c.controller.align.aligned_deg,
                                ramp_start_n=c.controller.estimator.ramp_start_n,
                                ramp_end_n=c.controller.estimator.ramp_end_n),
            robot=RobotView(kind=c.robot.kind, ft=c.ft.url or ("sim" if c.robot.kind == "sim" else "")),
            video=VideoView(codecs=list(c.video.codecs)),
        )

    # ----- the control loop --------------------------------------------------------------
    def step(self, ticks: int) -> None:
        """Headless: run control ticks now, as fast as they compute."""
        if not self.headless:
            raise RuntimeError("the arm's loop runs in its own process: only a headless runtime is stepped")
        for _ in range(ticks):
            self._tick()

    def _tick(self) -> None:
        sample = self._steps % SNAPSHOT_EVERY_STEPS == 0
        self._steps += 1
        state = self.robot.read()
        if sample:
            self._supervise(state.t_s)
        out = self.controller.step(state, self.inputs.target_xy_m)
        self.robot.command(out.tau_nm)
        self.robot.advance()
        self._drive(state.t_s, out, self.dt_s)
        if sample:
            self._publish_snapshot(state, out.tip_pos_m, out.ref_pos_m, out)

    def _follow_loop(self) -> None:
        """The loop runs in its own process: every SNAPSHOT_EVERY_STEPS periods of wall time, take
        each state block it wrote since, then send it the target and whether it may press."""
        period_s = SNAPSHOT_EVERY_STEPS * self.dt_s
        wake_s = time.perf_counter()
        while not self._stop.wait(max(0.0, wake_s - time.perf_counter())):
            wake_s = max(wake_s + period_s, time.perf_counter())  # on a deadline; a late wake-up is not caught up
            for state, out in self.robot.poll():
                self._follow(state, out)
            if self.supervisor.rearms != self._rearms_seen:
                self._rearms_seen = self.supervisor.rearms
                self.robot.rearm()
            self.robot.send(self.inputs.target_xy_m, self._engaged and self.fault is None)

    def _follow(self, state: RobotState, out: ControlOutput | None) -> None:
        """One state block of the loop process, as ``_tick`` handles a sampled period headless."""
        dt_s, self._followed_t_s = state.t_s - self._followed_t_s, state.t_s  # the arm's time since the last
        self._supervise(state.t_s)
        if out is not None:
            self._drive(state.t_s, out, dt_s)
        if self.fault is not None or out is None:  # faulted, or moving home: the target stays at the tool
            self.inputs.hold(self.tip_xy_m)
        tip = out.tip_pos_m if out is not None else self.arm.tip_pose(state.q_rad).translation
        self._publish_snapshot(state, tip, out.ref_pos_m if out is not None else tip, out, self.robot.wall_s)

    def _engage(self, engaged: bool, t_s: float) -> None:
        """Pressing allowed or not: the controller here, or the loop process's."""
        self._engaged = engaged
        if self.controller is None:
            return
        if engaged:
            self.controller.engage()
        else:
            self.controller.disengage(t_s)

    def _drive(self, t_s: float, out: ControlOutput, dt_s: float) -> None:
        """The trial slot and the stick: score this tick, and take their reference if they give one."""
        self._sim_t_s = t_s
        self._regulating = out.mode == Mode.CONTACT and out.phase == Phase.REGULATE
        attended = self.safety is SafetyMode.ATTENDED
        tip_xy = out.tip_pos_m[:2]
        ref = self.trials.tick(t_s, tip_xy, out.normal_force_n, attended, self.supervisor.estopped, self._regulating)
        if ref is None and not self.trials.drives_reference():
            ref = self.inputs.sticks.step(tip_xy, time.monotonic(), dt_s, attended)
        if ref is not None:
            self.inputs.set_target(ref)

    def _supervise(self, t_s: float) -> None:
        """Apply the safety mode: anything but an attended operator freezes the reference; the
        controller presses only while attended or holding and the operator has asked for contact
        (``Supervisor.contact_allowed``); otherwise the force ramps off and the tool lifts to its
        hover height."""
        self.safety = self.supervisor.supervise(time.monotonic())
        pressing = self.safety in (SafetyMode.ATTENDED, SafetyMode.HOLD) and self.supervisor.contact_allowed
        if pressing != self._engaged:
            self._engage(pressing, t_s)
        if self.safety is not SafetyMode.ATTENDED:
            self.inputs.hold(self._reference_xy_m())

    def _reference_xy_m(self) -> np.ndarray:
        """Where the controller's limited reference is now: a held reference stops there."""
        return self.controller.reference.position_xy_m if self.controller is not None else self.robot.hold_xy_m

    def _publish_snapshot(self, state: RobotState, tip_pos: np.ndarray, ref: np.ndarray,
                          out: ControlOutput | None, wall_s: float | None = None) -> None:
        """``wall_s``: when the loop ran this period (its own clock; default now), for the real-time factor."""
        rtf = self._rtf.add(time.perf_counter() if wall_s is None else wall_s, state.t_s)
        contact_n = self.robot.true_contact_force_n()
        trial = self.trials.summary()
        inputs, ring = self.inputs, self._ring
        with inputs.lock, ring.lock:
            inputs.tip_xy_m[:] = tip_pos[:2]
            snap = ring.next()
            snap.fill(ring.next_id, state, tip_pos, ref, out)
            snap.target_xy_m[:] = inputs.target_xy_m
            snap.seq, snap.operator = inputs.seq, inputs.stroking
            snap.sim_contact_force_n = contact_n
            snap.safety = self.safety.value
            episode = self.supervisor.episode
            snap.safety_cause, snap.safety_for_s = episode.cause, time.monotonic() - episode.since_s
            snap.consent, snap.consent_cause = self.supervisor.contact_allowed, self.supervisor.consent_cause
            snap.fault = self.fault
            if snap.fault:
                snap.mode = "fault"
            elif self.safety is SafetyMode.ESTOP:
                snap.mode = "estop"
            snap.rtf, snap.trial = rtf, trial
            ring.publish(snap)
        wake = self._wake_seq and snap.seq >= self._wake_seq
        if wake:
            self._wake_seq = 0
        self.recorder.on_snapshot(snap, self.trials.live, self.trials.drain_events())
        self._follow_recorder()
        self.robot.copy_qpos(self._qpos)
        self.render.feed(snap.id, state.t_s, self._qpos)
        if wake:
            self.video.wake()

    # ----- frames (the render process's reader thread) ------------------------------------
    def _on_frame(self, sid: int, render_ms: float, encode_ms: float, encoded: list[EncodedFrame]) -> None:
        with self._ring.lock:
            # Never skip a frame (an H.264 stream needs every one): a snapshot already gone from
            # the ring (a renderer far behind) is shown with the newest state instead.
            snap = self._ring.find(sid) or self._ring.latest
            state = snap.to_wire()
        self.frames_rendered += 1
        if self.frames_rendered == 1:  # the first frame proved the renderer: now only what clients and recordings use
            self._want_codecs()
        self.render_ms, self.encode_ms = render_ms, encode_ms
        self._frame_times.append(time.monotonic())
        self._frame_seqs[self.frames_rendered] = state["seq"]
        while len(self._frame_seqs) > SNAPSHOT_RING:
            self._frame_seqs.popitem(last=False)
        sink = self.frame_sink
        if sink is not None:
            header = FrameHeader(id=self.frames_rendered, t=state["t"], seq=state["seq"],
                                 t_wall_s=round(time.time(), 4), state=State(**state))
            sink(self.frames_rendered, frame_messages(header, encoded))
        for f in encoded:
            self.frame_bytes[f.codec] = len(f.data)
            self.recorder.on_frame(self.frames_rendered, f, state["t"])
            if f.codec == "jpeg":
                self._last_jpeg = f.data

    def _follow_recorder(self) -> None:
        """Encode the recorded codec while a recording is open; a new file's video starts at a keyframe."""
        recording = self.recorder.recording
        if recording != self._recording_video:
            self._recording_video = recording
            self._want_codecs()
        if self.recorder.opened != self._recordings_seen:
            self._recordings_seen = self.recorder.opened
            if self.cfg.record.video_codec == "h264":
                self.video.request_keyframe()
