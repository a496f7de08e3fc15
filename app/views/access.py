"""The dashboard's access: `app.core.access_policy` (re-exported here: one policy for both ports,
`SEASCOPE_API_TOKEN`, session cookie, Origin checks) hooked into viser's websockets server.

viser offers no hook for its HTTP/websocket handshake, so `start_viser` wraps the websockets
`serve(..., process_request=...)` call made by viser's server thread (scoped to viser's module, and
only while our server starts): our `process_request` runs first, then viser's static file server.
"""

from __future__ import annotations

import http
import threading
import types

from app.core.access_policy import (  # noqa: F401 - re-exported: the policy lived here
    COOKIE,
    LOOPBACK_NAMES,
    AccessPolicy,
    bind_refusal,
    cookie_authorizes,
    cookie_from_header,
    host_name,
    is_loopback,
    login_page,
    origin_allowed,
    public_host,
    session_value,
    set_cookie_header,
    valid_session,
)

# -- hooking the policy into viser's websockets server -----------------------------------------------

_start_lock = threading.Lock()
_pending: AccessPolicy | None = None


def _response(status: int, extra: dict[str, str], body: str):
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    payload = body.encode()
    headers = Headers({"Content-Type": "text/plain; charset=utf-8", **extra, "Content-Length": str(len(payload))})
    return Response(status, http.HTTPStatus(status).phrase, headers, payload)


def guard(policy: AccessPolicy, inner):
    """A websockets `process_request` that applies `policy` first, then calls `inner` (viser's)."""

    def process_request(connection, request):
        refusal = policy.check_handshake(request.headers, request.path)
        if refusal is not None:
            return _response(*refusal)
        return inner(connection, request) if inner is not None else None

    return process_request


def _install() -> None:
    """Give viser's server module a `websockets` whose `asyncio.server.serve` applies `_pending`."""
    import websockets
    import websockets.asyncio.server as ws_server
    from viser.infra import _infra

    if getattr(_infra.websockets, "_seascope_guarded", False):
        return
    real_serve = ws_server.serve

    def serve(*args, **kwargs):
        policy = _pending
        if policy is not None:
            kwargs["process_request"] = guard(policy, kwargs.get("process_request"))
        return real_serve(*args, **kwargs)

    def proxy(real, **overrides):
        mod = types.ModuleType(real.__name__)
        mod.__getattr__ = lambda name: getattr(real, name)  # type: ignore[method-assign]  # a module-level __getattr__ (PEP 562)
        mod.__dict__.update(overrides)
        return mod

    server_mod = proxy(ws_server, serve=serve)
    asyncio_mod = proxy(websockets.asyncio, server=server_mod)
    _infra.websockets = proxy(websockets, asyncio=asyncio_mod, _seascope_guarded=True)


def start_viser(policy: AccessPolicy, **kwargs):
    """`viser.ViserServer(**kwargs)` with `policy` guarding every HTTP request and websocket upgrade."""
    import viser

    global _pending
    _install()
    with _start_lock:
        _pending = policy
        try:
            return viser.ViserServer(**kwargs)
        finally:
            _pending = None


def client_host(server, client_id: int) -> str | None:
    """The host name the browser used for this client's websocket (for URLs that must work for it)."""
    try:
        conn = server._websock_server._live_connections.get(client_id)
        return host_name(conn.request.headers.get("Host")) if conn is not None and conn.request else None
    except AttributeError:
        return None
