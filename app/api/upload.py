"""Streaming multipart parsing: the file field goes chunk by chunk to the caller, never to memory.

FastAPI's `UploadFile` spools the whole body before the handler runs, so a size limit could only
be checked afterwards; here the limit is enforced while bytes arrive (and up front from
`Content-Length`), and the other form fields are collected as small strings.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from dataclasses import dataclass, field

from fastapi import HTTPException, Request
from python_multipart.multipart import MultipartParser, parse_options_header

from app.store.files import UploadTooLarge

FORM_FIELD_LIMIT = 64 * 1024


@dataclass
class _Part:
    name: str = ""
    filename: str | None = None
    headers: dict[str, bytes] = field(default_factory=dict)


class MultipartFile:
    """Iterate `chunks()` to receive the bytes of form field `field_name`; then `fields` holds the rest."""

    def __init__(self, request: Request, field_name: str = "file", max_bytes: int | None = None) -> None:
        ctype, opts = parse_options_header(request.headers.get("content-type", ""))
        if ctype != b"multipart/form-data" or b"boundary" not in opts:
            raise HTTPException(415, f"expected multipart/form-data with a {field_name!r} file field")
        length = request.headers.get("content-length")
        if max_bytes is not None and length and length.isdigit() and int(length) > max_bytes + 64 * 1024:
            raise UploadTooLarge(max_bytes)
        self.request = request
        self.field_name = field_name
        self.max_bytes = max_bytes
        self.boundary = opts[b"boundary"]
        self.filename: str | None = None
        self.fields: dict[str, str] = {}
        self.found = False

    async def chunks(self) -> AsyncIterator[bytes]:
        out: list[bytes] = []
        part = _Part()
        hdr_name = bytearray()
        hdr_value = bytearray()
        state = {"in_file": False, "size": 0, "field_buf": bytearray()}

        def on_part_begin() -> None:
            nonlocal part
            part = _Part()

        def on_header_field(data: bytes, start: int, end: int) -> None:
            hdr_name.extend(data[start:end])

        def on_header_value(data: bytes, start: int, end: int) -> None:
            hdr_value.extend(data[start:end])

        def on_header_end() -> None:
            part.headers[bytes(hdr_name).lower().decode("latin-1")] = bytes(hdr_value)
            hdr_name.clear()
            hdr_value.clear()

        def on_headers_finished() -> None:
            _, opts = parse_options_header(part.headers.get("content-disposition", b""))
            part.name = opts.get(b"name", b"").decode("utf-8", "replace")
            fn = opts.get(b"filename")
            part.filename = fn.decode("utf-8", "replace") if fn is not None else None
            state["in_file"] = part.name == self.field_name and not self.found
            if state["in_file"]:
                self.found = True
                self.filename = part.filename
            state["field_buf"] = bytearray()

        def on_part_data(data: bytes, start: int, end: int) -> None:
            chunk = data[start:end]
            if state["in_file"]:
                state["size"] += len(chunk)
                if self.max_bytes is not None and state["size"] > self.max_bytes:
                    raise UploadTooLarge(self.max_bytes)
                out.append(bytes(chunk))
            else:
                state["field_buf"].extend(chunk)
                if len(state["field_buf"]) > FORM_FIELD_LIMIT:
                    raise HTTPException(413, f"form field {part.name!r} too large")

        def on_part_end() -> None:
            if not state["in_file"] and part.name:
                self.fields[part.name] = state["field_buf"].decode("utf-8", "replace")
            state["in_file"] = False

        parser = MultipartParser(
            self.boundary,
            callbacks={
                "on_part_begin": on_part_begin,
                "on_header_field": on_header_field,
                "on_header_value": on_header_value,
                "on_header_end": on_header_end,
                "on_headers_finished": on_headers_finished,
                "on_part_data": on_part_data,
                "on_part_end": on_part_end,
            },
        )
        async for body in self.request.stream():
            try:
                parser.write(body)
            except (UploadTooLarge, HTTPException):
                raise
            except Exception as exc:  # malformed multipart
                raise HTTPException(400, f"malformed multipart body: {exc}") from exc
            while out:
                yield out.pop(0)
            await asyncio.sleep(0)
        parser.finalize()
        while out:
            yield out.pop(0)
        if not self.found:
            raise HTTPException(422, f"multipart form has no {self.field_name!r} file field")


async def read_file_field(request: Request, field_name: str = "file", max_bytes: int | None = None) -> tuple[bytes, str | None, dict[str, str]]:
    """Small uploads (single images for /v1/infer): the whole file as bytes, under the limit."""
    mp = MultipartFile(request, field_name, max_bytes)
    buf = bytearray()
    async for chunk in mp.chunks():
        buf.extend(chunk)
    return bytes(buf), mp.filename, mp.fields
