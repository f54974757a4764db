"""The wire, in one place: every WebSocket message both ways as a typed model, the frame header,
the error codes and the version (docs/protocol.md describes the same; web/static/protocol.js is
generated from these models by ``js``: ``python -m touchteleop.protocol --js --write``).

Client -> server messages are JSON text, validated strictly here; anything else is refused
with an ``error`` message and changes nothing. Server -> client: JSON text for control
messages (``ServerMessage``), and one binary message per video frame: a 4-byte big-endian
header length, the UTF-8 JSON header (``FrameHeader``), then the payload: a JPEG (header
``type`` "frame") or one H.264 access unit in Annex B (``type`` "video", ``key`` true where a
decoder can start).
"""

from __future__ import annotations

import json
import struct
from enum import StrEnum
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from ..config import JoystickConfig, MappingConfig, PageConfig, RenderConfig, WorkspaceConfig
from ..control.contact import Mode, Phase
from ..safety import SafetyMode
from ..tasks.conditions import Condition, EndState, TrialMode, TrialStatus

PROTOCOL_VERSION = 1

Unit = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
Seq = Annotated[int, Field(ge=0, le=2**53)]
ClientTime = Annotated[float, Field(allow_inf_nan=False)]
Deflection = Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)]
Vec = list[float]


class ErrorCode(StrEnum):
    """Why a client message or connection was refused (the ``code`` of an ``error`` message)."""

    BINARY_NOT_ACCEPTED = "binary_not_accepted"
    TOO_LARGE = "too_large"
    INVALID_JSON = "invalid_json"
    INVALID_MESSAGE = "invalid_message"
    UNKNOWN_TYPE = "unknown_type"
    INVALID_FIELD = "invalid_field"
    UNAUTHORIZED = "unauthorized"
    BAD_ORIGIN = "bad_origin"
    TOO_MANY_CLIENTS = "too_many_clients"
    RATE_LIMITED = "rate_limited"
    NOT_OPERATOR = "not_operator"
    CONTROL_HELD = "control_held"
    UNKNOWN_CLIENT = "unknown_client"
    READ_ONLY = "read_only"
    ESTOP_ACTIVE = "estop_active"
    TRIAL_AUTONOMOUS = "trial_autonomous"
    NOT_CALIBRATED = "not_calibrated"
    CODEC_UNAVAILABLE = "codec_unavailable"


# ===== client -> server ==========================================================================
class _Msg(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    version: Literal[1] = PROTOCOL_VERSION


class PointerMsg(_Msg):
    """client -> server: one pointer event on the view, in normalised image coordinates."""

    type: Literal["pointer"]
    event: Literal["down", "move", "up", "cancel"] = Field(
        alias="phase", description="the pointer event (cancel = the browser's pointercancel)")
    id: Annotated[int, Field(ge=-(2**31), le=2**31, description="the browser's pointerId")]
    u: Unit = Field(description="image x, left (0) to right (1)")
    v: Unit = Field(description="image y, top (0) to bottom (1)")
    seq: Seq = Field(description="the client's input sequence number, increasing")
    t_client_ms: ClientTime = Field(0.0, description="client clock, echoed in nothing, for the client's own figures")


class PingMsg(_Msg):
    """client -> server: round-trip probe; answered by ``pong`` with the same ``t_client_ms``."""

    type: Literal["ping"]
    t_client_ms: ClientTime


class StickMsg(_Msg):
    """client -> server: joystick deflection (C1), x to the right of the view and y up it.

    Each axis in [-1, 1] (a page sends ``-axes[3]`` of a standard gamepad for y); the server
    applies the deadzone and integrates velocity = deflection x ``joystick.speed_m_s``.
    """

    type: Literal["stick"]
    x: Deflection
    y: Deflection
    seq: Seq


class HeartbeatMsg(_Msg):
    """client -> server, several times a second from an open page: "I am here and looking"."""

    type: Literal["heartbeat"]
    visible: bool = True


class ControlMsg(_Msg):
    """client -> server: take, release or hand over control (``to`` = a client id), or ``resume``: the
    operator asks the robot to press again (after a release, an e-stop, a reconnect, a handover)."""

    type: Literal["control"]
    action: Literal["take", "release", "handover", "resume"]
    to: Annotated[str, Field(max_length=64)] = ""


class EstopMsg(_Msg):
    """client -> server: emergency stop (any client, unless spectators are barred)."""

    type: Literal["estop"]


class RearmMsg(_Msg):
    """client -> server: clear the emergency stop (the operator only)."""

    type: Literal["rearm"]


class VideoMsg(_Msg):
    """client -> server, after ``hello``: the codec it decodes (one the hello offers) and whether it
    acknowledges frames (``ack``), which lets the server fit the stream to its link."""

    type: Literal["video"]
    codec: Literal["h264", "jpeg"]
    ack: bool = False


class AckMsg(_Msg):
    """client -> server: every frame up to ``id`` has arrived (cumulative; one per frame or fewer)."""

    type: Literal["ack"]
    id: Annotated[int, Field(ge=0, le=2**53)]


ClientMessage = PointerMsg | PingMsg | StickMsg | HeartbeatMsg | ControlMsg | EstopMsg | RearmMsg | VideoMsg | AckMsg
CLIENT_MODELS: tuple[type[_Msg], ...] = (PointerMsg, PingMsg, StickMsg, HeartbeatMsg, ControlMsg, EstopMsg, RearmMsg,
                                         VideoMsg, AckMsg)
CLIENT_TYPES = tuple(m.model_fields["type"].annotation.__args__[0] for m in CLIENT_MODELS)
_client_adapter: TypeAdapter[ClientMessage] = TypeAdapter(Annotated[ClientMessage, Field(discriminator="type")])


class ProtocolError(ValueError):
    """A refused client message: ``code`` is machine-readable, the text says why."""

    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(message)
        self.code = code


def parse_client_message(raw: str | bytes, max_bytes: int) -> ClientMessage:
    """Validate one client message or raise ``ProtocolError`` (never anything else)."""
    if isinstance(raw, bytes):
        raise ProtocolError(ErrorCode.BINARY_NOT_ACCEPTED, "client messages are JSON text")
    if len(raw.encode()) > max_bytes:
        raise ProtocolError(ErrorCode.TOO_LARGE, f"message exceeds {max_bytes} bytes")
    try:
        data = json.loads(raw)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ProtocolError(ErrorCode.INVALID_JSON, f"not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ProtocolError(ErrorCode.INVALID_MESSAGE, "a message is a JSON object")
    if data.get("type") not in CLIENT_TYPES:
        raise ProtocolError(ErrorCode.UNKNOWN_TYPE, f"unknown message type {str(data.get('type'))[:40]!r}")
    try:
        return _client_adapter.validate_python(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"][1:]) or "message"
        raise ProtocolError(ErrorCode.INVALID_FIELD, f"{where}: {first['msg']}") from None


# ===== what server messages carry ================================================================
class _Wire(BaseModel):
    # the server always sends every field, defaults included: its schema says so
    model_config = ConfigDict(extra="forbid", json_schema_serialization_defaults_required=True)


class CameraView(_Wire):
    """The overhead camera's model (docs/camera-calibration.md): OpenCV's intrinsics and lens
    distortion (pixel centres at integers), MuJoCo's pose (looks along its -z, image up is its +y).
    A real camera not yet calibrated has only its image size (``calibrated`` false, the rest null)."""

    width: int = Field(description="image width, px")
    height: int = Field(description="image height, px")
    calibrated: bool = Field(description="false: nothing maps through this camera yet (touches are refused)")
    fx: float | None = Field(None, description="focal length along x, px")
    fy: float | None = Field(None, description="focal length along y, px")
    cx: float | None = Field(None, description="principal point x, px (the top-left pixel's centre is 0)")
    cy: float | None = Field(None, description="principal point y, px")
    dist: Vec | None = Field(None, description="OpenCV's distortion coefficients (k1, k2, p1, p2, k3, ...)")
    pos: Vec | None = Field(None, description="position [3], world, m")
    xmat: Vec | None = Field(None, description="rotation [9], row-major: its columns are the camera axes in the world")
    fovy_deg: float | None = Field(None, description="vertical field of view of the simulated camera, degrees")


class SurfaceView(_Wire):
    type: Literal["flat", "incline", "cylinder", "sphere"]
    height_m: float = Field(description="world height of the work surface's top")
    center_xy_m: Vec
    size_xy_m: Vec


class SafetyView(_Wire):
    heartbeat_period_s: float = Field(description="how often the operator's page beats")
    spectator_estop: bool = Field(description="spectators may press the e-stop")
    heartbeat_timeout_s: float = Field(description="the shortest silence that holds the reference")
    unattended_release_s: float = Field(description="how long after the hold began the robot is released")


class ContactView(_Wire):
    """What the page needs to show the first contact's phases and their progress."""

    target_force_n: float = Field(description="F*, the force held in contact")
    hover_height_m: float = Field(description="the tool tip above the nominal surface when off it")
    aligned_deg: float = Field(description="the alignment ends below this tilt error")
    ramp_start_n: float = Field(description="the stiffness ramp's first force")
    ramp_end_n: float = Field(description="the stiffness ramp's last force")


class TaskInfo(_Wire):
    name: str
    kind: Literal["path", "fill"]
    speed_m_s: float = Field(description="autonomous playback speed along the path")


class InspectorLink(_Wire):
    url: str = Field(description="the 3D inspector's page (loopback)")


class RobotView(_Wire):
    kind: Literal["sim", "fr3", "panda"] = Field(description="the embedded simulator, an FR3, a Panda")
    ft: str = Field(description='the wrist sensor: "sim", netft://HOST[:PORT] or franka://')


class VideoView(_Wire):
    codecs: list[Literal["h264", "jpeg"]] = Field(description="the codecs the server encodes, preferred first")


class PublicConfig(_Wire):
    """What a client needs to draw the overlays and drive: ``hello.config`` and ``GET /api/config``."""

    protocol: int = Field(description="the protocol version")
    camera: CameraView
    surface: SurfaceView
    workspace: WorkspaceConfig = Field(description="clamp bounds of the reference, world, m")
    mapping: MappingConfig = Field(description="finger -> surface mapping: mode and parameters")
    d_max: float = Field(description="jump guard: an input farther than this from the tool is ignored, m")
    render: RenderConfig
    safety: SafetyView
    tasks: list[TaskInfo]
    joystick: JoystickConfig
    page: PageConfig = Field(description="what the page shows: the force gauge's scale, the slow-simulation notice")
    contact: ContactView
    robot: RobotView = Field(description="the arm and its wrist sensor")
    video: VideoView
    inspector: InspectorLink | None = Field(None, description="only when the console runs the 3D inspector")


class Gains(_Wire):
    """The normal loop's gains now."""

    kp: float = Field(description="inner PD stiffness, N/m")
    kd: float = Field(description="inner PD damping, N s/m")
    ba: float = Field(description="admittance damping, N s/m")
    ma: float = Field(description="admittance mass, kg")


class TrialSummary(_Wire):
    """A trial in brief: in every state snapshot, and the head of the ``trial`` object."""

    id: int = Field(description="increasing")
    task: str
    mode: TrialMode
    condition: Condition
    status: TrialStatus | EndState
    started: bool = Field(description="scoring has begun")
    time_s: float
    coverage_pct: float
    excess_pct: float
    path_rms_mm: float | None = Field(description="null for fills")
    contact_losses: int


class Score(_Wire):
    """Every figure of a trial so far (or final)."""

    completion_s: float
    coverage_pct: float
    excess_pct: float
    path_rms_mm: float | None
    force_rms_err_n: float | None
    force_min_n: float | None
    force_max_n: float | None
    contact_losses: int
    target_area_cm2: float
    swabbed_area_cm2: float


class CoverageMask(_Wire):
    """The swept area: nx x ny cells of cell_m on the surface plane at height z_m."""

    nx: int
    ny: int
    cell_m: float
    origin_m: Vec = Field(description="world x-y of the first cell's corner")
    z_m: float
    bits: str = Field(description="base64 of the cells row by row (j outer, i inner), 8 a byte, MSB first")


class TrialLive(TrialSummary):
    """The trial now, as ``GET /api/trial`` and the ``trial`` message have it."""

    score: Score
    mask: CoverageMask


class TrialRecord(_Wire):
    """A trial's record, as saved to ``tasks.results_dir``."""

    task: str
    mode: TrialMode
    condition: Condition
    finished: bool
    end_reason: EndState
    parameters: dict = Field(description="driver, seed, target force, task speed, swab, grid, placement, "
                                         "and the condition's settings")
    metrics: Score


class State(_Wire):
    """The robot at one instant: every frame header's ``state`` and ``GET /api/state``."""

    t: float = Field(description="simulated time, s")
    ee: Vec = Field(description="tool tip [x, y, z], world, m")
    ref: Vec = Field(description="the controller's reference [x, y, z], world, m")
    target: Vec = Field(description="the last accepted input point [x, y], world, m")
    normal_force: float = Field(description="measured normal force, N, positive pressing into the surface")
    sim_contact_force: float | None = Field(description="the simulator's ground-truth contact force, N (null on a "
                                                        "real arm)")
    wrench: Vec = Field(description="contact wrench [6], tool frame, N and N m")
    mode: Mode = Field(description="the force controller's mode (estop while the e-stop is pressed, fault while "
                                   "the arm or its sensor is faulted)")
    fault: str | None = Field(None, description="the arm's or its sensor's fault, in the robot's own words")
    phase: Phase = Field(description="the controller's phase in contact")
    target_force: float = Field(description="N")
    contact: bool
    k_est: float | None = Field(description="estimated surface stiffness, N/m")
    gains: Gains | None
    normal: Vec = Field(description="estimated outward surface normal [3], world")
    tilt_deg: float = Field(description="tool axis against the estimated normal")
    curve_speed: float | None = Field(None, description="m/s: the tool is slowed to this for the surface's "
                                      "curvature (the surface lock follows the normal only so fast; at a contact's "
                                      "start, until the curvature is learnt); null when not slowed")
    safety: SafetyMode
    safety_cause: str = Field(description="why the safety mode is what it is (the supervisor's episode)")
    safety_for_s: float = Field(description="wall seconds in that safety mode")
    consent: bool = Field(description="the operator has asked the robot to press since it was last withdrawn")
    consent_cause: str = Field(description="the act that asked, or what withdrew it")
    operator: bool = Field(description="in a frame: a finger holds a stroke; in GET /api/state: a client "
                                       "holds control")
    seq: int = Field(description="the last input applied")
    rtf: float = Field(description="physics real-time factor")
    tau: Vec | None = Field(description="joint torques [7], N m")
    trial: TrialSummary | None = Field(description="null before the first trial")


# ===== server -> client ==========================================================================
class _ServerMsg(_Wire):
    version: Literal[1] = PROTOCOL_VERSION

    def text(self) -> str:
        return self.model_dump_json(exclude_unset=False)


class Hello(_ServerMsg):
    """server -> client, once, first, on connect."""

    type: Literal["hello"] = "hello"
    client_id: str = Field(description="this connection's id (what control handover names)")
    config: PublicConfig


class You(_Wire):
    id: str
    role: Literal["operator", "spectator", "viewer"] = Field(
        description="spectator: has the token, may take control; viewer: no token, watches only")
    lease: str | None = Field(None, description="the operator's own copy only: the secret a REST re-arm "
                                               "shows (X-Operator-Lease)")


class ClientRef(_Wire):
    id: str
    label: str


class ClientInfo(ClientRef):
    access: Literal["full", "spectator"]


class Session(_ServerMsg):
    """server -> client, on connect and whenever control changes hands or the e-stop changes."""

    type: Literal["session"] = "session"
    you: You
    operator: ClientRef | None = Field(description="the client holding control")
    clients: list[ClientInfo]
    estop: bool = Field(description="the emergency stop is pressed")


class Error(_ServerMsg):
    """server -> client: a refused message or connection; nothing was changed by it."""

    type: Literal["error"] = "error"
    code: ErrorCode
    message: str = Field(description="human-readable (for invalid_field it starts with the field's name)")


class Pong(_ServerMsg):
    """server -> client: the answer to a ``ping``."""

    type: Literal["pong"] = "pong"
    t_client_ms: float = Field(description="copied from the ping")
    t_server_s: float = Field(description="simulated time when it was answered, s")


class InputResult(_ServerMsg):
    """server -> client: sent only when an input did not move the reference (the jump guard)."""

    type: Literal["input"] = "input"
    seq: int
    accepted: bool
    reason: str


class TrialUpdate(_ServerMsg):
    """server -> client, a few times a second while a trial runs and on every change of it."""

    type: Literal["trial"] = "trial"
    trial: TrialLive | None


class TrialEnded(_ServerMsg):
    """server -> client, once when a trial ends: its record, as saved to ``file``."""

    type: Literal["result"] = "result"
    result: TrialRecord
    file: str | None = Field(description="the record's file name in tasks.results_dir (null if unsaved)")


class FrameHeader(_ServerMsg):
    """server -> client, binary: the header in front of each frame's JPEG (``frame``) or H.264 (``video``)."""

    type: Literal["frame", "video"] = "frame"
    id: int = Field(description="frame number, increasing: never an older frame after a newer one")
    t: float = Field(description="simulated time of the state the image shows, s")
    seq: int = Field(description="the last input seq applied before that state")
    t_wall_s: float = Field(description="the server's wall clock when the frame was encoded, s since the epoch")
    codec: Literal["jpeg", "h264"] = "jpeg"
    key: bool = Field(True, description="a decoder can start here (every JPEG; an H.264 IDR with SPS and PPS)")
    codec_string: str = Field("", description="H.264 keyframes: the WebCodecs codec name, e.g. avc1.42c01f")
    state: State


ServerMessage = Hello | Session | Error | Pong | InputResult | TrialUpdate | TrialEnded
SERVER_MODELS: tuple[type[_ServerMsg], ...] = (Hello, Session, Error, Pong, InputResult, TrialUpdate, TrialEnded,
                                               FrameHeader)
SERVER_TYPES = tuple(m.model_fields["type"].default for m in SERVER_MODELS)


def error(code: ErrorCode, message: str) -> str:
    """The ``error`` message's text (the one server message most call sites build)."""
    return Error(code=code, message=message).text()


def frame_message(header: FrameHeader, jpeg: bytes) -> bytes:
    """server -> client binary frame: 4-byte big-endian header length, the header, the JPEG."""
    head = header.model_dump_json().encode()
    return struct.pack(">I", len(head)) + head + jpeg


def frame_messages(header: FrameHeader, frames: list) -> dict[str, tuple[bytes, bool]]:
    """The one frame in each codec it was encoded in (``video.encoder.EncodedFrame``s): codec -> (message, key)."""
    out: dict[str, tuple[bytes, bool]] = {}
    for f in frames:
        kind = "frame" if f.codec == "jpeg" else "video"
        head = header.model_copy(update={"type": kind, "codec": f.codec, "key": f.key, "codec_string": f.codec_string})
        out[f.codec] = (frame_message(head, f.data), f.key)
    return out


def split_frame(message: bytes) -> tuple[dict, bytes]:
    """Inverse of ``frame_message`` (for Python clients: tests, bench, scripted operators)."""
    (n,) = struct.unpack(">I", message[:4])
    return json.loads(message[4:4 + n]), message[4 + n:]
