"""Streaming multipart parsing: the file field goes chunk by chunk to the caller, never to memory.

FastAPI's `UploadFile` spools the whole body before the handler runs, so a size limit could only
be checked afterwards; here the limit is enforced while bytes arrive (and up front from
`Content-Length`), and the other form fields are collected as small strings.
"""

from __future__ import annotations

import asyncio
import tempfile
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any, BinaryIO, cast

from fastapi import HTTPException, Request, UploadFile
from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.datastructures import FormData, Headers
from starlette.datastructures import UploadFile as StarletteUploadFile

from app.store.files import UploadTooLarge

FORM_FIELD_LIMIT = 64 * 1024


@dataclass
class _Part:
    name: str = ""
    filename: str | None = None
    headers: dict[str, bytes] = field(default_factory=dict)


class _Headers:
    """python-multipart's header callbacks, shared by both parsers: collects each part's headers,
    reads its name / filename from Content-Disposition and hands the part to ``on_headers``."""

    def __init__(self, on_headers: Callable[[_Part], None]) -> None:
        self.part = _Part()
        self._name, self._value = bytearray(), bytearray()
        self._on_headers = on_headers

    def callbacks(self) -> dict[str, Callable]:
        return {
            "on_part_begin": self._begin,
            "on_header_field": self._field,
            "on_header_value": self._val,
            "on_header_end": self._end,
            "on_headers_finished": self._finished,
        }

    def _begin(self) -> None:
        self.part = _Part()

    def _field(self, data: bytes, start: int, end: int) -> None:
        self._name.extend(data[start:end])

    def _val(self, data: bytes, start: int, end: int) -> None:
        self._value.extend(data[start:end])

    def _end(self) -> None:
        self.part.headers[bytes(self._name).lower().decode("latin-1")] = bytes(self._value)
        self._name.clear()
        self._value.clear()

    def _finished(self) -> None:
        _, opts = parse_options_header(self.part.headers.get("content-disposition", b""))
        self.part.name = opts.get(b"name", b"").decode("utf-8", "replace")
        fn = opts.get(b"filename")
        self.part.filename = fn.decode("utf-8", "replace") if fn is not None else None
        self._on_headers(self.part)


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
        state: dict[str, Any] = {"in_file": False, "size": 0, "field_buf": bytearray()}

        def on_headers(part: _Part) -> None:
            state["in_file"] = part.name == self.field_name and not self.found
            if state["in_file"]:
                self.found = True
                self.filename = part.filename
            state["field_buf"] = bytearray()

        hp = _Headers(on_headers)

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
                    raise HTTPException(413, f"form field {hp.part.name!r} too large")

        def on_part_end() -> None:
            if not state["in_file"] and hp.part.name:
                self.fields[hp.part.name] = state["field_buf"].decode("utf-8", "replace")
            state["in_file"] = False

        callbacks: Any = {**hp.callbacks(), "on_part_data": on_part_data, "on_part_end": on_part_end}
        parser = MultipartParser(self.boundary, callbacks=callbacks)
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


async def read_file_field(
    request: Request, field_name: str = "file", max_bytes: int | None = None
) -> tuple[bytes, str | None, dict[str, str]]:
    """Small uploads (single images for /v1/infer): the whole file as bytes, under the limit."""
    mp = MultipartFile(request, field_name, max_bytes)
    buf = bytearray()
    async for chunk in mp.chunks():
        buf.extend(chunk)
    return bytes(buf), mp.filename, mp.fields


async def read_form(request: Request, max_bytes: int, spool_dir, max_files: int = 32, max_fields: int = 64) -> FormData:
    """A whole multipart form, streamed: text fields as strings, files as `UploadFile`s spooled to
    `spool_dir` (inside the data dir, never the system temp dir) past 1 MiB. The files together may
    hold `max_bytes`. Close the result (`await form.close()`) when done."""
    ctype, opts = parse_options_header(request.headers.get("content-type", ""))
    if ctype != b"multipart/form-data" or b"boundary" not in opts:
        raise HTTPException(415, "expected multipart/form-data")
    items: list[tuple[str, str | StarletteUploadFile]] = []
    field_buf = bytearray()
    state: dict = {"file": None, "size": 0}

    def on_headers(part: _Part) -> None:
        field_buf.clear()
        if part.filename is not None:
            if sum(isinstance(v, UploadFile) for _, v in items) >= max_files:
                raise HTTPException(413, f"more than {max_files} files in the form")
            spooled = tempfile.SpooledTemporaryFile(max_size=1 << 20, dir=spool_dir)
            upload = UploadFile(
                cast(BinaryIO, spooled),
                filename=part.filename,
                headers=Headers({k: v.decode("latin-1") for k, v in part.headers.items()}),
            )
            state["file"] = upload
            items.append((part.name, upload))
        else:
            state["file"] = None
            if len(items) >= max_fields + max_files:
                raise HTTPException(413, f"more than {max_fields} fields in the form")

    def on_part_data(data: bytes, start: int, end: int) -> None:
        chunk = data[start:end]
        if state["file"] is not None:
            state["size"] += len(chunk)
            if state["size"] > max_bytes:
                raise UploadTooLarge(max_bytes)
            state["file"].file.write(chunk)
        else:
            field_buf.extend(chunk)
            if len(field_buf) > FORM_FIELD_LIMIT:
                raise HTTPException(413, f"form field {hp.part.name!r} too large")

    def on_part_end() -> None:
        if state["file"] is not None:
            state["file"].file.seek(0)
        elif hp.part.name:
            items.append((hp.part.name, field_buf.decode("utf-8", "replace")))
        state["file"] = None

    hp = _Headers(on_headers)
    callbacks: Any = {**hp.callbacks(), "on_part_data": on_part_data, "on_part_end": on_part_end}
    parser = MultipartParser(opts[b"boundary"], callbacks=callbacks)
    try:
        async for body in request.stream():
            try:
                parser.write(body)
            except (UploadTooLarge, HTTPException):
                raise
            except Exception as exc:  # malformed multipart
                raise HTTPException(400, f"malformed multipart body: {exc}") from exc
        parser.finalize()
    except BaseException:
        for _, v in items:
            if isinstance(v, UploadFile):
                v.file.close()
        raise
    return FormData(items)
