import random
import threading
import zipfile

import cv2
import numpy as np
import pytest

from app.frames import Frame
from app.media import (
    MediaError,
    MediaInfo,
    encode_image,
    encode_png,
    open_media,
    write_image,
    write_video,
)

W, H, BITS = 128, 64, 7


def index_frame(i: int) -> np.ndarray:
    """A frame whose index is written as 7 black/white vertical bands (robust to lossy codecs)."""
    img = np.zeros((H, W, 3), np.uint8)
    bw = W // (BITS + 1)
    for b in range(BITS):
        if (i >> b) & 1:
            img[:, b * bw : (b + 1) * bw] = 255
    img[:, BITS * bw :] = (200, 40, 40)  # red reference band: checks RGB order
    return img


def decode_index(img: np.ndarray) -> int:
    bw = W // (BITS + 1)
    v = 0
    for b in range(BITS):
        if img[8:-8, b * bw + 3 : (b + 1) * bw - 3].mean() > 128:
            v |= 1 << b
    return v


N = 90  # frames per test clip (6 s at 15 fps); keyframe every 2 s -> real seeking


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    d = tmp_path_factory.mktemp("clips")
    out = {}
    for name, codec in (
        ("clip.mp4", "h264"),
        ("clip.mkv", "h264"),
        ("clip.avi", "mjpeg"),
        ("clip.mov", "h264"),
        ("mpeg4.mp4", "mpeg4"),
    ):
        write_video(d / name, (index_frame(i) for i in range(N)), fps=15, codec=codec)
        out[name] = d / name
    return out


@pytest.mark.parametrize(
    "name,container,codec",
    [
        ("clip.mp4", "mp4", "h264"),
        ("clip.mkv", "mkv", "h264"),
        ("clip.avi", "avi", "mjpeg"),
        ("clip.mov", "mp4", "h264"),
        ("mpeg4.mp4", "mp4", "mpeg4"),
    ],
)
def test_metadata_exact(clips, name, container, codec):
    with open_media(clips[name]) as src:
        info = src.info
        assert isinstance(info, MediaInfo)
        assert info.kind == "video"
        assert info.container == container and info.codec == codec
        assert (info.width, info.height) == (W, H)
        assert info.fps == pytest.approx(15.0)
        assert info.frame_count == N and len(src) == N
        assert info.duration_s == pytest.approx(N / 15.0, abs=2e-3)


@pytest.mark.parametrize("name", ["clip.mp4", "clip.mkv", "clip.avi", "mpeg4.mp4"])
def test_frame_accurate_random_access(clips, name):
    with open_media(clips[name]) as src:
        order = list(range(N))
        random.Random(42).shuffle(order)
        order += [N - 1, 0, 31, 30, 29, 30, 31, 89, 88, 0]
        for i in order:
            img = src.read(i)
            assert img.shape == (H, W, 3) and img.dtype == np.uint8
            assert decode_index(img) == i, f"read({i}) returned frame {decode_index(img)}"
        assert img[H // 2, -4, 0] > 150 and img[H // 2, -4, 2] < 90  # RGB, not BGR


def test_timestamps_and_read_at(clips):
    with open_media(clips["clip.mp4"]) as src:
        assert src.timestamp(0) == 0.0
        assert src.timestamp(45) == pytest.approx(3.0)
        assert decode_index(src.read_at(3.0)) == 45
        assert decode_index(src.read_at(3.0 + 0.5 / 15)) == 45
        assert decode_index(src.read_at(3.0 - 0.5 / 15)) == 44
        assert decode_index(src.read_at(0.0)) == 0
        assert decode_index(src.read_at(src.info.duration_s)) == N - 1
        with pytest.raises(MediaError) as ei:
            src.read_at(src.info.duration_s + 1)
        assert ei.value.status == 422
        with pytest.raises(MediaError):
            src.read_at(-0.1)
    with open_media(clips["clip.mkv"]) as src:  # 1 ms timestamps in Matroska
        for i in (7, 8, 44):
            assert decode_index(src.read_at(i / 15)) == i


def test_frames_iterator(clips):
    with open_media(clips["clip.mp4"], source_id="cam0") as src:
        frames = list(src.frames())
        assert len(frames) == N
        assert all(isinstance(f, Frame) for f in frames)
        assert [decode_index(f.image) for f in frames] == list(range(N))
        assert [f.index for f in frames] == list(range(N))
        assert frames[30].timestamp == pytest.approx(2.0)
        assert frames[0].fps == pytest.approx(15.0) and frames[0].source_id == "cam0"
        sub = list(src.frames(start=10, stop=70, step=7))
        assert [f.index for f in sub] == list(range(10, 70, 7))
        assert [decode_index(f.image) for f in sub] == list(range(10, 70, 7))
        assert list(src.frames(start=N + 5)) == [] and list(src.frames(40, 40)) == []
        with pytest.raises(MediaError):
            list(src.frames(start=-1))
        # iterating does not disturb random access and vice versa
        it = src.frames(5)
        first = next(it)
        assert decode_index(src.read(80)) == 80
        assert decode_index(next(it).image) == first.index + 1


def test_out_of_range_index_is_422(clips):
    with open_media(clips["clip.mp4"]) as src:
        for bad in (-1, N, N + 100):
            with pytest.raises(MediaError) as ei:
                src.read(bad)
            assert ei.value.status == 422
        with pytest.raises(MediaError) as ei:
            src.timestamp(N)
        assert ei.value.status == 422


def test_thread_safe_shared_source(clips):
    src = open_media(clips["clip.mp4"])
    errors = []

    def work(seed):
        r = random.Random(seed)
        for _ in range(25):
            i = r.randrange(N)
            if decode_index(src.read(i)) != i:
                errors.append(i)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    src.close()
    assert errors == []
    with pytest.raises(MediaError):
        src.read(0)


def test_cv2_written_video(tmp_path):
    p = tmp_path / "cv.avi"
    vw = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 10, (W, H))
    assert vw.isOpened()
    for i in range(25):
        vw.write(index_frame(i)[:, :, ::-1].copy())
    vw.release()
    with open_media(p) as src:
        assert len(src) == 25 and src.info.fps == pytest.approx(10)
        assert [decode_index(src.read(i)) for i in (24, 3, 17)] == [24, 3, 17]


def _rejected(path):
    with pytest.raises(MediaError) as ei:
        open_media(path)
    return ei.value.status


def test_bad_files_rejected_415(tmp_path, clips):
    txt = tmp_path / "fake.mp4"
    txt.write_text("definitely not a video\n" * 50)
    assert _rejected(txt) == 415
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    assert _rejected(empty) == 415
    for name in ("clip.mp4", "clip.mkv", "clip.avi"):
        data = clips[name].read_bytes()
        cut = tmp_path / f"cut_{name}"
        cut.write_bytes(data[: int(len(data) * 0.3)])
        assert _rejected(cut) == 415, name
    garbage = tmp_path / "garbage.mkv"
    garbage.write_bytes(b"\x1a\x45\xdf\xa3" + bytes(range(256)) * 20)
    assert _rejected(garbage) == 415
    with pytest.raises(FileNotFoundError):
        open_media(tmp_path / "nope.mp4")


def test_single_image(tmp_path):
    img = index_frame(5)
    p = tmp_path / "still.bin"  # extension is irrelevant
    p.write_bytes(encode_png(img))
    with open_media(p) as src:
        assert src.info.kind == "image" and src.info.container == "png"
        assert len(src) == 1 and src.info.fps == 0.0 and src.info.frame_count == 1
        assert (src.read(0) == img).all()
        assert (src.read_at(12.5) == img).all()
        assert [f.index for f in src.frames()] == [0]
        with pytest.raises(MediaError) as ei:
            src.read(1)
        assert ei.value.status == 422
    bad = tmp_path / "half.jpg"
    data = encode_image(img, "jpeg")
    bad.write_bytes(data[: len(data) // 2])
    assert _rejected(bad) == 415


def test_directory_sequence_natural_order(tmp_path):
    d = tmp_path / "seq"
    d.mkdir()
    for i in (0, 1, 2, 10, 11, 20):
        ext = ".png" if i % 2 else ".jpg"
        write_image(d / f"frame{i}{ext}", index_frame(i))
    (d / "notes.txt").write_text("ignore me")
    (d / ".hidden.png").write_bytes(encode_png(index_frame(99)))
    (d / "sub").mkdir()
    with open_media(d, fps=10) as src:
        assert src.info.kind == "sequence" and src.info.container == "dir"
        assert len(src) == 6 and src.info.fps == 10.0
        assert src.info.duration_s == pytest.approx(0.6)
        assert [decode_index(src.read(k)) for k in range(6)] == [0, 1, 2, 10, 11, 20]
        assert src.timestamp(3) == pytest.approx(0.3)
        assert decode_index(src.read_at(0.35)) == 10
        fr = list(src.frames(step=2))
        assert [f.index for f in fr] == [0, 2, 4] and fr[1].timestamp == pytest.approx(0.2)
    with open_media(d) as src:
        assert src.info.fps == 15.0  # default sequence fps


def test_zip_sequence(tmp_path):
    z = tmp_path / "frames.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr("clip/", "")
        for i in (3, 1, 12, 2):
            zf.writestr(f"clip/img_{i}.png", encode_png(index_frame(i)))
        zf.writestr("__MACOSX/clip/._img_1.png", b"\x00\x05\x16\x07junk")
        zf.writestr("clip/readme.txt", "hello")
        zf.writestr("clip/.DS_Store", b"\x00\x00\x00\x01Bud1")
    with open_media(z) as src:
        assert src.info.kind == "sequence" and src.info.container == "zip"
        assert len(src) == 4 and src.info.fps == 15.0
        assert [decode_index(f.image) for f in src.frames()] == [1, 2, 3, 12]
        assert decode_index(src.read(3)) == 12
    assert not any(p.suffix == ".png" for p in tmp_path.rglob("*"))  # nothing extracted


def test_empty_sequences_rejected(tmp_path):
    d = tmp_path / "empty"
    d.mkdir()
    (d / "a.txt").write_text("x")
    assert _rejected(d) == 415
    z = tmp_path / "nothing.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr("a.txt", "x")
    assert _rejected(z) == 415
    with pytest.raises(MediaError) as ei:
        open_media(d, fps=0)
    assert ei.value.status == 422
