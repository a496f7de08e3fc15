"""Metadata describing an opened media source."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class MediaInfo(BaseModel):
    """What a :class:`~app.media.source.MediaSource` holds.

    Attributes:
        kind: ``'video'`` (a container file), ``'image'`` (one still) or ``'sequence'`` (a
            directory or zip archive of stills).
        container: sniffed container/format, e.g. ``'mp4'``, ``'mkv'``, ``'avi'``, ``'jpeg'``,
            ``'dir'``, ``'zip'`` (or FFmpeg's demuxer name for other video containers).
        codec: decoder name, e.g. ``'h264'``, ``'mjpeg'``; for stills/sequences the image format
            of the (first) image.
        width, height: frame size in pixels (of the first frame).
        fps: frames per second (0.0 for a still image).
        frame_count: exact number of frames (counted from the frame index, not the header).
        duration_s: ``frame_count / fps`` for sequences, last timestamp + one frame duration for
            video, 0.0 for a still.
    """

    model_config = ConfigDict(frozen=True)

    kind: Literal["video", "image", "sequence"]
    container: str
    codec: str
    width: int = Field(ge=1)
    height: int = Field(ge=1)
    fps: float = Field(ge=0.0)
    frame_count: int = Field(ge=0)
    duration_s: float = Field(ge=0.0)


__all__ = ["MediaInfo"]
