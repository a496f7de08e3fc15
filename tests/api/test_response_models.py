"""Every JSON route declares a pydantic `response_model` (so the spec documents every body), and every
other route says what it returns instead (a file / stream media type, or 204 without a body)."""

from __future__ import annotations

import inspect
import typing

from fastapi.datastructures import DefaultPlaceholder
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from pydantic import BaseModel


def _routes(routes):
    """APIRoutes of the app, through included routers (FastAPI keeps them behind `original_router`)."""
    for r in routes:
        if hasattr(r, "original_router"):
            yield from _routes(r.original_router.routes)
        elif isinstance(r, APIRoute) and r.include_in_schema:
            yield r


def _response_class(route: APIRoute):
    rc = route.response_class
    return rc.value if isinstance(rc, DefaultPlaceholder) else rc


def _is_model(tp) -> bool:
    if typing.get_origin(tp) is list:
        (tp,) = typing.get_args(tp)
    return inspect.isclass(tp) and issubclass(tp, BaseModel)


def _app(tmp_path):
    from app.core.config import Settings
    from app.main import create_app

    return create_app(Settings(data_dir=tmp_path / "data", dashboard=False))


def test_every_json_route_declares_a_pydantic_response_model(tmp_path):
    routes = list(_routes(_app(tmp_path).routes))
    json_routes = [r for r in routes if issubclass(_response_class(r), JSONResponse) and r.status_code != 204]
    assert len(routes) >= 60 and len(json_routes) >= 50  # the walk sees the whole API
    missing = [(sorted(r.methods), r.path) for r in json_routes if not _is_model(r.response_model)]
    assert missing == [], f"JSON routes without a pydantic response_model: {missing}"


def test_file_and_empty_routes_document_what_they_return(tmp_path):
    app = _app(tmp_path)
    spec = app.openapi()
    for r in _routes(app.routes):
        if issubclass(_response_class(r), JSONResponse) and r.status_code != 204:
            continue
        (method,) = (m.lower() for m in r.methods)
        responses = spec["paths"][r.path][method]["responses"]
        if r.status_code == 204:
            assert r.response_model is None and "content" not in responses["204"], r.path
            continue
        assert r.response_model is None and responses["200"].get("content"), r.path  # e.g. image/png, video/mp4


def test_public_schemas_are_in_the_spec(client):
    spec = client.get("/openapi.json").json()
    ok = spec["paths"]["/v1/items/{item_id}/annotations"]["put"]["responses"]["200"]["content"]["application/json"]
    assert ok["schema"] == {"$ref": "#/components/schemas/SavedPublic"}
    item = spec["components"]["schemas"]["ItemPublic"]
    assert {"id", "dataset_id", "version", "updated_at"} <= set(item["properties"])
    card = spec["components"]["schemas"]["ModelCardPublic"]
    assert {"id", "task", "outputs", "loaded", "runtime", "precision"} <= set(card["properties"])
