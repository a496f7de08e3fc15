"""Stream sources are allow-listed (network URLs, devices, files under the data dir / media roots),
and a file that is not a video ends `failed` after N tries instead of retrying forever."""

from __future__ import annotations

import time

import pytest

from app.media.errors import MediaError
from app.pipeline.sources import check_source


def _post(client, url):
    return client.post("/v1/streams", json={"url": url, "pipeline": "gw-clahe"})


@pytest.mark.parametrize(
    "url",
    [
        "/etc/passwd",
        "file:///etc/hostname",
        "/etc",
        "relative/clip.mp4",
        "gopher://x",
        "/dev/sda",
        "v4l2:///dev/mem",
        "javascript:alert(1)",
        "",
    ],
)
def test_disallowed_sources_are_422_problems_with_a_reason(client, url):
    r = _post(client, url)
    assert r.status_code == 422, r.text
    body = r.json()
    assert r.headers["content-type"].startswith("application/problem+json")
    assert "refused" in body["detail"] or "unsupported" in body["detail"] or body.get("errors")
    assert client.get("/v1/streams").json()["count"] == 0


def test_a_path_escaping_the_data_dir_is_refused_even_through_dotdot_or_a_symlink(client, settings, tmp_path, clip):
    inside = settings.data_dir / "media"
    (inside / "link.mp4").symlink_to(clip)  # clip lives outside the data dir
    for url in [str(inside / "link.mp4"), str(inside / ".." / ".." / clip.name)]:
        r = _post(client, url)
        assert r.status_code == 422 and "data dir" in r.json()["detail"], r.text
        assert str(tmp_path) not in r.json()["detail"]  # no server paths in the reason


def test_files_under_the_data_dir_and_media_roots_are_allowed(tmp_path, clip):
    roots = [tmp_path / "data", clip.parent]
    assert check_source(str(clip), roots) == str(clip.resolve())
    assert check_source(f"file://{clip}", roots) == str(clip.resolve())
    with pytest.raises(MediaError, match="data dir"):
        check_source(str(clip), [tmp_path / "data"])
    with pytest.raises(MediaError, match="no such file"):
        check_source(str(clip.parent / "missing.mp4"), roots)


@pytest.mark.parametrize(
    "url, expected",
    [
        ("rtsp://cam/stream", "rtsp://cam/stream"),
        ("udp://0.0.0.0:5600", "udp://0.0.0.0:5600"),
        ("http://10.0.0.2:8080/mjpeg", "http://10.0.0.2:8080/mjpeg"),
        ("/dev/video2", "/dev/video2"),
        ("v4l2:///dev/video0", "v4l2:///dev/video0"),
        ("1", "/dev/video1"),
        ("srt://h:9000", "srt://h:9000"),
    ],
)
def test_network_urls_devices_and_camera_indices_pass(url, expected):
    assert check_source(url, []) == expected


def test_configured_media_root_is_accepted_over_rest(tmp_path, clip):
    from fastapi.testclient import TestClient

    from app.core.config import Settings
    from app.main import create_app

    s = Settings(data_dir=tmp_path / "d", dashboard=False, intra_op_threads=1, media_roots=[clip.parent])
    with TestClient(create_app(s)) as c:
        r = _post(c, str(clip))
        assert r.status_code == 201, r.text
        assert c.delete(f"/v1/streams/{r.json()['id']}").status_code == 204


def test_a_file_that_is_not_a_video_ends_failed_after_n_tries(tmp_path):
    from fastapi.testclient import TestClient

    from app.core.config import Settings
    from app.main import create_app

    s = Settings(data_dir=tmp_path / "d", dashboard=False, intra_op_threads=1, stream_max_failures=2)
    bogus = s.data_dir / "media" / "notes.mp4"
    with TestClient(create_app(s)) as c:
        bogus.write_bytes(b"this is not a video\n" * 50)
        r = _post(c, str(bogus))
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        deadline = time.time() + 15
        while time.time() < deadline and c.get(f"/v1/streams/{sid}").json()["state"] != "failed":
            time.sleep(0.1)
        st = c.get(f"/v1/streams/{sid}").json()
        assert st["state"] == "failed", st
        assert "2 failed tries" in st["last_error"] and st["reconnects"] == 1
        time.sleep(1.0)  # it stays failed: no more tries
        assert c.get(f"/v1/streams/{sid}").json()["reconnects"] == 1
        from app.store.db import StreamRow

        with c.app.state.services.db.session() as ses:
            assert ses.get(StreamRow, sid).active is False  # not restarted with the server
