"""The study database: SQLite through the standard library, WAL mode, a versioned schema.

Tables: ``participants`` (an opaque id, optional demographics as JSON), ``sessions`` (one
sitting of a participant, with the design and seed its plan came from), ``plan`` (the
planned order of condition x task), ``trials`` (condition, task, times, metrics as JSON,
the result file and the recording path, either may be empty), ``tlx`` (the six subscales,
raw and optional weighted score, one per session and condition), ``signals`` (imported
physiological features, long format: one row per participant, condition, time, feature)
and ``annotations`` (timestamped notes of the experimenter). Rows made by ``study
simulate`` carry ``synthetic = 1``. ``PRAGMA user_version`` holds the schema version.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Self

from .tlx import SUBSCALES, TlxAnswer

SCHEMA_VERSION = 1

SCHEMA = """
CREATE TABLE participants (
  id TEXT PRIMARY KEY,
  demographics TEXT,
  synthetic INTEGER NOT NULL DEFAULT 0,
  created_at REAL NOT NULL
);
CREATE TABLE sessions (
  id INTEGER PRIMARY KEY,
  participant_id TEXT NOT NULL REFERENCES participants(id),
  design TEXT NOT NULL,
  seed INTEGER,
  started_at REAL NOT NULL,
  ended_at REAL,
  synthetic INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE plan (
  session_id INTEGER NOT NULL REFERENCES sessions(id),
  position INTEGER NOT NULL,
  condition TEXT NOT NULL,
  task TEXT NOT NULL,
  PRIMARY KEY (session_id, position)
);
CREATE TABLE trials (
  id INTEGER PRIMARY KEY,
  session_id INTEGER NOT NULL REFERENCES sessions(id),
  position INTEGER,
  condition TEXT NOT NULL,
  task TEXT NOT NULL,
  started_at REAL,
  ended_at REAL,
  finished INTEGER NOT NULL,
  metrics TEXT NOT NULL,
  result_file TEXT NOT NULL DEFAULT '',
  recording TEXT NOT NULL DEFAULT '',
  synthetic INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE tlx (
  id INTEGER PRIMARY KEY,
  session_id INTEGER NOT NULL REFERENCES sessions(id),
  condition TEXT NOT NULL,
  mental REAL NOT NULL, physical REAL NOT NULL, temporal REAL NOT NULL,
  performance REAL NOT NULL, effort REAL NOT NULL, frustration REAL NOT NULL,
  raw REAL NOT NULL,
  weights TEXT,
  weighted REAL,
  submitted_at REAL NOT NULL,
  synthetic INTEGER NOT NULL DEFAULT 0,
  UNIQUE (session_id, condition)
);
CREATE TABLE signals (
  participant_id TEXT NOT NULL REFERENCES participants(id),
  condition TEXT NOT NULL,
  t_s REAL NOT NULL,
  feature TEXT NOT NULL,
  value REAL NOT NULL,
  source TEXT NOT NULL DEFAULT '',
  synthetic INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX signals_by_participant ON signals (participant_id, feature);
CREATE TABLE annotations (
  id INTEGER PRIMARY KEY,
  session_id INTEGER NOT NULL REFERENCES sessions(id),
  at REAL NOT NULL,
  text TEXT NOT NULL,
  trial_id INTEGER REFERENCES trials(id)
);
"""


class StudyDBError(Exception):
    """A database that is not a study database of a version this code reads."""


@dataclass(frozen=True)
class TrialRow:
    """One trial as the analysis reads it."""

    participant_id: str
    condition: str
    task: str
    finished: bool
    metrics: dict
    synthetic: bool


class StudyDB:
    """A study database file; opens (and creates) it, WAL mode, foreign keys on."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.conn = sqlite3.connect(self.path, check_same_thread=False)
        self.conn.row_factory = sqlite3.Row
        self.conn.execute("PRAGMA journal_mode=WAL")
        self.conn.execute("PRAGMA foreign_keys=ON")
        version = self.conn.execute("PRAGMA user_version").fetchone()[0]
        if version == 0:
            with self.conn:
                self.conn.executescript(SCHEMA)
                self.conn.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
        elif version != SCHEMA_VERSION:
            self.conn.close()
            raise StudyDBError(f"{path}: schema version {version}, this code reads {SCHEMA_VERSION}")

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ----- participants and sessions -----------------------------------------------------
    def add_participant(
        self, participant_id: str, demographics: dict | None = None, synthetic: bool = False
    ) -> None:
        with self.conn:
            self.conn.execute(
                "INSERT INTO participants VALUES (?, ?, ?, ?)",
                (
                    participant_id,
                    None if demographics is None else json.dumps(demographics),
                    int(synthetic),
                    time.time(),
                ),
            )

    def participants(self) -> list[str]:
        return [r[0] for r in self.conn.execute("SELECT id FROM participants ORDER BY rowid")]

    def start_session(
        self,
        participant_id: str,
        plan: Sequence[tuple[str, str]],
        design: str,
        seed: int | None,
        synthetic: bool = False,
    ) -> int:
        """A new session with its planned (condition, task) order; returns its id."""
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO sessions (participant_id, design, seed, started_at, synthetic) VALUES (?, ?, ?, ?, ?)",
                (participant_id, design, seed, time.time(), int(synthetic)),
            )
            session_id = int(cur.lastrowid)
            self.conn.executemany(
                "INSERT INTO plan VALUES (?, ?, ?, ?)",
                [(session_id, i, c, t) for i, (c, t) in enumerate(plan)],
            )
        return session_id

    def end_session(self, session_id: int) -> None:
        with self.conn:
            self.conn.execute("UPDATE sessions SET ended_at = ? WHERE id = ?", (time.time(), session_id))

    def sessions(self) -> list[dict]:
        return [dict(r) for r in self.conn.execute("SELECT * FROM sessions ORDER BY id")]

    def session(self, session_id: int) -> dict | None:
        row = self.conn.execute("SELECT * FROM sessions WHERE id = ?", (session_id,)).fetchone()
        return None if row is None else dict(row)

    def plan(self, session_id: int) -> list[tuple[str, str]]:
        rows = self.conn.execute(
            "SELECT condition, task FROM plan WHERE session_id = ? ORDER BY position", (session_id,)
        )
        return [(r[0], r[1]) for r in rows]

    def progress(self, session_id: int) -> list[dict]:
        """The plan with, per step, the trial done for it (if any) and whether its TLX is in."""
        trials = {
            r["position"]: dict(r)
            for r in self.conn.execute(
                "SELECT id, position, finished, metrics, recording FROM trials WHERE session_id = ?",
                (session_id,),
            )
        }
        rated = {
            r[0] for r in self.conn.execute("SELECT condition FROM tlx WHERE session_id = ?", (session_id,))
        }
        steps = []
        for i, (condition, task) in enumerate(self.plan(session_id)):
            trial = trials.get(i)
            steps.append(
                {
                    "position": i,
                    "condition": condition,
                    "task": task,
                    "trial_id": None if trial is None else trial["id"],
                    "finished": None if trial is None else bool(trial["finished"]),
                    "recording": "" if trial is None else trial["recording"],
                    "tlx_done": condition in rated,
                }
            )
        return steps

    # ----- trials --------------------------------------------------------------------------
    def add_trial(
        self,
        session_id: int,
        condition: str,
        task: str,
        finished: bool,
        metrics: dict,
        *,
        position: int | None = None,
        started_at: float | None = None,
        ended_at: float | None = None,
        result_file: str = "",
        recording: str = "",
        synthetic: bool = False,
    ) -> int:
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO trials (session_id, position, condition, task, started_at, ended_at, finished, metrics,"
                " result_file, recording, synthetic) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    session_id,
                    position,
                    condition,
                    task,
                    started_at,
                    ended_at,
                    int(finished),
                    json.dumps(metrics),
                    result_file,
                    recording,
                    int(synthetic),
                ),
            )
        return int(cur.lastrowid)

    def set_recording(self, trial_id: int, recording: str) -> None:
        with self.conn:
            self.conn.execute("UPDATE trials SET recording = ? WHERE id = ?", (recording, trial_id))

    def trials(self) -> list[TrialRow]:
        rows = self.conn.execute(
            "SELECT s.participant_id, t.condition, t.task, t.finished, t.metrics, t.synthetic"
            " FROM trials t JOIN sessions s ON s.id = t.session_id ORDER BY t.id"
        )
        return [TrialRow(r[0], r[1], r[2], bool(r[3]), json.loads(r[4]), bool(r[5])) for r in rows]

    # ----- NASA-TLX ------------------------------------------------------------------------
    def add_tlx(self, session_id: int, condition: str, answer: TlxAnswer, synthetic: bool = False) -> int:
        """Store one questionnaire (a second one for the same condition replaces the first)."""
        values = [answer.scores[k] for k in SUBSCALES]
        weights = None if answer.weights is None else json.dumps(answer.weights)
        with self.conn:
            cur = self.conn.execute(
                "INSERT OR REPLACE INTO tlx (session_id, condition, mental, physical, temporal, performance, effort,"
                " frustration, raw, weights, weighted, submitted_at, synthetic)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    session_id,
                    condition,
                    *values,
                    answer.raw,
                    weights,
                    answer.weighted,
                    time.time(),
                    int(synthetic),
                ),
            )
        return int(cur.lastrowid)

    def tlx(self, session_id: int | None = None) -> list[dict]:
        """TLX rows with the participant id; all sessions, or one."""
        sql = "SELECT s.participant_id, x.* FROM tlx x JOIN sessions s ON s.id = x.session_id"
        args: tuple = ()
        if session_id is not None:
            sql, args = sql + " WHERE x.session_id = ?", (session_id,)
        rows = [dict(r) for r in self.conn.execute(sql + " ORDER BY x.id", args)]
        for r in rows:
            r["weights"] = None if r["weights"] is None else json.loads(r["weights"])
        return rows

    # ----- signals -------------------------------------------------------------------------
    def add_signals(
        self, rows: Iterable[tuple[str, str, float, str, float]], source: str = "", synthetic: bool = False
    ) -> int:
        """Rows of (participant, condition, t_s, feature, value); returns how many were stored."""
        data = [(*r, source, int(synthetic)) for r in rows]
        with self.conn:
            self.conn.executemany("INSERT INTO signals VALUES (?, ?, ?, ?, ?, ?, ?)", data)
        return len(data)

    def signals(self) -> list[tuple[str, str, float, str, float]]:
        rows = self.conn.execute(
            "SELECT participant_id, condition, t_s, feature, value FROM signals ORDER BY rowid"
        )
        return [tuple(r) for r in rows]

    # ----- annotations ---------------------------------------------------------------------
    def add_annotation(
        self, session_id: int, text: str, at: float | None = None, trial_id: int | None = None
    ) -> dict:
        at = time.time() if at is None else at
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO annotations (session_id, at, text, trial_id) VALUES (?, ?, ?, ?)",
                (session_id, at, text, trial_id),
            )
        return {
            "id": int(cur.lastrowid),
            "session_id": session_id,
            "at": at,
            "text": text,
            "trial_id": trial_id,
        }

    def annotations(self, session_id: int) -> list[dict]:
        rows = self.conn.execute("SELECT * FROM annotations WHERE session_id = ? ORDER BY at", (session_id,))
        return [dict(r) for r in rows]
