"""Errors raised by :mod:`app.media`.

`MediaError` subclasses `ValueError` so generic callers can treat it as bad input, and carries an
HTTP-style ``status`` the API layer can pass straight through:

* ``415`` – unsupported, unrecognised, undecodable or truncated media;
* ``422`` – a bad parameter for otherwise fine media (frame index out of range, bad fps, ...).
"""

from __future__ import annotations

UNSUPPORTED = 415
BAD_PARAMETER = 422


class MediaError(ValueError):
    """A media problem with an HTTP-style ``status`` (415 unsupported media, 422 bad parameter)."""

    def __init__(self, message: str, status: int = UNSUPPORTED) -> None:
        super().__init__(message)
        self.status: int = int(status)
        self.message: str = message

    def __str__(self) -> str:  # pragma: no cover - trivial
        return self.message

    def __repr__(self) -> str:
        return f"MediaError({self.message!r}, status={self.status})"
