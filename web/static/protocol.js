// Generated from server/protocol/ by `python -m touchteleop.protocol --js --write`: do not edit.
// The wire between this page and the console; docs/protocol.md describes it in words.

export const PROTOCOL_VERSION = 1;
/** Message types a client sends. */
export const CLIENT_TYPES = Object.freeze(["pointer", "ping", "stick", "heartbeat", "control", "estop", "rearm", "video", "ack"]);
/** Message types the server sends (frame: binary). */
export const SERVER_TYPES = Object.freeze(["hello", "session", "error", "pong", "input", "trial", "result", "frame"]);
/** Codes of the error message. */
export const ERROR_CODES = Object.freeze(["binary_not_accepted", "too_large", "invalid_json", "invalid_message", "unknown_type", "invalid_field", "unauthorized", "bad_origin", "too_many_clients", "rate_limited", "not_operator", "control_held", "unknown_client", "read_only", "estop_active", "trial_autonomous", "not_calibrated", "codec_unavailable"]);
/** The ways a trial is driven. */
export const TRIAL_MODES = Object.freeze(["touch", "joystick", "autonomous"]);
/** The study's condition of each mode. */
export const CONDITION = Object.freeze({"touch": "C2", "joystick": "C1", "autonomous": "C3"});
/** Statuses of a trial that has not ended. */
export const TRIAL_STATUSES = Object.freeze(["waiting", "approach", "running", "paused", "held"]);
/** How a trial ends. */
export const END_STATES = Object.freeze(["finished", "aborted", "estop", "timeout"]);
/** What the supervisor allows the robot. */
export const SAFETY_MODES = Object.freeze(["attended", "hold", "released", "estop"]);

/**
 * client -> server: every frame up to ``id`` has arrived (cumulative; one per frame or fewer).
 * @typedef {Object} AckMsg
 * @property {1} [version]
 * @property {"ack"} type
 * @property {number} id
 */

/**
 * The overhead camera's model (docs/camera-calibration.md): OpenCV's intrinsics and lens distortion (pixel centres at integers), MuJoCo's pose (looks along its -z, image up is its +y). A real camera not yet calibrated has only its image size (``calibrated`` false, the rest null).
 * @typedef {Object} CameraView
 * @property {number} width image width, px
 * @property {number} height image height, px
 * @property {boolean} calibrated false: nothing maps through this camera yet (touches are refused)
 * @property {number|null} fx focal length along x, px
 * @property {number|null} fy focal length along y, px
 * @property {number|null} cx principal point x, px (the top-left pixel's centre is 0)
 * @property {number|null} cy principal point y, px
 * @property {Array<number>|null} dist OpenCV's distortion coefficients (k1, k2, p1, p2, k3, ...)
 * @property {Array<number>|null} pos position [3], world, m
 * @property {Array<number>|null} xmat rotation [9], row-major: its columns are the camera axes in the world
 * @property {number|null} fovy_deg vertical field of view of the simulated camera, degrees
 */

/**
 * @typedef {Object} ClientInfo
 * @property {string} id
 * @property {string} label
 * @property {"full"|"spectator"} access
 */

/**
 * @typedef {Object} ClientRef
 * @property {string} id
 * @property {string} label
 */

/**
 * The study's name for how a trial is driven.
 * @typedef {"C1"|"C2"|"C3"} Condition
 */

/**
 * What the page needs to show the first contact's phases and their progress.
 * @typedef {Object} ContactView
 * @property {number} target_force_n F*, the force held in contact
 * @property {number} hover_height_m the tool tip above the nominal surface when off it
 * @property {number} aligned_deg the alignment ends below this tilt error
 * @property {number} ramp_start_n the stiffness ramp's first force
 * @property {number} ramp_end_n the stiffness ramp's last force
 */

/**
 * client -> server: take, release or hand over control (``to`` = a client id), or ``resume``: the operator asks the robot to press again (after a release, an e-stop, a reconnect, a handover).
 * @typedef {Object} ControlMsg
 * @property {1} [version]
 * @property {"control"} type
 * @property {"take"|"release"|"handover"|"resume"} action
 * @property {string} [to]
 */

/**
 * The swept area: nx x ny cells of cell_m on the surface plane at height z_m.
 * @typedef {Object} CoverageMask
 * @property {number} nx
 * @property {number} ny
 * @property {number} cell_m
 * @property {Array<number>} origin_m world x-y of the first cell's corner
 * @property {number} z_m
 * @property {string} bits base64 of the cells row by row (j outer, i inner), 8 a byte, MSB first
 */

/**
 * How a trial ended.
 * @typedef {"finished"|"aborted"|"estop"|"timeout"} EndState
 */

/**
 * server -> client: a refused message or connection; nothing was changed by it.
 * @typedef {Object} Error
 * @property {1} version
 * @property {"error"} type
 * @property {ErrorCode} code
 * @property {string} message human-readable (for invalid_field it starts with the field's name)
 */

/**
 * Why a client message or connection was refused (the ``code`` of an ``error`` message).
 * @typedef {"binary_not_accepted"|"too_large"|"invalid_json"|"invalid_message"|"unknown_type"|"invalid_field"|"unauthorized"|"bad_origin"|"too_many_clients"|"rate_limited"|"not_operator"|"control_held"|"unknown_client"|"read_only"|"estop_active"|"trial_autonomous"|"not_calibrated"|"codec_unavailable"} ErrorCode
 */

/**
 * client -> server: emergency stop (any client, unless spectators are barred).
 * @typedef {Object} EstopMsg
 * @property {1} [version]
 * @property {"estop"} type
 */

/**
 * server -> client, binary: the header in front of each frame's JPEG (``frame``) or H.264 (``video``).
 * @typedef {Object} FrameHeader
 * @property {1} version
 * @property {"frame"|"video"} type
 * @property {number} id frame number, increasing: never an older frame after a newer one
 * @property {number} t simulated time of the state the image shows, s
 * @property {number} seq the last input seq applied before that state
 * @property {number} t_wall_s the server's wall clock when the frame was encoded, s since the epoch
 * @property {"jpeg"|"h264"} codec
 * @property {boolean} key a decoder can start here (every JPEG; an H.264 IDR with SPS and PPS)
 * @property {string} codec_string H.264 keyframes: the WebCodecs codec name, e.g. avc1.42c01f
 * @property {State} state
 */

/**
 * The normal loop's gains now.
 * @typedef {Object} Gains
 * @property {number} kp inner PD stiffness, N/m
 * @property {number} kd inner PD damping, N s/m
 * @property {number} ba admittance damping, N s/m
 * @property {number} ma admittance mass, kg
 */

/**
 * client -> server, several times a second from an open page: "I am here and looking".
 * @typedef {Object} HeartbeatMsg
 * @property {1} [version]
 * @property {"heartbeat"} type
 * @property {boolean} [visible]
 */

/**
 * server -> client, once, first, on connect.
 * @typedef {Object} Hello
 * @property {1} version
 * @property {"hello"} type
 * @property {string} client_id this connection's id (what control handover names)
 * @property {PublicConfig} config
 */

/**
 * server -> client: sent only when an input did not move the reference (the jump guard).
 * @typedef {Object} InputResult
 * @property {1} version
 * @property {"input"} type
 * @property {number} seq
 * @property {boolean} accepted
 * @property {string} reason
 */

/**
 * @typedef {Object} InspectorLink
 * @property {string} url the 3D inspector's page (loopback)
 */

/**
 * Joystick baseline: velocity = deflection x speed (radial: no faster on a diagonal), integrated into a reference.
 * @typedef {Object} JoystickConfig
 * @property {number} [speed_m_s] tool speed at full deflection, in any direction
 * @property {number} [deadzone] share of full deflection (its length) read as zero
 * @property {number} [stale_s] a stick not refreshed this long reads as centred
 * @property {number} [send_hz] page: stick messages per second while deflected
 * @property {Array<number>} [axes] page: gamepad axes for x and y (standard mapping: right stick)
 * @property {boolean} [invert_y] page: gamepad y is down-positive; invert it to get y up the view
 * @property {number} [key_deflection] page: deflection of an arrow key
 */

/**
 * @typedef {Object} MappingConfig
 * @property {"collocated"|"screen"} [mode]
 * @property {number} [d_max_m] jump guard: farther inputs are ignored
 * @property {number} [capture_radius_m] a stroke that starts out of reach picks the tool up only where the finger passes this close to it
 * @property {ScreenMappingConfig} [screen]
 */

/**
 * @typedef {"free"|"approach"|"contact"|"hold"|"estop"|"fault"} Mode
 */

/**
 * What the console page shows (sent to it in ``hello.config``).
 * @typedef {Object} PageConfig
 * @property {number} [force_gauge_max_n] full scale of the bar's force gauge, fixed so equal forces look equal: the 10 N stiffness ramp and twice F* fit on it
 * @property {number} [slow_rtf] below this real-time factor the page says the simulation runs slow
 * @property {number} [slow_notice_s] the factor must stay below slow_rtf this long first
 */

/**
 * @typedef {"none"|"align"|"estimate"|"regulate"} Phase
 */

/**
 * client -> server: round-trip probe; answered by ``pong`` with the same ``t_client_ms``.
 * @typedef {Object} PingMsg
 * @property {1} [version]
 * @property {"ping"} type
 * @property {number} t_client_ms
 */

/**
 * client -> server: one pointer event on the view, in normalised image coordinates.
 * @typedef {Object} PointerMsg
 * @property {1} [version]
 * @property {"pointer"} type
 * @property {"down"|"move"|"up"|"cancel"} phase the pointer event (cancel = the browser's pointercancel)
 * @property {number} id the browser's pointerId
 * @property {number} u image x, left (0) to right (1)
 * @property {number} v image y, top (0) to bottom (1)
 * @property {number} seq the client's input sequence number, increasing
 * @property {number} [t_client_ms] client clock, echoed in nothing, for the client's own figures
 */

/**
 * server -> client: the answer to a ``ping``.
 * @typedef {Object} Pong
 * @property {1} version
 * @property {"pong"} type
 * @property {number} t_client_ms copied from the ping
 * @property {number} t_server_s simulated time when it was answered, s
 */

/**
 * What a client needs to draw the overlays and drive: ``hello.config`` and ``GET /api/config``.
 * @typedef {Object} PublicConfig
 * @property {number} protocol the protocol version
 * @property {CameraView} camera
 * @property {SurfaceView} surface
 * @property {WorkspaceConfig} workspace clamp bounds of the reference, world, m
 * @property {MappingConfig} mapping finger -> surface mapping: mode and parameters
 * @property {number} d_max jump guard: an input farther than this from the tool is ignored, m
 * @property {RenderConfig} render
 * @property {SafetyView} safety
 * @property {Array<TaskInfo>} tasks
 * @property {JoystickConfig} joystick
 * @property {PageConfig} page what the page shows: the force gauge's scale, the slow-simulation notice
 * @property {ContactView} contact
 * @property {RobotView} robot the arm and its wrist sensor
 * @property {VideoView} video
 * @property {InspectorLink|null} inspector only when the console runs the 3D inspector
 */

/**
 * client -> server: clear the emergency stop (the operator only).
 * @typedef {Object} RearmMsg
 * @property {1} [version]
 * @property {"rearm"} type
 */

/**
 * @typedef {Object} RenderConfig
 * @property {number} [fps]
 * @property {number} [jpeg_quality]
 * @property {number} [msaa_samples] off-screen multisampling; 4 triples the software-GL render time at 1280x720
 * @property {boolean} [on_input] an accepted input renders the next frame at once, not at the next slot
 * @property {number} [max_fps] rendering on input never exceeds this rate: at about 19 ms to render and encode a 1280x720 frame, 40 fps leaves the physics its core on 2
 * @property {number} [nice] the render process lowers its own priority by this (os.nice): when the CPU is short, the view's frames wait, not the arm's control loop
 */

/**
 * @typedef {Object} RobotView
 * @property {"sim"|"fr3"|"panda"} kind the embedded simulator, an FR3, a Panda
 * @property {string} ft the wrist sensor: "sim", netft://HOST[:PORT] or franka://
 */

/**
 * @typedef {"attended"|"hold"|"released"|"estop"} SafetyMode
 */

/**
 * @typedef {Object} SafetyView
 * @property {number} heartbeat_period_s how often the operator's page beats
 * @property {boolean} spectator_estop spectators may press the e-stop
 * @property {number} heartbeat_timeout_s the shortest silence that holds the reference
 * @property {number} unattended_release_s how long after the hold began the robot is released
 */

/**
 * Every figure of a trial so far (or final).
 * @typedef {Object} Score
 * @property {number} completion_s
 * @property {number} coverage_pct
 * @property {number} excess_pct
 * @property {number|null} path_rms_mm
 * @property {number|null} force_rms_err_n
 * @property {number|null} force_min_n
 * @property {number|null} force_max_n
 * @property {number} contact_losses
 * @property {number} target_area_cm2
 * @property {number} swabbed_area_cm2
 */

/**
 * The paper's PPM mapping (published operator code: 13 in 3840x2160 screen).
 * @typedef {Object} ScreenMappingConfig
 * @property {number} [width_px]
 * @property {number} [height_px]
 * @property {number} [diagonal_mm]
 * @property {number} [k]
 * @property {number} [c1_mm]
 * @property {number} [c2_mm]
 * @property {Array<number>} [origin_xy_m] world point of the formula's (0, 0): puts the screen centre on the workspace centre
 */

/**
 * server -> client, on connect and whenever control changes hands or the e-stop changes.
 * @typedef {Object} Session
 * @property {1} version
 * @property {"session"} type
 * @property {You} you
 * @property {ClientRef|null} operator the client holding control
 * @property {Array<ClientInfo>} clients
 * @property {boolean} estop the emergency stop is pressed
 */

/**
 * The robot at one instant: every frame header's ``state`` and ``GET /api/state``.
 * @typedef {Object} State
 * @property {number} t simulated time, s
 * @property {Array<number>} ee tool tip [x, y, z], world, m
 * @property {Array<number>} ref the controller's reference [x, y, z], world, m
 * @property {Array<number>} target the last accepted input point [x, y], world, m
 * @property {number} normal_force measured normal force, N, positive pressing into the surface
 * @property {number|null} sim_contact_force the simulator's ground-truth contact force, N (null on a real arm)
 * @property {Array<number>} wrench contact wrench [6], tool frame, N and N m
 * @property {Mode} mode the force controller's mode (estop while the e-stop is pressed, fault while the arm or its sensor is faulted)
 * @property {string|null} fault the arm's or its sensor's fault, in the robot's own words
 * @property {Phase} phase the controller's phase in contact
 * @property {number} target_force N
 * @property {boolean} contact
 * @property {number|null} k_est estimated surface stiffness, N/m
 * @property {Gains|null} gains
 * @property {Array<number>} normal estimated outward surface normal [3], world
 * @property {number} tilt_deg tool axis against the estimated normal
 * @property {number|null} curve_speed m/s: the tool is slowed to this for the surface's curvature (the surface lock follows the normal only so fast; at a contact's start, until the curvature is learnt); null when not slowed
 * @property {SafetyMode} safety
 * @property {string} safety_cause why the safety mode is what it is (the supervisor's episode)
 * @property {number} safety_for_s wall seconds in that safety mode
 * @property {boolean} consent the operator has asked the robot to press since it was last withdrawn
 * @property {string} consent_cause the act that asked, or what withdrew it
 * @property {boolean} operator in a frame: a finger holds a stroke; in GET /api/state: a client holds control
 * @property {number} seq the last input applied
 * @property {number} rtf physics real-time factor
 * @property {Array<number>|null} tau joint torques [7], N m
 * @property {TrialSummary|null} trial null before the first trial
 */

/**
 * client -> server: joystick deflection (C1), x to the right of the view and y up it. Each axis in [-1, 1] (a page sends ``-axes[3]`` of a standard gamepad for y); the server applies the deadzone and integrates velocity = deflection x ``joystick.speed_m_s``.
 * @typedef {Object} StickMsg
 * @property {1} [version]
 * @property {"stick"} type
 * @property {number} x
 * @property {number} y
 * @property {number} seq
 */

/**
 * @typedef {Object} SurfaceView
 * @property {"flat"|"incline"|"cylinder"|"sphere"} type
 * @property {number} height_m world height of the work surface's top
 * @property {Array<number>} center_xy_m
 * @property {Array<number>} size_xy_m
 */

/**
 * @typedef {Object} TaskInfo
 * @property {string} name
 * @property {"path"|"fill"} kind
 * @property {number} speed_m_s autonomous playback speed along the path
 */

/**
 * server -> client, once when a trial ends: its record, as saved to ``file``.
 * @typedef {Object} TrialEnded
 * @property {1} version
 * @property {"result"} type
 * @property {TrialRecord} result
 * @property {string|null} file the record's file name in tasks.results_dir (null if unsaved)
 */

/**
 * The trial now, as ``GET /api/trial`` and the ``trial`` message have it.
 * @typedef {Object} TrialLive
 * @property {number} id increasing
 * @property {string} task
 * @property {TrialMode} mode
 * @property {Condition} condition
 * @property {TrialStatus|EndState} status
 * @property {boolean} started scoring has begun
 * @property {number} time_s
 * @property {number} coverage_pct
 * @property {number} excess_pct
 * @property {number|null} path_rms_mm null for fills
 * @property {number} contact_losses
 * @property {Score} score
 * @property {CoverageMask} mask
 */

/**
 * The console's name for how a trial is driven.
 * @typedef {"touch"|"joystick"|"autonomous"} TrialMode
 */

/**
 * A trial's record, as saved to ``tasks.results_dir``.
 * @typedef {Object} TrialRecord
 * @property {string} task
 * @property {TrialMode} mode
 * @property {Condition} condition
 * @property {boolean} finished
 * @property {EndState} end_reason
 * @property {Object} parameters driver, seed, target force, task speed, swab, grid, placement, and the condition's settings
 * @property {Score} metrics
 */

/**
 * A trial that has not ended.
 * @typedef {"waiting"|"approach"|"running"|"paused"|"held"} TrialStatus
 */

/**
 * A trial in brief: in every state snapshot, and the head of the ``trial`` object.
 * @typedef {Object} TrialSummary
 * @property {number} id increasing
 * @property {string} task
 * @property {TrialMode} mode
 * @property {Condition} condition
 * @property {TrialStatus|EndState} status
 * @property {boolean} started scoring has begun
 * @property {number} time_s
 * @property {number} coverage_pct
 * @property {number} excess_pct
 * @property {number|null} path_rms_mm null for fills
 * @property {number} contact_losses
 */

/**
 * server -> client, a few times a second while a trial runs and on every change of it.
 * @typedef {Object} TrialUpdate
 * @property {1} version
 * @property {"trial"} type
 * @property {TrialLive|null} trial
 */

/**
 * client -> server, after ``hello``: the codec it decodes (one the hello offers) and whether it acknowledges frames (``ack``), which lets the server fit the stream to its link.
 * @typedef {Object} VideoMsg
 * @property {1} [version]
 * @property {"video"} type
 * @property {"h264"|"jpeg"} codec
 * @property {boolean} [ack]
 */

/**
 * @typedef {Object} VideoView
 * @property {Array<"h264"|"jpeg">} codecs the codecs the server encodes, preferred first
 */

/**
 * Clamp bounds of the tool reference in world metres (paper: 280 x 720 mm).
 * @typedef {Object} WorkspaceConfig
 * @property {number} [x_min_m]
 * @property {number} [x_max_m]
 * @property {number} [y_min_m]
 * @property {number} [y_max_m]
 */

/**
 * @typedef {Object} You
 * @property {string} id
 * @property {"operator"|"spectator"|"viewer"} role spectator: has the token, may take control; viewer: no token, watches only
 * @property {string|null} lease the operator's own copy only: the secret a REST re-arm shows (X-Operator-Lease)
 */
