import io
import os

import cv2
import numpy as np
import pytest
from PIL import Image

from app.media import (
    MediaError,
    decode_image,
    encode_image,
    encode_jpeg,
    encode_png,
    read_image,
    write_image,
)


def smooth(h=48, w=64):
    y, x = np.mgrid[0:h, 0:w]
    return np.dstack([x * 255 // (w - 1), y * 255 // (h - 1), np.full_like(x, 90)]).astype(np.uint8)


@pytest.mark.parametrize("fmt,tol", [("jpeg", 6), ("png", 0), ("bmp", 0), ("tiff", 0), ("webp", 8)])
def test_round_trip_each_format(fmt, tol):
    img = smooth()
    data = encode_image(img, fmt)
    out = decode_image(data)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.abs(out.astype(int) - img).mean() <= tol


@pytest.mark.parametrize("ext", [".jpg", ".png", ".bmp", ".tif", ".webp"])
def test_write_read_file(tmp_path, ext):
    img = smooth()
    p = write_image(tmp_path / f"a{ext}", img)
    assert p.exists()
    out = read_image(p)
    assert out.shape == img.shape
    # atomic write leaves no temp files behind
    assert [f.name for f in tmp_path.iterdir()] == [f"a{ext}"]


def test_rgb_channel_order_preserved():
    img = np.zeros((16, 16, 3), np.uint8)
    img[..., 0] = 250  # pure red
    for data in (encode_png(img), encode_jpeg(img, 95)):
        out = decode_image(data)
        assert out[..., 0].mean() > 200 and out[..., 2].mean() < 40


def test_cv2_written_files_decode(tmp_path):
    bgr = smooth()[:, :, ::-1].copy()
    for ext in (".jpg", ".png", ".bmp", ".tiff", ".webp"):
        p = tmp_path / f"c{ext}"
        assert cv2.imwrite(str(p), bgr)
        out = read_image(p)
        assert np.abs(out.astype(int) - smooth()).mean() < 8


def test_gray_rgba_16bit_palette_converted():
    g = np.arange(0, 256, 4, dtype=np.uint8).reshape(8, 8)
    bio = io.BytesIO()
    Image.fromarray(g, "L").save(bio, "PNG")
    out = decode_image(bio.getvalue())
    assert out.shape == (8, 8, 3) and (out[..., 0] == g).all() and (out[..., 2] == g).all()

    rgba = np.dstack([smooth(8, 8), np.full((8, 8), 128, np.uint8)])
    bio = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(bio, "PNG")
    assert (decode_image(bio.getvalue()) == smooth(8, 8)).all()

    g16 = (np.arange(64, dtype=np.uint16).reshape(8, 8) * 1000).astype(np.uint16)
    ok, buf = cv2.imencode(".png", g16)
    out = decode_image(buf.tobytes())
    assert out.dtype == np.uint8 and out.shape == (8, 8, 3)
    assert abs(int(out[7, 7, 0]) - round(63000 * 255 / 65535)) <= 1

    rgb16 = (smooth(8, 8).astype(np.uint16) * 257)[:, :, ::-1].copy()
    for ext in (".png", ".tiff"):
        ok, buf = cv2.imencode(ext, rgb16)
        out = decode_image(buf.tobytes())
        assert np.abs(out.astype(int) - smooth(8, 8)).max() <= 1, ext

    bio = io.BytesIO()
    Image.fromarray(smooth(8, 8)).convert("P").save(bio, "PNG")
    assert decode_image(bio.getvalue()).shape == (8, 8, 3)


def _status(data):
    with pytest.raises(MediaError) as ei:
        decode_image(data)
    return ei.value.status


def test_truncated_jpeg_rejected():
    data = encode_jpeg(smooth(240, 320), 90)
    assert _status(data[: len(data) // 2]) == 415
    assert _status(data[:-10]) == 415
    assert _status(data[: len(data) // 2] + b"\x00" * 64) == 415  # zero-padded upload
    # a JPEG with trailing bytes after EOI (camera trailers) is still fine
    assert decode_image(data + b"TRAILER" * 10).shape == (240, 320, 3)


def test_truncated_png_rejected():
    data = encode_png(smooth(240, 320))
    assert _status(data[: len(data) // 2]) == 415
    assert _status(data[:-12]) == 415  # IEND chunk cut off


def test_empty_unknown_and_garbage_rejected(tmp_path):
    assert _status(b"") == 415
    assert _status(b"hello world, not an image") == 415
    assert _status(b"\x89PNG\r\n\x1a\n" + b"\x00" * 100 + b"IEND\xaeB`\x82") == 415
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(MediaError) as ei:
        read_image(tmp_path / "empty.png")
    assert ei.value.status == 415 and "empty.png" in str(ei.value)
    assert isinstance(ei.value, ValueError)


def test_encode_validates_input(tmp_path):
    with pytest.raises(ValueError):
        encode_png(np.zeros((4, 4), np.float32))  # only uint8 RGB or single-channel uint8 maps
    gray = np.arange(16, dtype=np.uint8).reshape(4, 4) * 16
    back = cv2.imdecode(np.frombuffer(encode_png(gray), np.uint8), cv2.IMREAD_UNCHANGED)
    assert back.shape == (4, 4) and (back == gray).all()  # masks/saliency maps stay single-channel
    with pytest.raises(MediaError) as ei:
        encode_jpeg(smooth(), quality=0)
    assert ei.value.status == 422
    with pytest.raises(MediaError):
        write_image(tmp_path / "a.xyz", smooth())


def test_write_image_atomic_replace(tmp_path):
    p = tmp_path / "a.png"
    write_image(p, smooth())
    write_image(p, np.zeros((10, 10, 3), np.uint8))
    assert read_image(p).shape == (10, 10, 3)
    assert sorted(os.listdir(tmp_path)) == ["a.png"]


@pytest.mark.parametrize("fmt", ["bmp", "tiff", "webp"])
def test_truncated_other_formats_rejected(fmt):
    data = encode_image(smooth(120, 160), fmt)
    assert _status(data[: len(data) // 2]) == 415
