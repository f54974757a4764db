"""REST endpoints of study mode under ``/api/study`` (the app's token middleware guards them).

The experimenter page (``/static/study.html``) enrols participants, follows a session's
plan, links the console's last trial result to the current step and adds timestamped
annotations (also into the recordings in progress); the NASA-TLX page
(``/static/tlx.html``) posts one questionnaire per condition. The database is ``study.db``
of the app's config, opened at the first request; the handlers are coroutines, so they run
one at a time on the event loop and share its one connection without a lock.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Request
from pydantic import BaseModel, Field

from ..access import Access
from . import recordings
from .db import StudyDB
from .design import plan_order
from .tlx import PAIRS, SUBSCALES, TlxAnswer, TlxError, weights_from_choices

router = APIRouter(prefix="/api/study", tags=["study"])

ID_PATTERN = r"^[A-Za-z0-9_-]{1,40}$"
TEXT_MAX = 2000


class Enrol(BaseModel):
    participant_id: str = Field(pattern=ID_PATTERN, description="opaque id: no names")
    demographics: dict | None = None


class TlxIn(BaseModel):
    condition: str = Field(max_length=8)
    scores: dict[str, float]
    choices: list[str] | None = Field(None, description="15 pairwise choices in tlx.PAIRS order (weighted form)")


class AnnotationIn(BaseModel):
    text: str = Field(min_length=1, max_length=TEXT_MAX)
    trial_id: int | None = None


class TrialLink(BaseModel):
    position: int = Field(ge=0)
    recording: str = Field("", max_length=1000, description="the trial's MCAP file; empty = look it up")


def trial_recording(runtime, task: str, condition: str) -> str:
    """The MCAP file of the runtime's last trial, or '' (none written, or recording off)."""
    live = runtime.trials.describe()["trial"]
    if live is None:
        return ""
    names = [r["name"] for r in runtime.recorder.recordings()]  # newest first
    return recordings.pick(names, runtime.cfg.record.dir, task, condition, live["id"])


async def study_db(request: Request) -> StudyDB:
    """The app's study database (opened once)."""
    state = request.app.state
    if getattr(state, "study_db", None) is None:
        state.study_db = StudyDB(state.runtime.cfg.study.db)
    return state.study_db


async def full_access(request: Request) -> None:
    """Writes need the access token (spectators may read)."""
    if getattr(request.state, "access", None) is not Access.FULL:
        raise HTTPException(403, "study writes need the access token")


DB = Annotated[StudyDB, Depends(study_db)]


def _session(db: StudyDB, session_id: int) -> dict:
    session = db.session(session_id)
    if session is None:
        raise HTTPException(404, f"no session {session_id}")
    return session


@router.get("")
async def overview(request: Request, db: DB) -> dict:
    """Every session with its participant and how many plan steps are done."""
    sessions = []
    for s in db.sessions():
        steps = db.progress(s["id"])
        sessions.append(s | {"steps": len(steps), "done": sum(st["trial_id"] is not None for st in steps)})
    study = request.app.state.runtime.cfg.study
    return {
        "sessions": sessions,
        "subscales": list(SUBSCALES),
        "pairs": [list(p) for p in PAIRS],
        "tlx_step": study.tlx_step,
        "conditions": list(study.conditions),
    }


@router.post("/participants", dependencies=[Depends(full_access)])
async def enrol(body: Enrol, request: Request, db: DB) -> dict:
    """Enrol a participant and start their session with the counterbalanced plan."""
    study = request.app.state.runtime.cfg.study
    if body.participant_id in db.participants():
        raise HTTPException(409, f"participant {body.participant_id} exists")
    db.add_participant(body.participant_id, body.demographics)
    plan = plan_order(len(db.sessions()), study.conditions, study.tasks, study.design, study.seed)
    session_id = db.start_session(body.participant_id, plan, study.design, study.seed)
    return await session_detail(session_id, db)


@router.get("/sessions/{session_id}")
async def session_detail(session_id: int, db: DB) -> dict:
    """A session: its plan with progress, TLX answers and annotations."""
    return {
        "session": _session(db, session_id),
        "progress": db.progress(session_id),
        "tlx": db.tlx(session_id),
        "annotations": db.annotations(session_id),
    }


@router.post("/sessions/{session_id}/tlx", dependencies=[Depends(full_access)])
async def submit_tlx(session_id: int, body: TlxIn, db: DB) -> dict:
    """Store a NASA-TLX for one condition of the session (raw, and weighted if choices are given)."""
    _session(db, session_id)
    if body.condition not in {c for c, _ in db.plan(session_id)}:
        raise HTTPException(422, f"condition {body.condition} is not in this session's plan")
    try:
        weights = None if body.choices is None else weights_from_choices(body.choices)
        answer = TlxAnswer(body.scores, weights)
    except TlxError as exc:
        raise HTTPException(422, str(exc)) from None
    db.add_tlx(session_id, body.condition, answer)
    return next(r for r in db.tlx(session_id) if r["condition"] == body.condition)


@router.post("/sessions/{session_id}/annotations", dependencies=[Depends(full_access)])
async def annotate(session_id: int, body: AnnotationIn, request: Request, db: DB) -> dict:
    """A timestamped note (e.g. a high-load event), optionally tied to a trial; also written into
    every recording in progress (``in_recording`` says whether one was)."""
    _session(db, session_id)
    note = db.add_annotation(session_id, body.text, trial_id=body.trial_id)
    participant = db.session(session_id)["participant_id"]
    recorded = request.app.state.runtime.recorder.annotate(body.text, source=f"study:{participant}")
    return note | {"in_recording": recorded}


@router.post("/sessions/{session_id}/trials", dependencies=[Depends(full_access)])
async def link_trial(session_id: int, body: TrialLink, request: Request, db: DB) -> dict:
    """Record the console's last trial result as the plan step ``position``."""
    _session(db, session_id)
    plan = db.plan(session_id)
    if body.position >= len(plan):
        raise HTTPException(422, f"the plan has {len(plan)} steps")
    runtime = request.app.state.runtime
    trials = runtime.trials
    result = trials.last_result
    if result is None:
        raise HTTPException(409, "no trial has ended yet")
    condition, task = plan[body.position]
    if (result["condition"], result["task"]) != (condition, task):
        raise HTTPException(
            409,
            f"the last trial was {result['condition']} x {result['task']},"
            f" step {body.position} plans {condition} x {task}",
        )
    trial_id = db.add_trial(
        session_id,
        condition,
        task,
        result["finished"],
        result["metrics"],
        position=body.position,
        result_file=trials.last_file or "",
        recording=body.recording or trial_recording(runtime, task, condition),
    )
    return {"trial_id": trial_id, "progress": db.progress(session_id)}
