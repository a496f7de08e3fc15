import io
import zipfile

import cv2
import numpy as np
import pytest
from PIL import Image

from app.media import encode_image, sniff, write_video


def _img():
    return np.dstack([np.tile(np.arange(32, dtype=np.uint8) * 8, (24, 1))] * 3)


@pytest.mark.parametrize("fmt", ["jpeg", "png", "bmp", "tiff", "webp"])
def test_sniff_images_bytes_and_path(tmp_path, fmt):
    data = encode_image(_img(), fmt)
    assert sniff(data) == fmt
    # the extension is ignored: a PNG named .jpg is still a PNG
    p = tmp_path / "misnamed.mp4"
    p.write_bytes(data)
    assert sniff(p) == fmt
    assert sniff(str(p)) == fmt


def test_sniff_big_endian_tiff():
    bio = io.BytesIO()
    Image.fromarray(_img()).save(bio, format="TIFF")
    data = bio.getvalue()
    assert sniff(data) == "tiff"
    assert sniff(b"MM\x00*\x00\x00\x00\x08" + b"\x00" * 8) == "tiff"


@pytest.mark.parametrize(
    "suffix,codec,expected",
    [
        (".mp4", "h264", "mp4"),
        (".mov", "h264", "mp4"),
        (".mkv", "h264", "mkv"),
        (".avi", "mjpeg", "avi"),
    ],
)
def test_sniff_videos(tmp_path, suffix, codec, expected):
    p = tmp_path / f"clip{suffix}"
    write_video(p, [np.full((32, 32, 3), 100, np.uint8)] * 3, fps=10, codec=codec)
    assert sniff(p) == expected
    renamed = tmp_path / "clip.bin"
    renamed.write_bytes(p.read_bytes())
    assert sniff(renamed) == expected


def test_sniff_zip_and_unknowns(tmp_path):
    z = tmp_path / "a.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr("x.txt", "hi")
    assert sniff(z) == "zip"
    txt = tmp_path / "movie.mp4"
    txt.write_text("this is not a movie\n" * 10)
    assert sniff(txt) is None
    assert sniff(b"") is None
    assert sniff(b"BM but really a text file") is None
    assert sniff(b"RIFF\x00\x00\x00\x00WAVEfmt ") is None
    assert sniff(tmp_path) is None  # a directory
    assert sniff(tmp_path / "missing.png") is None
    (tmp_path / "empty.jpg").write_bytes(b"")
    assert sniff(tmp_path / "empty.jpg") is None


def test_sniff_cv2_written_bmp(tmp_path):
    p = tmp_path / "a.bmp"
    cv2.imwrite(str(p), _img())
    assert sniff(p) == "bmp"
