"""The runtime's recording hook and the MCAP writer thread behind it.

The hot paths (the 1 kHz loop at snapshot rate, the frame loop, the input path) only offer
a small tuple to a bounded queue, and only while a recording is open; a full queue drops
the item and counts it, it never blocks. The writer thread, the only one touching files,
turns the tuples into JSON messages, writes them to every open recording (a trial's own
file and a requested session file may be open together), and closes the chunk and flushes
every ``record.flush_period_s``: a killed server loses at most that much.
"""

from __future__ import annotations

import base64
import json
import logging
import queue
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np
from mcap.writer import CompressionType, Writer

from ..config import RecordConfig
from ..tasks.events import TrialEvent
from .schemas import CHANNELS, IMAGE_TOPICS, schema_bytes

log = logging.getLogger("touchteleop.record")

COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
EVENT_FIELDS = ("mode", "phase", "contact", "safety", "consent", "operator")  # a change of any is an /events entry
EVENT_CAUSES = {"safety": "safety_cause", "consent": "consent_cause"}  # the state's why, said in the entry
LOG_INFO, LOG_WARNING, LOG_ERROR = 2, 3, 4
NS_PER_S = 1_000_000_000


class RecordError(Exception):
    """A recording command that cannot be carried out now; ``code`` is machine-readable."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class _File:
    """One open recording: its MCAP writer, channel ids and message counts."""

    name: str
    fh: IO[bytes]
    writer: Writer
    channels: dict[str, int]
    counts: dict[str, int] = field(default_factory=dict)
    video_started: bool = False  # an H.264 channel starts at a keyframe

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        seq = self.counts.get(topic, 0)
        self.writer.add_message(self.channels[topic], log_time_ns, data, log_time_ns, seq)
        self.counts[topic] = seq + 1


def _stamp(ns: int) -> dict:
    return {"sec": ns // NS_PER_S, "nsec": ns % NS_PER_S}


def quaternion_xyzw(rot: np.ndarray) -> list[float]:
    """Unit quaternion (x, y, z, w) of a 3x3 rotation matrix (Shepperd's method)."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        v = [0.0, 0.0, 0.0]
        v[i], v[j], v[k] = 0.25 * s, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
        q = (*v, (m[k, j] - m[j, k]) / s)
    return [round(float(x), 6) for x in q]


class Snapshot(Protocol):
    """What the recorder reads of the runtime's state snapshot (``runtime.snapshot.StateSnapshot``)."""

    trial: dict | None
    q_rad: np.ndarray
    dq_rad_s: np.ndarray
    tip_rot: np.ndarray
    has_rot: bool

    def copy(self) -> Snapshot: ...

    def to_wire(self) -> dict: ...


class Recorder:
    """Records trials (automatically) and sessions (on request) as MCAP files in ``record.dir``."""

    def __init__(self, cfg: RecordConfig, joint_names: list[str], image_size_px: tuple[int, int],
                 view: dict | None = None, camera_frame: str = "camera") -> None:
        self.cfg = cfg
        self.view = view or {}  # what replay needs to draw the overlays as they were: camera, surface, tasks
        self.pixels = image_size_px
        self.record_trials = cfg.trials
        self.dir = Path(cfg.dir)
        self.joint_names = joint_names
        self.camera_frame = camera_frame
        self.dropped = 0
        self._queue: queue.SimpleQueue[tuple] = queue.SimpleQueue()
        self._lock = threading.RLock()  # taken only to open and close recordings
        self._open: set[str] = set()  # names opened (as the callers see them)
        self._session: str | None = None
        self._trial_id: int | None = None
        self._trial_file: str | None = None
        self._frames = 0
        self._video_gap = False  # a video frame was dropped: every file waits for the next keyframe
        self.opened = 0  # recordings opened so far (a new one wants a keyframe)
        self._thread: threading.Thread | None = None

    # ----- hot paths: cheap, never block ---------------------------------------------------
    def _offer(self, item: tuple) -> None:
        if self._queue.qsize() >= self.cfg.queue_size:
            self.dropped += 1
            return
        self._queue.put(item)

    def _offer_snapshot(self, snap: Snapshot, trial_live: dict | None) -> None:
        """The snapshot is the runtime's ring slot, refilled a second later: the queue gets a copy."""
        if self._queue.qsize() >= self.cfg.queue_size:
            self.dropped += 1
            return
        self._queue.put(("snap", time.time_ns(), snap.copy(), trial_live))

    def on_snapshot(self, snap: Snapshot, trial_live: dict | None = None, events: Iterable[TrialEvent] = ()) -> None:
        """A state snapshot (200 Hz), with the trial slot's events since the last one.

        A trial that started gets its own file (with ``record.trials``) before the snapshot is
        recorded; each event is logged on ``/events`` after it, and an ended trial's file is
        closed then. ``trial_live`` is the trial as the page gets it (score and swept-area mask),
        recorded on ``/trial/metrics`` whenever the snapshot's trial summary changes."""
        for event in events:
            if event.kind == "started" and self.record_trials:
                if self._trial_file is not None:  # its end was never seen: close it
                    self._end(self._trial_file)
                self._trial_id, self._trial_file = event.trial_id, self._begin(event.label)
        if self._open:
            self._offer_snapshot(snap, trial_live)
        for event in events:
            if self._open:
                self._queue.put(("trial", time.time_ns(), event))  # rare: never dropped
            if event.kind == "ended" and self._trial_file is not None and event.trial_id == self._trial_id:
                self._end(self._trial_file)
                self._trial_file = None

    @property
    def recording(self) -> bool:
        return bool(self._open)

    def on_frame(self, frame_id: int, frame: Any, t_sim_s: float) -> None:
        """An encoded frame (``video.encoder.EncodedFrame``) in the recorded codec (others are ignored).

        JPEG: every ``record.image_every``-th one. H.264: every one (a delta needs all before it);
        one dropped on a full queue makes every file wait for the next keyframe."""
        if not self._open or frame.codec != self.cfg.video_codec:
            return
        if frame.codec == "h264":
            if self._queue.qsize() >= self.cfg.queue_size:
                self.dropped += 1
                self._video_gap = True
                return
            gap, self._video_gap = self._video_gap, False
            self._queue.put(("video", time.time_ns(), frame_id, frame.data, frame.key, t_sim_s, gap))
            return
        if not self.cfg.image_every:
            return
        self._frames += 1
        if self._frames % self.cfg.image_every == 0:
            self._offer(("frame", time.time_ns(), frame_id, frame.data, t_sim_s))

    def on_pointer(self, client_id: str, msg: Any, result: Any) -> None:
        """A pointer event as the runtime took it, with the mapping outcome (None: not mapped)."""
        if self._open:
            self._offer(("pointer", time.time_ns(), client_id, msg, result))

    def on_stick(self, client_id: str, msg: Any) -> None:
        if self._open:
            self._offer(("stick", time.time_ns(), client_id, msg))

    # ----- commands (web layer) -------------------------------------------------------------
    def annotate(self, text: str, source: str = "experimenter", t_sim_s: float | None = None) -> bool:
        """A timestamped note (e.g. "high-load event") into every open recording's ``/events``, at
        ``t_sim_s`` (default: the last recorded snapshot's sim time); False if nothing is being
        recorded. Never dropped: notes are rare."""
        if not self._open:
            return False
        self._queue.put(("note", time.time_ns(), text, source, t_sim_s))
        return True

    @property
    def session(self) -> str | None:
        """The file name of the requested recording in progress, if any."""
        return self._session

    def start_session(self) -> str:
        """Start recording the session; returns the file name."""
        with self._lock:
            if self._session is not None:
                raise RecordError("recording", f"already recording to {self._session}")
            self._session = self._begin("session")
            return self._session

    def stop_session(self) -> str:
        """Stop the requested recording; returns its file name (finished by the writer thread)."""
        with self._lock:
            if self._session is None:
                raise RecordError("not_recording", "no session recording is running")
            name, self._session = self._session, None
        self._end(name)
        return name

    def recordings(self) -> list[dict]:
        """Every recording in ``record.dir``, newest first, with its size and whether it is open."""
        with self._lock:
            open_now = set(self._open)
        files = sorted(self.dir.glob("*.mcap"), key=lambda p: p.stat().st_mtime, reverse=True)
        listed = [{"name": p.name, "size_bytes": p.stat().st_size, "modified": p.stat().st_mtime,
                   "recording": p.name in open_now} for p in files]
        on_disk = {p.name for p in files}
        # A recording begun a moment ago whose file the writer thread has not created yet.
        starting = [{"name": n, "size_bytes": 0, "modified": time.time(), "recording": True}
                    for n in sorted(open_now - on_disk, reverse=True)]
        return starting + listed

    def close(self) -> None:
        """Finish every open recording and stop the writer thread."""
        with self._lock:
            self._open.clear()
            self._session = self._trial_file = None
            thread, self._thread = self._thread, None
        if thread is not None:
            self._queue.put(("stop",))
            thread.join(timeout=5)

    def _begin(self, label: str) -> str:
        name = f"{datetime.now().strftime('%Y%m%d-%H%M%S-%f')[:-3]}_{label}.mcap"
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
                self._thread.start()
            self._open.add(name)
            self.opened += 1
            self._queue.put(("open", time.time_ns(), name))
        return name

    def _end(self, name: str) -> None:
        with self._lock:
            self._open.discard(name)
            self._queue.put(("close", time.time_ns(), name))

    # ----- the writer thread ------------------------------------------------------------------
    def _run(self) -> None:
        files: dict[str, _File] = {}
        last: dict[str, Any] = {}
        next_flush = time.monotonic() + self.cfg.flush_period_s
        while True:
            try:
                item = self._queue.get(timeout=max(0.0, next_flush - time.monotonic()))
            except queue.Empty:
                item = None
            if item is not None and item[0] == "stop":
                for f in files.values():
                    self._finish(f)
                return
            if item is not None:
                try:
                    self._handle(item, files, last)
                except (OSError, ValueError, TypeError) as exc:
                    log.error("recording: %s item failed: %s", item[0], exc)
            if time.monotonic() >= next_flush:
                for f in files.values():
                    f.writer.flush()
                next_flush = time.monotonic() + self.cfg.flush_period_s

    def _handle(self, item: tuple, files: dict[str, _File], last: dict[str, Any]) -> None:
        kind, t_ns = item[0], item[1]
        if kind == "open":
            try:
                f = self._create(item[2])
            except OSError as exc:
                log.error("cannot record to %s: %s", self.dir / item[2], exc)
                with self._lock:
                    self._open.discard(item[2])
                    if self._session == item[2]:
                        self._session = None
                return
            files[f.name] = f
            state = ", ".join(f"{k}={last[k]}" for k in EVENT_FIELDS if k in last)
            self._emit([f], "/events", t_ns, self._event(t_ns, "record", f"recording {f.name} ({state})", None, None))
        elif kind == "close":
            f = files.pop(item[2], None)
            if f is not None:
                self._finish(f)
        elif not files:
            return
        elif kind == "snap":
            self._snapshot(list(files.values()), t_ns, *item[2:], last)
        elif kind == "frame":
            _, _, frame_id, jpeg, t_sim_s = item
            self._emit(files.values(), "/camera/image", t_ns, {
                "timestamp": _stamp(t_ns), "frame_id": self.camera_frame, "format": "jpeg",
                "data": base64.b64encode(jpeg).decode(), "t_sim_s": t_sim_s, "frame": frame_id})
        elif kind == "video":
            self._video(list(files.values()), t_ns, *item[2:])
        elif kind == "pointer":
            self._pointer(list(files.values()), t_ns, *item[2:])
        elif kind == "note":
            _, _, text, source, t_sim_s = item
            t_sim_s = last.get("t_sim_s") if t_sim_s is None else t_sim_s
            self._emit(files.values(), "/events", t_ns, self._event(t_ns, "annotation", text, None, source, t_sim_s))
        elif kind == "trial":
            event: TrialEvent = item[2]
            before = None if event.before is None else str(event.before)
            self._emit(files.values(), "/events", t_ns, self._event(t_ns, "trial", event.message, before,
                                                                    str(event.status), event.t_s))
        elif kind == "stick":
            _, _, client_id, msg = item
            self._emit(files.values(), "/input/raw", t_ns, {
                "timestamp": _stamp(t_ns), "kind": "stick", "client": client_id, "x": msg.x, "y": msg.y,
                "seq": msg.seq})

    def _create(self, name: str) -> _File:
        self.dir.mkdir(parents=True, exist_ok=True)
        fh = open(self.dir / name, "wb")
        writer = Writer(fh, chunk_size=self.cfg.chunk_size_bytes, compression=COMPRESSION[self.cfg.compression],
                        enable_data_crcs=True)  # CRCs of the chunks, the summary and the whole data section
        writer.start(profile="", library="touchteleop")
        channels = {}
        camera = IMAGE_TOPICS[self.cfg.video_codec]
        for topic, (schema_name, schema) in CHANNELS.items():
            if topic in IMAGE_TOPICS.values() and topic != camera:
                continue
            sid = writer.register_schema(schema_name, "jsonschema", schema_bytes(schema))
            channels[topic] = writer.register_channel(topic, "json", sid)
        writer.add_metadata("touchteleop", {"name": name, "joints": ",".join(self.joint_names),
                                            "view": json.dumps(self.view, separators=(",", ":"))})
        writer.flush()
        log.info("recording to %s", self.dir / name)
        return _File(name, fh, writer, channels)

    def _finish(self, f: _File) -> None:
        f.writer.add_metadata("summary", {"dropped": str(self.dropped),
                                          **{topic: str(n) for topic, n in f.counts.items()}})
        f.writer.finish()
        f.fh.close()
        log.info("recording %s finished: %d messages", f.name, sum(f.counts.values()))

    @staticmethod
    def _emit(files, topic: str, t_ns: int, message: dict) -> None:
        data = json.dumps(message, separators=(",", ":")).encode()
        for f in files:
            f.write(topic, t_ns, data)

    @staticmethod
    def _event(t_ns: int, kind: str, text: str, before: Any, after: Any, t_sim_s: float | None = None,
               level: int = LOG_INFO) -> dict:
        return {"timestamp": _stamp(t_ns), "level": level, "message": text, "name": "touchteleop", "file": "",
                "line": 0, "kind": kind, "before": before, "after": after, "t_sim_s": t_sim_s}

    def _snapshot(self, files: list[_File], t_ns: int, typed: Snapshot, trial_live: dict | None,
                  last: dict[str, Any]) -> None:
        snap, q, dq = typed.to_wire(), typed.q_rad, typed.dq_rad_s
        tip_rot = typed.tip_rot if typed.has_rot else None
        stamp, t_sim = _stamp(t_ns), snap["t"]
        emit = self._emit
        # No arm measures joint acceleration: it is the backward difference of the recorded velocities.
        t_prev, dq_prev = last.get("joint_velocity", (t_sim, dq))
        ddq = (dq - dq_prev) / (t_sim - t_prev) if t_sim > t_prev else np.zeros_like(dq)
        last["joint_velocity"] = (t_sim, dq)
        tau = snap["tau"] or [0.0] * len(q)
        emit(files, "/joint_state", t_ns, {"timestamp": stamp, "t_sim_s": t_sim, "joints": [
            {"name": n, "position": round(float(p), 6), "velocity": round(float(v), 6),
             "acceleration": round(float(a), 4), "effort": e}
            for n, p, v, a, e in zip(self.joint_names, q, dq, ddq, tau)]})
        x, y, z = snap["ee"]
        orientation = quaternion_xyzw(tip_rot) if tip_rot is not None else [0.0, 0.0, 0.0, 1.0]
        emit(files, "/tool/pose", t_ns, {
            "timestamp": stamp, "frame_id": "world", "t_sim_s": t_sim,
            "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": dict(zip("xyzw", orientation))}})
        w = snap["wrench"]
        emit(files, "/tool/wrench", t_ns, {
            "timestamp": stamp, "t_sim_s": t_sim, "frame_id": "tool", "force": dict(zip("xyz", w[:3])),
            "torque": dict(zip("xyz", w[3:])), "normal_force_n": snap["normal_force"],
            "target_force_n": snap["target_force"], "sim_contact_force_n": snap["sim_contact_force"]})
        values = {k: snap.get(k) for k in ("mode", "phase", "safety", "contact", "operator", "seq", "rtf",
                                           "k_est", "tilt_deg", "ref", "target", "gains")}
        emit(files, "/state", t_ns, {"timestamp": stamp, "t_sim_s": t_sim,
                                     "pairs": [{"key": k, "value": v if isinstance(v, str) else json.dumps(v)}
                                               for k, v in values.items()]})
        for key in EVENT_FIELDS:
            if key in last and last[key] != snap[key]:
                level = LOG_ERROR if key == "safety" and snap[key] == "estop" else LOG_INFO
                why = f": {snap[EVENT_CAUSES[key]]}" if key in EVENT_CAUSES else ""
                emit(files, "/events", t_ns, self._event(t_ns, key, f"{key}: {last[key]} -> {snap[key]}{why}",
                                                         last[key], snap[key], t_sim, level))
            last[key] = snap[key]
        last["t_sim_s"] = t_sim
        trial = snap.get("trial")
        if trial is not None and trial is not last.get("trial"):  # the slot publishes a new summary object
            emit(files, "/trial/metrics", t_ns, {"timestamp": stamp, "t_sim_s": t_sim, **(trial_live or trial)})
        last["trial"] = trial

    def _video(self, files: list[_File], t_ns: int, frame_id: int, data: bytes, key: bool, t_sim_s: float,
               gap: bool) -> None:
        """One H.264 access unit into every file whose stream has started (at a keyframe)."""
        message = None
        for f in files:
            if gap:
                f.video_started = False
            if not (f.video_started or key):
                continue
            f.video_started = True
            if message is None:
                message = json.dumps({
                    "timestamp": _stamp(t_ns), "frame_id": self.camera_frame, "format": "h264",
                    "data": base64.b64encode(data).decode(), "t_sim_s": t_sim_s, "frame": frame_id, "key": key},
                    separators=(",", ":")).encode()
            f.write(IMAGE_TOPICS["h264"], t_ns, message)

    def _pointer(self, files: list[_File], t_ns: int, client_id: str, msg: Any, result: Any) -> None:
        stamp = _stamp(t_ns)
        self._emit(files, "/input/raw", t_ns, {
            "timestamp": stamp, "kind": "pointer", "client": client_id, "pointer_id": msg.id, "phase": msg.event,
            "u": msg.u, "v": msg.v, "pixel": [msg.u * self.pixels[0], msg.v * self.pixels[1]], "seq": msg.seq,
            "t_client_ms": msg.t_client_ms})
        if result is not None:
            self._emit(files, "/input/mapped", t_ns, {
                "timestamp": stamp, "seq": msg.seq, "accepted": bool(result.accepted), "reason": result.reason,
                "point_xy_m": [round(float(v), 5) for v in result.point_xy_m]})
