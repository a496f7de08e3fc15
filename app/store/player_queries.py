"""The player's queries: where a media item's per-frame results live (its newest recording, its
newest finished job). Plain values out, so callers never hold a session or a row."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import select

from app.store.db import Database, JobRow, RecordingRow


@dataclass(frozen=True)
class RecordingRef:
    id: str
    folder: str


@dataclass(frozen=True)
class JobRef:
    id: str
    pipeline: str


def latest_recording(db: Database, media_id: str) -> RecordingRef | None:
    """The newest recording saved as `media_id`, or None."""
    with db.session() as s:
        rec = s.scalars(
            select(RecordingRow).where(RecordingRow.media_id == media_id).order_by(RecordingRow.created_at.desc())
        ).first()
        return None if rec is None else RecordingRef(rec.id, rec.folder)


def latest_done_job(db: Database, media_id: str) -> JobRef | None:
    """The most recently finished (status `done`) job on `media_id`, or None."""
    with db.session() as s:
        job = s.scalars(
            select(JobRow)
            .where(JobRow.media_id == media_id, JobRow.status == "done")
            .order_by(JobRow.finished_at.desc())
        ).first()
        return None if job is None else JobRef(job.id, job.pipeline)
