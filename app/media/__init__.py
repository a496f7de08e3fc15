"""SeaScope media I/O: sniff, decode and encode stills and footage (PyAV / Pillow / OpenCV).

Every image is an ``(H, W, 3) uint8 RGB`` numpy array. Errors are :class:`MediaError` with an
HTTP-style ``status`` (415 unsupported/undecodable media, 422 bad parameter).
"""

from app.media.errors import MediaError
from app.media.images import (
    atomic_write_bytes,
    decode_image,
    encode_image,
    encode_jpeg,
    encode_png,
    read_image,
    write_image,
)
from app.media.info import MediaInfo
from app.media.sniff import IMAGE_FORMATS, VIDEO_FORMATS, sniff
from app.media.source import (
    DEFAULT_SEQUENCE_FPS,
    ImageSource,
    MediaSource,
    SequenceSource,
    VideoSource,
    natural_key,
    open_media,
)
from app.media.writer import VideoWriter, resolve_codec, write_video

__all__ = [
    "DEFAULT_SEQUENCE_FPS",
    "IMAGE_FORMATS",
    "VIDEO_FORMATS",
    "ImageSource",
    "MediaError",
    "MediaInfo",
    "MediaSource",
    "SequenceSource",
    "VideoSource",
    "VideoWriter",
    "atomic_write_bytes",
    "decode_image",
    "encode_image",
    "encode_jpeg",
    "encode_png",
    "natural_key",
    "open_media",
    "read_image",
    "resolve_codec",
    "sniff",
    "write_image",
    "write_video",
]
