import os

import av
import numpy as np
import pytest

from app.frames import Frame
from app.media import MediaError, VideoWriter, open_media, resolve_codec, write_video


def gradient(w, h, shift=0):
    y, x = np.mgrid[0:h, 0:w]
    return np.dstack([(x * 3 + shift) % 256, (y * 3) % 256, np.full_like(x, 128)]).astype(np.uint8)


def test_resolve_codec():
    assert resolve_codec("h264") in ("libx264", "mpeg4")
    assert resolve_codec("mjpeg") == "mjpeg"
    with pytest.raises(MediaError):
        resolve_codec("definitely-not-a-codec")


def test_write_and_read_back(tmp_path):
    p = tmp_path / "out.mp4"
    frames = [gradient(160, 96, 5 * i) for i in range(20)]
    with VideoWriter(p, fps=12.5, crf=18) as w:
        for f in frames:
            w.write(f)
        tmp = w.temp_path
        assert tmp is not None and tmp.parent == tmp_path
        assert tmp.name.startswith("out.mp4.tmp-") and tmp.suffix == ".mp4"
        assert not p.exists()  # nothing at the destination until close
    assert p.exists() and not tmp.exists()
    assert sorted(os.listdir(tmp_path)) == ["out.mp4"]
    with open_media(p) as src:
        assert src.info.codec == ("h264" if resolve_codec("h264") == "libx264" else "mpeg4")
        assert len(src) == 20 and src.info.fps == pytest.approx(12.5)
        for i in (0, 7, 19):
            assert np.abs(src.read(i).astype(int) - frames[i]).mean() < 4


def test_exception_in_with_block_leaves_nothing(tmp_path):
    p = tmp_path / "boom.mp4"
    with pytest.raises(RuntimeError):
        with VideoWriter(p, fps=10) as w:
            for i in range(5):
                w.write(gradient(64, 48, i))
            raise RuntimeError("pipeline failed")
    assert os.listdir(tmp_path) == []


def test_exception_keeps_previous_file(tmp_path):
    p = tmp_path / "keep.mp4"
    write_video(p, [gradient(64, 48)] * 3, fps=10)
    before = p.read_bytes()
    with pytest.raises(ValueError):
        with VideoWriter(p, fps=10) as w:
            w.write(gradient(64, 48))
            w.write(np.zeros((48, 64), np.uint8))  # invalid frame
    assert p.read_bytes() == before
    assert os.listdir(tmp_path) == ["keep.mp4"]


def test_no_frames(tmp_path):
    with pytest.raises(MediaError) as ei:
        with VideoWriter(tmp_path / "none.mp4", fps=10):
            pass
    assert ei.value.status == 422
    assert os.listdir(tmp_path) == []


def test_odd_size_is_cropped_to_even(tmp_path):
    p = tmp_path / "odd.mp4"
    w = VideoWriter(p, fps=10)
    w.write(gradient(101, 75))
    assert w.size == (100, 74)
    w.write(gradient(101, 75))
    w.close()
    with open_media(p) as src:
        assert (src.info.width, src.info.height) == (100, 74)
        assert np.abs(src.read(0).astype(int) - gradient(101, 75)[:74, :100]).mean() < 4


def test_explicit_size_resizes_frames(tmp_path):
    p = tmp_path / "sized.mkv"
    write_video(p, [gradient(200, 100), Frame(image=gradient(100, 50))], fps=5, size=(64, 32))
    with open_media(p) as src:
        assert (src.info.width, src.info.height) == (64, 32) and len(src) == 2


@pytest.mark.parametrize(
    "suffix,codec,expected",
    [
        (".avi", "mjpeg", "mjpeg"),
        (".mkv", "h264", None),
        (".mov", "mpeg4", "mpeg4"),
    ],
)
def test_containers_and_codecs(tmp_path, suffix, codec, expected):
    p = tmp_path / f"x{suffix}"
    write_video(p, (gradient(64, 48, i) for i in range(8)), fps=8, codec=codec)
    with av.open(str(p)) as c:
        got = c.streams.video[0].codec_context.name
    assert got == (expected or ("h264" if resolve_codec("h264") == "libx264" else "mpeg4"))
    with open_media(p) as src:
        assert len(src) == 8


def test_bad_parameters(tmp_path):
    with pytest.raises(MediaError):
        VideoWriter(tmp_path / "a.mp4", fps=0)
    with pytest.raises(MediaError):
        VideoWriter(tmp_path / "a.mp4", fps=10, crf=99)
    w = VideoWriter(tmp_path / "a.mp4", fps=10)
    w.write(gradient(32, 32))
    w.close()
    with pytest.raises(MediaError):
        w.write(gradient(32, 32))
