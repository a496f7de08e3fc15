"""The services one process shares between REST, the dashboard and the CLI."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from app.core.config import Settings
from app.core.paths import SAMPLE_MEDIA_DIR
from app.inference.registry import Registry
from app.pipeline.jobs import JobService
from app.pipeline.registry import Pipelines
from app.pipeline.streams import StreamManager
from app.store.db import Database
from app.store.media import MediaStore

if TYPE_CHECKING:
    from app.pipeline.recording import RecordingService
    from app.systems.diver_following.service import FollowService

log = logging.getLogger(__name__)

SAMPLE_CLIP = SAMPLE_MEDIA_DIR / "rov_sample.mp4"


@dataclass
class Services:
    settings: Settings
    db: Database
    registry: Registry
    pipelines: Pipelines
    media: MediaStore
    jobs: JobService
    streams: StreamManager
    recorders: dict  #: stream id → running Recorder (the table `recordings` owns)
    annotations: object | None = None  #: app.annotation.AnnotationService
    recordings: RecordingService = field(init=False, repr=False)  #: stream recordings (app.pipeline.recording)
    follow: FollowService = field(init=False, repr=False)  #: diver following + its sessions (`/v1/follow`)

    def __post_init__(self) -> None:
        from app.pipeline.recording import RecordingService
        from app.systems.diver_following.service import FollowService

        self.recordings = RecordingService(
            self.streams, self.db, self.settings.data_dir / "recordings", self.media, recorders=self.recorders
        )
        self.follow = FollowService(self.registry)

    @classmethod
    def create(cls, settings: Settings, start_jobs: bool = True) -> Services:
        settings.ensure_dirs()
        db = Database(settings.db_url)
        from app.inference.selection import Selector

        registry = Registry(
            settings.intra_op_threads, settings.user_models_dir, selector=Selector.from_settings(settings)
        )
        pipelines = Pipelines(registry)
        media = MediaStore(db, settings.data_dir, settings.max_upload_bytes)
        jobs = JobService(db, pipelines, settings.data_dir, workers=settings.job_workers)
        jobs.settings = settings  # archive jobs (`"executor": "ray"`) read the Ray address and models folder
        streams = StreamManager(
            db,
            pipelines,
            stall_s=settings.stream_stall_s,
            roots=[settings.data_dir, *settings.media_roots],
            max_failures=settings.stream_max_failures,
        )
        svc = cls(settings, db, registry, pipelines, media, jobs, streams, {})
        from app.annotation.service import AnnotationService

        svc.annotations = AnnotationService(db, settings.data_dir, registry, media)
        if start_jobs:
            jobs.recover()
            streams.restore()
        return svc

    def ensure_sample_media(self) -> str | None:
        """Register the project's sample clip once so a first start has footage; returns its media id."""
        path = self.settings.sample_media or SAMPLE_CLIP
        if not Path(path).is_file():
            log.warning("sample footage %s not found (run `seascope sample-media`)", path)
            return None
        from app.store.files import sha256_file

        digest = sha256_file(Path(path))
        row = self.media.find_by_sha(digest)
        if row is None:
            row = self.media.ingest_file(Path(path))
        return row.id

    def start_recording(self, stream_id: str, overlay: bool = True):  # -> Recorder | None (callers predate it)
        """The stream's running recorder, started if none runs (None: no such stream); see `recordings`."""
        return self.recordings.ensure(stream_id, overlay)

    def stop_recording(self, stream_id: str) -> dict | None:
        """Finish the stream's recording (None: it was not recording); see `recordings`."""
        return self.recordings.stop_if_recording(stream_id)

    def close(self) -> None:
        self.recordings.stop_all()
        self.streams.shutdown()
        self.jobs.shutdown()
        self.db.dispose()
