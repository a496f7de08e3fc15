"""Which stream sources may be opened: network URLs, video devices and files under allowed roots.

A stream's URL comes from a REST client or the dashboard, and the server opens it with its own
rights; a bare path would let a client read any server-side file or image folder back through the
stream's snapshots. So files are only accepted under the data dir or a configured media root
(`SEASCOPE_MEDIA_ROOTS`); anything else is refused with the reason (422), without echoing where
the server keeps its files.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

from app.media.errors import MediaError

NETWORK_SCHEMES = ("rtsp", "rtsps", "udp", "rtp", "tcp", "srt", "http", "https")
DEVICE = re.compile(r"^(v4l2://)?/dev/video\d+$")


def _refuse(reason: str) -> MediaError:
    return MediaError(f"stream source refused: {reason}", status=422)


def check_source(url: str, roots: Iterable[Path] | None) -> str:
    """The URL to open (an integer camera index becomes `/dev/videoN`), or `MediaError(422)` with why.

    `roots=None` means no file restriction (library and benchmark use); REST and the dashboard pass
    the data dir plus the configured media roots."""
    url = url.strip()
    if not url:
        raise _refuse("empty URL")
    if url.isdigit():
        return f"/dev/video{int(url)}"
    scheme, sep, rest = url.partition("://")
    if sep:
        scheme = scheme.lower()
        if scheme in NETWORK_SCHEMES:
            if not rest or rest.startswith("/") and scheme in ("http", "https"):
                raise _refuse(f"{scheme}:// URL without a host")
            return url
        if scheme == "v4l2":
            if not DEVICE.match(url):
                raise _refuse("v4l2:// must name a /dev/videoN device")
            return url
        if scheme != "file":
            raise _refuse(
                f"scheme {scheme!r} is not allowed (rtsp, udp, rtp, tcp, srt, http(s), /dev/videoN, "
                "a camera index, or a file under the data dir / media roots)"
            )
        url = rest
    if url.startswith("/dev/"):
        if not DEVICE.match(url):
            raise _refuse("only /dev/videoN devices can be streamed")
        return url
    return str(_check_file(Path(url), roots))


def _check_file(path: Path, roots: Iterable[Path] | None) -> Path:
    if not path.is_absolute():
        raise _refuse("file sources must be absolute paths")
    if roots is None:
        if not path.exists():
            raise _refuse("no such file")
        return path
    real = path.resolve()  # symlinks and `..` cannot lead out of a root
    for root in roots:
        if real.is_relative_to(Path(root).resolve()):
            break
    else:
        raise _refuse("files can only be streamed from the data dir or a configured media root (SEASCOPE_MEDIA_ROOTS)")
    if not real.exists():
        raise _refuse("no such file")
    return real
