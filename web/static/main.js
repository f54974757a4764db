// The console page: live view, overlays, touch input and the HUD.

import { Camera } from "./camera.js";
import { Connection } from "./connection.js";
import { PointerInput } from "./input.js";
import { StickControl } from "./joystick.js";
import { Overlay } from "./overlay.js";
import { Reach } from "./reach.js";
import { ReplayPlayer } from "./replay.js";
import { SessionUi, clientKey } from "./session.js";
import { PresenceNotices } from "./presence.js";
import { BarStatus } from "./status.js";
import { TaskLayer, TaskPanel } from "./tasks.js";
import { H264View, chooseCodec } from "./video.js";

const $ = (id) => document.getElementById(id);
const view = $("view");
const frameCanvas = $("frame");
const frameCtx = frameCanvas.getContext("2d");
const overlay = new Overlay($("overlay"));
const reach = new Reach();
const status = new BarStatus();

let config = null; // what the view shows: the live config, or a recording's view in replay
let liveConfig = null;
let pendingFrame = null; // latest undecoded frame: decoding never queues
let decoding = false;
let lastSeq = 0;
const frameTimes = [];
const VIDEO_STALE_MS = 1500; // no frame for this long: say the picture is old
let lastFrameAt = 0;
let toastTimer = null;
// The server's reasons for refusing a touch (touchteleop.mapping), in the page's words.
const NOT_CALIBRATED = "The camera is not calibrated: open /calibrate";
const REFUSED = {
  "farther than d_max from the tool": "Touch closer to the tool, inside the dashed circle",
  "not holding the tool: bring the finger to it": "Bring the finger to the tool to pick it up",
  far: "Touch closer to the tool, or drag the finger onto it",
};

function fitView() {
  if (!config) return;
  const stage = $("stage").getBoundingClientRect();
  const aspect = config.camera.width / config.camera.height;
  let w = stage.width;
  let h = w / aspect;
  if (h > stage.height) {
    h = stage.height;
    w = h * aspect;
  }
  view.style.width = `${w}px`;
  view.style.height = `${h}px`;
  document.documentElement.style.setProperty("--view-aspect", String(aspect));
  overlay.resize(w, h);
}

function setConfig(cfg) {
  config = cfg;
  frameCanvas.width = cfg.camera.width;
  frameCanvas.height = cfg.camera.height;
  const camera = cfg.camera.calibrated === false ? null : new Camera(cfg.camera); // uncalibrated: no overlays
  overlay.setConfig(cfg, camera);
  reach.setConfig(cfg, camera);
  $("inspector-link").hidden = !cfg.inspector;
  if (cfg.inspector) $("inspector-link").href = cfg.inspector.url;
  fitView();
}

function showToast(text) {
  const t = $("toast");
  t.textContent = text;
  t.classList.add("show");
  clearTimeout(toastTimer);
  toastTimer = setTimeout(() => t.classList.remove("show"), 1800);
}

function setStatus(status) {
  const el = $("conn");
  el.textContent = status;
  el.className = `pill ${status === "connected" ? "pill-ok" : "pill-wait"}`;
  view.dataset.connection = status;
}

function drawFrame(bitmap) {
  frameCtx.drawImage(bitmap, 0, 0, frameCanvas.width, frameCanvas.height);
}

let video = { codec: "jpeg", reason: "" };
let helloAt = 0;
const h264 = new H264View({
  paint: (frame) => {
    if (!replay.active) drawFrame(frame);
  },
  onShown: (header) => {
    conn.send({ type: "ack", id: header.id }); // painted: the server's window counts the decoder too
    if (!view.dataset.firstH264Ms) view.dataset.firstH264Ms = Math.round(performance.now() - helloAt);
    if (replay.active) showLive(header.state); // the recording takes the view, never the live bar
    else onFrameShown(header);
  },
  onBroken: () => askForVideo(),
});

function askForVideo() {
  h264.reset();
  // Configured now, so the decoder is up when the first keyframe comes (it names the same codec).
  if (video.codec === "h264") h264.configure(video.probe);
  conn.send({ type: "video", codec: video.codec, ack: true });
}

async function startVideo(cfg) {
  video = await chooseCodec(cfg.video?.codecs, cfg.camera.width, cfg.camera.height);
  const el = $("codec");
  el.textContent = video.codec === "h264" ? "H.264" : "JPEG";
  el.title = video.reason;
  el.className = `pill ${video.codec === "h264" ? "" : "pill-wait"}`;
  view.dataset.codec = video.codec;
  view.dataset.codecReason = video.reason;
  if (video.codec === "jpeg" && cfg.video?.codecs?.includes("h264")) showToast(`JPEG video: ${video.reason}`);
  askForVideo();
}

/** The view and the task panel's HUD: the live robot, or in replay the recorded one. */
function showScene(state) {
  overlay.setState(state);
  panel.setState(state);
}

/** The bar: always the live robot, in replay too. */
function showLive(state) {
  session.showFault(state.fault ?? null);
  reach.setTool(state.ee);
  status.show(state, session.estop);
  presence.show(state);
}

/** Ask a yes/no question in the page; resolves true for yes. */
function askConfirm(text, yes) {
  const dialog = $("confirm");
  $("confirm-text").textContent = text;
  $("confirm-yes").textContent = yes;
  return new Promise((resolve) => {
    const answer = (ok) => {
      dialog.close();
      resolve(ok);
    };
    $("confirm-yes").onclick = () => answer(true);
    $("confirm-no").onclick = () => answer(false);
    dialog.oncancel = () => resolve(false);
    dialog.showModal();
  });
}

async function decodeLoop() {
  decoding = true;
  while (pendingFrame) {
    const { header, blob } = pendingFrame;
    pendingFrame = null;
    try {
      const bitmap = await createImageBitmap(blob);
      if (replay.active) {
        bitmap.close();
        continue;
      }
      drawFrame(bitmap);
      bitmap.close();
    } catch {
      continue;
    }
    onFrameShown(header);
  }
  decoding = false;
}

function countFrame() {
  const now = performance.now();
  lastFrameAt = now;
  $("no-video").hidden = true;
  frameTimes.push(now);
  while (frameTimes.length && now - frameTimes[0] > 1000) frameTimes.shift();
  $("fps").textContent = `${frameTimes.length} fps`;
}

function onFrameShown(header) {
  if (!view.dataset.firstFrameMs) view.dataset.firstFrameMs = Math.round(performance.now() - helloAt);
  countFrame();
  view.dataset.frameId = header.id;
  view.dataset.framesShown = Number(view.dataset.framesShown || 0) + 1;
  showScene(header.state);
  showLive(header.state);
  if (header.seq > lastSeq) {
    lastSeq = header.seq;
    const ms = input.latencyFor(header.seq);
    if (ms !== null) $("latency").textContent = `${Math.round(ms)} ms`;
  }
}

const conn = new Connection({
  query: { client: clientKey() },
  onStatus: setStatus,
  onHello: (msg) => {
    helloAt = performance.now();
    delete view.dataset.firstFrameMs;
    delete view.dataset.firstH264Ms;
    liveConfig = msg.config;
    status.setConfig(msg.config);
    presence.setConfig(msg.config);
    startVideo(msg.config);
    if (!replay.active) setConfig(msg.config);
    session.startHeartbeat(msg.config.safety.heartbeat_period_s);
    stick.setConfig(msg.config.joystick);
    const query = new URLSearchParams(location.search);
    if (!replay.active && !query.has("replay")) panel.load().catch((err) => console.warn("could not load the tasks:", err));
    if (query.has("replay")) {
      replay.open(query.get("replay")); // a link to a recording (the study page has them): once
      query.delete("replay");
      history.replaceState(null, "", `${location.pathname}${query.size ? `?${query}` : ""}`);
    }
  },
  onFrame: (header, payload) => {
    if (header.type === "video") {
      if (video.codec === "h264") h264.push(header, payload);
      return;
    }
    conn.send({ type: "ack", id: header.id }); // JPEG: decoding keeps only the newest, so ack on arrival
    if (replay.active) {
      showLive(header.state); // the recording takes the view, never the live status bar
      return;
    }
    pendingFrame = { header, blob: new Blob([payload], { type: "image/jpeg" }) };
    if (!decoding) decodeLoop();
  },
  onMessage: (msg) => {
    if (msg.type === "session") {
      session.update(msg);
      panel.render(); // the trial's commands are the operator's
    } else if (msg.type === "trial" && !replay.active) panel.setTrial(msg.trial);
    else if (msg.type === "result" && !replay.active) panel.showResult(msg);
    else if (msg.type === "input" && !msg.accepted) showToast(REFUSED[msg.reason] ?? msg.reason);
    else if (msg.type === "error") {
      if (msg.code === "not_operator") showToast("Take control to drive");
      else if (msg.code === "estop_active") showToast("Emergency stop: re-arm first");
      else if (msg.code === "control_held") showToast(msg.message);
      else if (msg.code === "trial_autonomous") showToast("Autonomous run: pause or abort it to drive");
      else if (msg.code === "not_calibrated") showToast(NOT_CALIBRATED);
      console.warn("server refused a message:", msg.code, msg.message);
    }
  },
});

const session = new SessionUi((msg) => conn.send(msg));
const presence = new PresenceNotices(session);

const taskLayer = new TaskLayer(overlay);
overlay.addLayer(taskLayer);
const panel = new TaskPanel({ layer: taskLayer, session, toast: showToast });

// A stroke may take control only where the server would accept it: a touch out of reach takes
// nothing and starts nothing, and a drag from there picks the tool up only when it reaches it.
function claimStroke(first) {
  if (session.isOperator) return true;
  if (session.operator !== null || session.role === "viewer") {
    if (first) showToast(session.role === "viewer" ? "This page may only watch" : "Someone else has control");
    return false;
  }
  if (config?.camera?.calibrated === false) { // nothing maps: say why, before taking anything
    if (first) showToast(NOT_CALIBRATED);
    return false;
  }
  if (!reach.holding) {
    if (first) showToast(REFUSED.far);
    return false;
  }
  return session.claimForTouch();
}

const input = new PointerInput(view, {
  allowed: () => !replay.active && panel.condition !== "joystick",
  claim: (uv, first) => claimStroke(first),
  send: (msg) => conn.send(msg),
  onFinger: (uv, event) => {
    if (event === "down") reach.begin();
    overlay.setFinger(uv, uv === null || reach.check(uv));
  },
});

const stick = new StickControl({
  send: (msg) => conn.send(msg),
  canDrive: () => session.claimForTouch(),
  enabled: () => !replay.active && panel.condition === "joystick",
  nextSeq: () => (input.seq += 1),
  base: $("vstick"),
  knob: $("vstick-knob"),
});

let replayShownT = -Infinity;
const replay = new ReplayPlayer({
  toast: showToast,
  // Opening a replay releases control: not in the middle of the operator's own trial.
  blocker: () => (session.isOperator && panel.running ? "Finish or abort the trial before a replay" : null),
  confirm: async () => !session.isOperator || askConfirm(
    "A replay releases your control: the robot holds the tool where it is, then lifts it off the surface. "
    + "Take control again when you are back.", "Release control and replay"),
  enter: (timeline) => {
    if (session.isOperator) {
      session.send({ type: "control", action: "release" });
      showToast("Control released for the replay");
    }
    document.body.dataset.replay = timeline.name;
    $("result-card").hidden = true;
    setConfig({ ...liveConfig, ...timeline.view });
    replayShownT = -Infinity;
    overlay.resetTrace(() => replay.t);
  },
  show: (bitmap, frame, index) => {
    if (frame.t < replayShownT) overlay.resetTrace();
    replayShownT = frame.t;
    if (bitmap) drawFrame(bitmap);
    countFrame();
    view.dataset.replayFrame = index;
    overlay.setFinger(frame.finger);
    showScene(frame.state);
  },
  trial: (trial) => panel.showReplay(trial, replay.tl.view.tasks ?? panel.tasks),
  exit: () => {
    delete document.body.dataset.replay;
    delete view.dataset.replayFrame;
    overlay.setFinger(null);
    overlay.resetTrace(() => performance.now() / 1000);
    if (liveConfig) setConfig(liveConfig);
    if (video.codec === "h264") askForVideo(); // back to live from a fresh keyframe
    panel.load().catch((err) => console.warn("could not load the tasks:", err));
  },
});

setInterval(() => {
  const stale = lastFrameAt > 0 && !replay.active && performance.now() - lastFrameAt > VIDEO_STALE_MS;
  $("no-video").hidden = !stale;
  view.dataset.video = stale ? "stale" : "live";
}, VIDEO_STALE_MS / 3);

// The notices under the bar take the room they need; the view gives it up.
new ResizeObserver(() => {
  document.documentElement.style.setProperty("--notices-h", `${$("notices").offsetHeight}px`);
  fitView();
}).observe($("notices"));
window.addEventListener("resize", fitView);
window.addEventListener("orientationchange", fitView);
