"""The follow and recording services on their own (no HTTP): sessions (create / step / delete, the
bounded least-recently-used table, unknown ids, concurrent steps), the stateless servo, detector
choice, and the recording table + saved-recording lookups (issue #20 item 4)."""

from __future__ import annotations

import json
import threading
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import numpy as np
import pytest

from app.inference.base import ParamError
from app.inference.card import ModelCard, OutputSpec
from app.inference.registry import Registry
from app.pipeline.core import FrameResult
from app.pipeline.recording import (
    AlreadyRecording,
    NoSuchRecordingFile,
    NotRecording,
    RecordingFileNotWritten,
    RecordingNotFound,
    RecordingService,
    StreamNotFound,
)
from app.pipeline.streams import Processed
from app.store.db import Database, RecordingRow
from app.systems.diver_following.service import (
    MAX_SESSIONS,
    DetectorUnavailable,
    FollowService,
    SessionNotFound,
    step_payload,
)


def _flipper_frames(n=18):
    """A 1.5 Hz flicker patch (MDPM's flipper cue) on a noisy grey field: the follow-pipeline test's frames."""
    from test_follow_pipeline import _frames

    return _frames(n)


class _Det:
    def __init__(self) -> None:
        self.calls: list[dict] = []

    def predict(self, image: np.ndarray, **params: object) -> dict:
        self.calls.append(params)
        return {
            "boxes": [
                {"label": "robot", "score": 0.99, "box": [0.0, 0.0, 20.0, 20.0]},
                {"label": "diver", "score": 0.7, "box": [100.0, 30.0, 20.0, 40.0]},
            ]
        }


def _card(mid: str, score: float) -> ModelCard:
    return ModelCard(
        id=mid,
        name=mid,
        task="detect",
        kind="classical",
        params={"score_threshold": 0.5},
        metrics={"validation": {"split": "test", "metric": "diver F1", "score": score}},
        outputs=[OutputSpec(name="boxes", kind="boxes", dtype="json")],
    )


def _registry() -> tuple[Registry, _Det]:
    reg, det = Registry(builtin=False), _Det()
    reg.register(_card("det-a", 0.4), lambda: det)
    reg.register(_card("det-b", 0.9), lambda: det)

    def broken():
        raise RuntimeError("weights missing")

    reg.register(_card("det-broken", 0.1), broken)
    return reg, det


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


# -- sessions -----------------------------------------------------------------------------------


def test_mdpm_session_create_step_delete():
    svc = FollowService(Registry(builtin=False))
    sess = svc.create_session("mdpm", {"fps": 10})
    assert sess.detector == "mdpm" and svc.session_ids() == [sess.id] and len(sess.id) == 12
    results = [svc.step_session(sess.id, f.image, f.timestamp) for f in _flipper_frames()]
    assert [r.index for r in results] == list(range(18)) and sess.frames == 18
    last = step_payload(results[-1])
    assert set(last) == {"frame_index", "timestamp", "outputs", "timings_ms"}
    assert last["frame_index"] == 17 and last["timestamp"] == pytest.approx(1.7)
    assert last["outputs"]["detected"] is True and last["outputs"]["state"] == "tracking"
    assert last["outputs"]["box"] == [90.0, 60.0, 30.0, 30.0]
    assert all(v == round(v, 2) for v in last["timings_ms"].values())
    json.dumps(last)  # JSON-safe
    svc.delete_session(sess.id)
    assert len(svc) == 0
    with pytest.raises(SessionNotFound, match=f"no follow session '{sess.id}'"):
        svc.step_session(sess.id, next(_flipper_frames(1)).image)
    with pytest.raises(SessionNotFound):
        svc.delete_session(sess.id)


def test_unknown_session_id():
    svc = FollowService(Registry(builtin=False))
    for call in (
        lambda: svc.session("nope"),
        lambda: svc.delete_session("nope"),
        lambda: svc.step_session("nope", np.zeros((8, 8, 3), np.uint8), 0.0),
    ):
        with pytest.raises(SessionNotFound) as info:
            call()
        assert str(info.value) == "no follow session 'nope'" and info.value.sid == "nope"


def test_detector_session_resolves_best_and_follows_the_diver_box():
    reg, det = _registry()
    svc = FollowService(reg)
    sess = svc.create_session("best", servo={"lost_after": 3})
    assert sess.detector == "det-b"  # best validation score in the cards
    res = sess.step(np.zeros((120, 160, 3), np.uint8), 0.0)
    assert res.outputs["detector"] == {"id": "det-b", "chosen": res.outputs["detector"]["chosen"]}
    assert res.outputs["follow"]["target"]["label"] == "diver"  # the robot box scores higher
    assert res.outputs["yaw"] > 0 and res.outputs["state"] == "tracking"
    assert svc.create_session("det-a").detector == "det-a"
    with pytest.raises(ParamError, match="not a registered model"):
        svc.create_session("yolo")
    with pytest.raises(ParamError):
        svc.create_session("mdpm", servo={"yaw_gain": 1})
    assert len(svc) == 2  # failed creates leave no session behind


def test_default_frame_time_is_seconds_since_the_session_started():
    clock = _Clock()
    svc = FollowService(Registry(builtin=False), clock=clock)
    sess = svc.create_session("mdpm")
    clock.t += 2.5
    assert sess.elapsed() == pytest.approx(2.5)
    res = svc.step_session(sess.id, next(_flipper_frames(1)).image)
    assert res.timestamp == pytest.approx(2.5)
    assert svc.step_session(sess.id, next(_flipper_frames(1)).image, timestamp=9.0).timestamp == 9.0


def test_session_table_is_bounded_least_recently_used_dropped():
    svc = FollowService(Registry(builtin=False), max_sessions=3)
    a, b, c = (svc.create_session("mdpm").id for _ in range(3))
    svc.session(a)  # a is now the most recently used
    d = svc.create_session("mdpm").id
    assert svc.session_ids() == [c, a, d]
    with pytest.raises(SessionNotFound):
        svc.session(b)
    svc.step_session(c, np.zeros((32, 32, 3), np.uint8), 0.0)  # a step counts as use too
    e = svc.create_session("mdpm").id
    assert svc.session_ids() == [d, c, e]
    with pytest.raises(ValueError):
        FollowService(Registry(builtin=False), max_sessions=0)


def test_default_limit_is_sixteen_sessions():
    svc = FollowService(Registry(builtin=False))
    ids = [svc.create_session("mdpm").id for _ in range(MAX_SESSIONS + 1)]
    assert MAX_SESSIONS == 16 and len(svc) == 16 and svc.session_ids() == ids[1:]


def test_concurrent_steps_and_creates_are_safe():
    svc = FollowService(Registry(builtin=False), max_sessions=4)
    sess = svc.create_session("mdpm", {"fps": 10})
    frames = list(_flipper_frames(16))
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda f: svc.step_session(sess.id, f.image, f.timestamp).index, frames))
        created = list(pool.map(lambda _: svc.create_session("mdpm").id, range(12)))
    assert sorted(got) == list(range(16)) and sess.frames == 16  # no index twice, none lost
    assert len(svc) == 4 and set(svc.session_ids()) <= set(created)


# -- stateless servo + detector --------------------------------------------------------------------


def test_stateless_command_round_trip():
    svc = FollowService(Registry(builtin=False))
    ctrl = svc.controller({})
    out = svc.command(ctrl, {"label": "diver", "score": 0.9, "box": [500, 200, 60, 80]}, 640, 480, None)
    assert out["yaw"] > 0 and out["state"] == "tracking" and isinstance(out["controller"], dict)
    nxt = svc.command(svc.controller({"lost_after": 1}, out["controller"]), None, 640, 480, None)
    assert nxt["state"] == "lost" and nxt["search"] == "yaw-right"
    with pytest.raises(ParamError):
        svc.controller({"nope": 1})


def test_follow_picks_the_diver_among_the_boxes():
    svc = FollowService(Registry(builtin=False))
    boxes = _Det().predict(np.zeros((1, 1, 3), np.uint8))["boxes"]
    out = svc.follow(svc.controller({}), boxes, 160, 120, 0.0)
    assert out["target"]["label"] == "diver" and out["state"] == "tracking"
    assert svc.follow(svc.controller({}), [boxes[0]], 160, 120, 0.0)["state"] != "tracking"  # robots are not followed


def test_detector_choice_params_and_unavailable():
    reg, det = _registry()
    svc = FollowService(reg)
    best = svc.detector()
    assert best.choice.id == "det-b" and best.choice.chosen.startswith("best") and best.params == {}
    pinned = svc.detector("det-a", score_threshold=0.25)
    assert pinned.choice.chosen == "pinned" and pinned.params == {"score_threshold": 0.25}
    assert [b["label"] for b in pinned.boxes(np.zeros((4, 4, 3), np.uint8))] == ["robot", "diver"]
    assert det.calls[-1] == {"score_threshold": 0.25}
    with pytest.raises(ParamError, match="mode"):
        svc.detector("det-a", mode="multi")  # the card has no DDD mode
    with pytest.raises(ParamError):
        svc.detector("nope")
    with pytest.raises(DetectorUnavailable, match="weights missing"):
        svc.detector("det-broken")


# -- recordings --------------------------------------------------------------------------------------


class _Stream:
    def __init__(self, sid: str) -> None:
        self.id, self.url, self.pipeline = sid, f"test://{sid}", "band"
        self.source = SimpleNamespace(fps_in=10.0)
        self.subscribers: list = []

    def subscribe(self, fn):
        self.subscribers.append(fn)
        return lambda: self.subscribers.remove(fn)

    def push(self, seq: int) -> None:
        img = np.full((48, 64, 3), 10 * seq, np.uint8)
        res = FrameResult(index=seq, timestamp=seq / 10, outputs={}, specs={}, timings_ms={"band": 1.23456})
        p = Processed(
            seq=seq,
            raw=img,
            display=None,
            display_name=None,
            result=res,
            data={"band": float(seq), "nested": {"a": seq}},
            received=0.0,
            done=0.005,
        )
        for fn in list(self.subscribers):
            fn(p)


@pytest.fixture
def recordings(tmp_path):
    streams = {"s1": _Stream("s1")}
    db = Database(f"sqlite:///{tmp_path / 'rec.db'}")
    svc = RecordingService(SimpleNamespace(get=streams.get), db, tmp_path / "recordings")  # type: ignore[arg-type]
    yield svc, streams["s1"]
    svc.stop_all()
    db.dispose()


def test_recording_start_stop_and_lookups(recordings):
    svc, stream = recordings
    assert svc.active("s1") is None and not svc.is_recording("s1")
    rec = svc.start("s1", overlay=False)
    assert svc.recorders == {"s1": rec} and svc.active("s1") == {"id": rec.id, "frames": 0}
    with pytest.raises(AlreadyRecording, match=f"stream 's1' is already recording \\({rec.id}\\)") as info:
        svc.start("s1")
    assert info.value.status == 409 and svc.ensure("s1") is rec  # ensure returns the running one
    assert svc.recording(rec.id).status == "recording"
    with pytest.raises(RecordingFileNotWritten, match=r"results.csv is not written yet \(status recording\)"):
        svc.file(rec.id, "results.csv")
    for seq in range(1, 6):
        stream.push(seq)
    out = svc.stop("s1")
    assert out["id"] == rec.id and out["frames"] == 5 and out["media_id"] is None and not stream.subscribers
    assert svc.active("s1") is None and svc.recorders == {}
    row = svc.recording(rec.id)
    assert row.status == "done" and row.frames == 5 and [r.id for r in svc.recordings()] == [rec.id]
    path, media = svc.file(rec.id, "sidecar.json")
    assert media == "application/json" and json.loads(path.read_text())["frames"] == 5
    path, media = svc.file(rec.id, "results.csv")
    assert media == "text/csv" and path.read_text().splitlines()[0] == "frame_index,t,seq,latency_ms,band,nested.a"
    assert svc.file(rec.id, "recording.mp4")[1] == "video/mp4"


def test_recording_errors(recordings):
    svc, _ = recordings
    cases = [
        (lambda: svc.start("nope"), StreamNotFound, 404, "stream 'nope' not found"),
        (lambda: svc.stop("s1"), NotRecording, 409, "stream 's1' is not recording"),
        (lambda: svc.recording("r0"), RecordingNotFound, 404, "recording 'r0' not found"),
        (lambda: svc.file("r0", "x.txt"), NoSuchRecordingFile, 404, "no file 'x.txt'"),
        (lambda: svc.file("r0", "sidecar.json"), RecordingNotFound, 404, "recording 'r0' not found"),
    ]
    for call, kind, status, message in cases:
        with pytest.raises(kind) as info:
            call()
        assert info.value.status == status and str(info.value) == message
    assert svc.ensure("nope") is None and svc.stop_if_recording("s1") is None


def test_concurrent_starts_make_one_recorder(recordings):
    svc, _ = recordings
    results: list = []
    barrier = threading.Barrier(4)

    def start():
        barrier.wait()
        try:
            results.append(svc.start("s1", overlay=False).id)
        except AlreadyRecording as exc:
            results.append(("busy", exc.recording_id))

    threads = [threading.Thread(target=start) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    started = [r for r in results if isinstance(r, str)]
    assert len(started) == 1 and all(r == ("busy", started[0]) for r in results if not isinstance(r, str))
    with svc.db.session() as s:
        assert s.query(RecordingRow).count() == 1
