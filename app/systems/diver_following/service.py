"""Diver following as a service: what `/v1/follow/*` runs, with no HTTP in it.

- `detector(...)`: the detector of a request (`detector.py`: "best" = the `divers` pipeline's
  model, or a pinned detect model id) with the params its card knows (`mode`, `score_threshold`).
- `controller(params, state)` + `command(...)` / `follow(...)`: the stateless servo — the caller keeps
  the `controller` state and sends it back next time.
- Sessions: `create_session` builds a stateful follow-detect → follow-servo run (MDPM needs the
  frame sequence) and keeps it in a bounded, thread-safe table (at most `max_sessions`, 16: the
  least recently used is dropped); `session(id)` / `step_session` / `delete_session` use it. A frame
  of one session runs under that session's lock, so concurrent steps of a session are serialised
  and frame indices never repeat.

Errors are domain exceptions: `ParamError` (bad params or detector), `SessionNotFound` and
`DetectorUnavailable`; the REST layer maps them to its problem+json codes (422, 404, 503).
"""

from __future__ import annotations

import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.frames import Frame
from app.inference.base import ParamError
from app.pipeline.core import FrameResult, PipelineRun, PipelineSpec, StageSpec
from app.pipeline.outputs import jsonable
from app.systems.diver_following.detector import DetectorChoice, detector_params, resolve_detector
from app.systems.diver_following.servo import (
    ServoConfig,
    ServoController,
    controller_state,
    load_controller_state,
    pick_target,
)
from app.systems.diver_following.stage import FollowDetectStage, FollowServoStage

#: at most this many server-side sessions; creating one more drops the least recently used
MAX_SESSIONS = 16


class FollowError(Exception):
    """A follow request the service cannot serve (base of the domain errors below)."""


class SessionNotFound(FollowError):
    """No session with that id (never created, deleted, or dropped as the least recently used)."""

    def __init__(self, sid: str) -> None:
        self.sid = sid
        super().__init__(f"no follow session {sid!r}")


class DetectorUnavailable(FollowError):
    """The detector model is registered but cannot be loaded now."""


@dataclass(frozen=True)
class FollowDetector:
    """A resolved detector: the loaded model, how it was chosen and the predict params."""

    model: Any
    choice: DetectorChoice
    params: dict[str, Any]

    def predict(self, image: np.ndarray) -> dict[str, Any]:
        return self.model.predict(image, **self.params)

    def boxes(self, image: np.ndarray) -> list[dict[str, Any]]:
        return self.predict(image)["boxes"]


class FollowSession:
    """One server-side following run (detector + servo state) and its frame counter."""

    def __init__(self, sid: str, run: PipelineRun, detector: str, clock: Callable[[], float]) -> None:
        self.id = sid
        self.run = run
        self.detector = detector  #: mdpm or the detector's registry id ("best" resolved)
        self.frames = 0  #: frames stepped so far (the next frame's index)
        self._clock = clock
        self.t0 = clock()
        self._lock = threading.Lock()

    def elapsed(self) -> float:
        """Seconds since the session started (the default frame time)."""
        return self._clock() - self.t0

    def step(self, image: np.ndarray, timestamp: float, fps: float | None = None) -> FrameResult:
        with self._lock:
            frame = Frame(image, index=self.frames, timestamp=timestamp, source_id=self.id, fps=float(fps or 0.0))
            self.frames += 1
            return self.run.process(frame)


def step_payload(res: FrameResult) -> dict[str, Any]:
    """A session step as JSON-safe data: frame_index, timestamp, outputs, timings_ms (rounded)."""
    return {
        "frame_index": res.index,
        "timestamp": res.timestamp,
        "outputs": jsonable(res.outputs),
        "timings_ms": {k: round(v, 2) for k, v in res.timings_ms.items()},
    }


class FollowService:
    def __init__(
        self, registry: Any, max_sessions: int = MAX_SESSIONS, clock: Callable[[], float] = time.monotonic
    ) -> None:
        if max_sessions < 1:
            raise ValueError("max_sessions must be >= 1")
        self.registry = registry
        self.max_sessions = max_sessions
        self._clock = clock
        self._sessions: OrderedDict[str, FollowSession] = OrderedDict()
        self._lock = threading.Lock()

    # -- stateless: detector + servo ------------------------------------------------------------

    def detector(
        self, detector: str = "best", mode: str | None = None, score_threshold: float | None = None
    ) -> FollowDetector:
        """The detector `detector` names ("best" or a detect model id), loaded, with the params it knows.

        ParamError: not a detector, or a param its card does not know; DetectorUnavailable: it
        cannot be loaded."""
        choice = resolve_detector(self.registry, detector)
        given = {k: v for k, v in (("mode", mode), ("score_threshold", score_threshold)) if v is not None}
        kw = detector_params(self.registry.card(choice.id), given, set(given))
        try:
            model = self.registry.get(choice.id)
        except RuntimeError as exc:
            raise DetectorUnavailable(str(exc)) from None
        return FollowDetector(model, choice, kw)

    @staticmethod
    def controller(params: dict[str, Any], state: dict[str, Any] | None = None) -> ServoController:
        """A servo controller with `params`, resumed from `state` (a previous `controller`); ParamError."""
        try:
            return load_controller_state(ServoController(ServoConfig.from_params(params)), state)
        except ValueError as exc:
            raise ParamError(str(exc)) from None

    @staticmethod
    def command(
        ctrl: ServoController, target: dict[str, Any] | None, width: int, height: int, timestamp: float | None
    ) -> dict[str, Any]:
        """One servo step for `target` (None = nothing detected) + the new `controller` state."""
        out = ctrl.step(target, width, height, t=timestamp)
        out["controller"] = controller_state(ctrl)
        return out

    def follow(
        self, ctrl: ServoController, boxes: list[dict[str, Any]], width: int, height: int, timestamp: float | None
    ) -> dict[str, Any]:
        """The target among `boxes` (the controller's label; diver boxes only) → servo command."""
        return self.command(ctrl, pick_target(boxes, ctrl.cfg.label), width, height, timestamp)

    # -- server-side sessions ----------------------------------------------------------------------

    def create_session(
        self, detector: str = "mdpm", detect: dict[str, Any] | None = None, servo: dict[str, Any] | None = None
    ) -> FollowSession:
        """A new session (ParamError for bad params); drops the least recently used over the limit."""
        spec = PipelineSpec(
            id="follow-session",
            name="follow session",
            stateful=True,
            stages=[
                StageSpec(model="follow-detect", name="detect", params={**(detect or {}), "detector": detector}),
                StageSpec(model="follow-servo", name="servo", params=dict(servo or {})),
            ],
        )
        stage = FollowDetectStage(spec.stages[0], self.registry)
        run = PipelineRun(spec, [stage, FollowServoStage(spec.stages[1])])
        resolved = stage.choice.id if stage.choice is not None else detector
        sess = FollowSession(uuid.uuid4().hex[:12], run, resolved, self._clock)
        with self._lock:
            self._sessions[sess.id] = sess
            while len(self._sessions) > self.max_sessions:
                self._sessions.popitem(last=False)
        return sess

    def session(self, sid: str) -> FollowSession:
        """The session `sid` (now the most recently used); SessionNotFound."""
        with self._lock:
            sess = self._sessions.get(sid)
            if sess is not None:
                self._sessions.move_to_end(sid)
        if sess is None:
            raise SessionNotFound(sid)
        return sess

    def step_session(
        self, sid: str, image: np.ndarray, timestamp: float | None = None, fps: float | None = None
    ) -> FrameResult:
        """The next frame of session `sid` (default time: seconds since it started); SessionNotFound."""
        sess = self.session(sid)
        return sess.step(image, sess.elapsed() if timestamp is None else timestamp, fps)

    def delete_session(self, sid: str) -> None:
        with self._lock:
            if self._sessions.pop(sid, None) is None:
                raise SessionNotFound(sid)

    def session_ids(self) -> list[str]:
        """Ids of the live sessions, least recently used first."""
        with self._lock:
            return list(self._sessions)

    def __len__(self) -> int:
        with self._lock:
            return len(self._sessions)
