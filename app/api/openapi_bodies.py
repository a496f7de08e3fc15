"""Request-body declarations for the OpenAPI spec of routes that parse their body themselves
(streamed multipart uploads, raw PNG / JSON masks), which FastAPI cannot infer from the signature."""

from __future__ import annotations


def multipart_body(
    files: dict[str, str],
    fields: dict[str, str] | None = None,
    required: tuple[str, ...] | None = None,
    many: tuple[str, ...] = (),
) -> dict:
    """`openapi_extra` for a `multipart/form-data` body: `files` (name → description) are binary parts,
    `fields` text parts; `required` defaults to every file; names in `many` may repeat."""
    props: dict[str, dict] = {}
    for name, desc in files.items():
        one = {"type": "string", "format": "binary"}
        props[name] = (
            {"type": "array", "items": one, "description": desc} if name in many else {**one, "description": desc}
        )
    for name, desc in (fields or {}).items():
        props[name] = {"type": "string", "description": desc}
    schema = {"type": "object", "properties": props, "required": list(files if required is None else required)}
    return {"requestBody": {"required": True, "content": {"multipart/form-data": {"schema": schema}}}}


def raw_body(content: dict[str, dict], description: str) -> dict:
    """`openapi_extra` for a body given per media type (e.g. image/png or application/json)."""
    return {"requestBody": {"required": True, "description": description, "content": content}}
