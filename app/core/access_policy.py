"""One access policy for both ports, GUI-free (tested): the dashboard (viser, websockets) follows
`SEASCOPE_API_TOKEN` like the REST API.

With a token set, a browser hands it once (`http://host:8080/?token=…` or the small login form that
any request without a session gets, 401) and receives an HttpOnly, SameSite=Strict session cookie;
the token never stays in a URL. The cookie is an HMAC of the token (stateless: it survives restarts
and dies when the token changes). Cookies are per host, not per port, so the same cookie also
authorises the API port for browser requests whose `Origin` is allowed (the annotation editor iframe
needs no `bearer=` in its URL). Every websocket upgrade is checked against the served origin
(the request's `Host`) and the CORS allow-list, token or not: a foreign page cannot drive the
dashboard. Without a token on a loopback bind, only loopback `Host` names are served (DNS rebinding).

How the policy is hooked into viser's server is `app.views.access`.
"""

from __future__ import annotations

import hashlib
import hmac
import html
import ipaddress
from collections.abc import Iterable
from http.cookies import CookieError, SimpleCookie
from urllib.parse import parse_qsl, urlencode, urlsplit

COOKIE = "seascope_session"
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")


def session_value(token: str) -> str:
    """The session cookie's value for `token` (an HMAC: the token itself is never stored in a cookie)."""
    return hmac.new(token.encode(), b"seascope-dashboard-session-v1", hashlib.sha256).hexdigest()


def cookie_from_header(cookie_header: str | None, name: str = COOKIE) -> str | None:
    if not cookie_header:
        return None
    try:
        jar = SimpleCookie()
        jar.load(cookie_header)
    except CookieError:
        return None
    morsel = jar.get(name)
    return morsel.value if morsel is not None else None


def valid_session(cookie: str | None, token: str | None) -> bool:
    if not token or cookie is None:
        return False
    return hmac.compare_digest(cookie, session_value(token))


def set_cookie_header(token: str) -> str:
    return f"{COOKIE}={session_value(token)}; HttpOnly; SameSite=Strict; Path=/"


def is_loopback(host: str | None) -> bool:
    """True for `localhost`, `*.localhost` and loopback IPs (with or without brackets)."""
    if not host:
        return False
    h = host.strip("[]").lower()
    if h == "localhost" or h.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def host_name(host_header: str | None) -> str | None:
    """`Host` header → host name without the port (`[::1]:8080` → `::1`)."""
    if not host_header:
        return None
    return urlsplit(f"//{host_header}").hostname


def origin_allowed(
    origin: str | None, host_header: str | None, cors_origins: Iterable[str] = (), extra_origins: Iterable[str] = ()
) -> bool:
    """A browser `Origin` is allowed when it is the served origin (same scheme-less host:port as the
    request's `Host`), in the CORS allow-list or one of `extra_origins`. No `Origin` (a non-browser
    client) is allowed; `null` and non-http(s) origins are not."""
    if origin is None:
        return True
    o = origin.strip().rstrip("/").lower()
    parts = urlsplit(o)
    if parts.scheme not in ("http", "https") or not parts.netloc:
        return False
    allowed = {x.strip().rstrip("/").lower() for x in (*cors_origins, *extra_origins)}
    if "*" in allowed or o in allowed:
        return True
    if not host_header:
        return False
    return parts.netloc == host_header.strip().lower()


class AccessPolicy:
    """The dashboard's policy: `check_handshake(headers, path)` → None (let viser serve it) or an
    (HTTP status, extra headers, body) refusal."""

    def __init__(self, token: str | None, cors_origins: Iterable[str] = (), bind_host: str = "127.0.0.1") -> None:
        self.token = token or None
        self.cors_origins = tuple(cors_origins)
        self.bind_host = bind_host

    @classmethod
    def from_settings(cls, settings) -> AccessPolicy:
        return cls(settings.api_token, settings.cors_origins, settings.host)

    def check_handshake(self, headers, path: str) -> tuple[int, dict[str, str], str] | None:
        host = headers.get("Host")
        if (
            self.token is None
            and is_loopback(self.bind_host)
            and not is_loopback(host_name(host))
            and host_name(host) not in {urlsplit(o).hostname for o in self.cors_origins}
        ):
            return 403, {}, "this dashboard is bound to loopback; open it via localhost / 127.0.0.1"
        if headers.get("Upgrade", "").lower() == "websocket":
            if not origin_allowed(headers.get("Origin"), host, self.cors_origins):
                return 403, {}, "websocket refused: foreign Origin"
            if self.token is not None and not valid_session(cookie_from_header(headers.get("Cookie")), self.token):
                return 401, {}, "websocket refused: no valid session (log in with the API token first)"
            return None
        if self.token is None:
            return None
        route, _, query = path.partition("?")
        pairs = parse_qsl(query, keep_blank_values=True)
        given = next((v for k, v in pairs if k == "token"), None)
        if given is not None:
            if hmac.compare_digest(given.encode(), self.token.encode()):
                rest = urlencode([(k, v) for k, v in pairs if k != "token"])
                location = "/" + route.lstrip("/\\") + (f"?{rest}" if rest else "")  # never `//host` (open redirect)
                return (
                    303,
                    {"Location": location, "Set-Cookie": set_cookie_header(self.token), "Cache-Control": "no-store"},
                    "",
                )
            return 401, {"Content-Type": "text/html; charset=utf-8"}, login_page("wrong token")
        if valid_session(cookie_from_header(headers.get("Cookie")), self.token):
            return None
        return 401, {"Content-Type": "text/html; charset=utf-8"}, login_page()


def login_page(error: str | None = None) -> str:
    """A self-contained login form (GET: the token is exchanged for the cookie and dropped from the URL)."""
    msg = f'<p style="color:#f87171">{html.escape(error)}</p>' if error else ""
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>SeaScope: log in</title>"
        "<meta name='referrer' content='no-referrer'></head>"
        "<body style='font-family:sans-serif;background:#0f1720;color:#e5e7eb;display:grid;place-items:center;"
        "height:100vh;margin:0'><form method='get' action='/' style='display:grid;gap:.6em'>"
        "<h2>SeaScope dashboard</h2><label>API token <input name='token' type='password' autofocus "
        f"autocomplete='current-password'></label>{msg}<button>Log in</button></form></body></html>"
    )


def cookie_authorizes(headers, token: str | None, cors_origins: Iterable[str] = (), ui_port: int | None = None) -> bool:
    """For the REST port: a browser request carrying the dashboard session cookie counts as
    authenticated when its `Origin` is present and allowed (served origin, CORS list, dashboard)."""
    if not valid_session(cookie_from_header(headers.get("cookie")), token):
        return False
    origin, host = headers.get("origin"), headers.get("host")
    if origin is None:
        return False  # browsers always send Origin on writes; a cookie alone is not enough
    name = host_name(host)
    extra = []
    if name and ui_port is not None:
        name = f"[{name}]" if ":" in name else name
        extra = [f"http://{name}:{ui_port}", f"https://{name}:{ui_port}"]
    return origin_allowed(origin, host, cors_origins, extra)


def bind_refusal(host: str, token: str | None, allow_unauthenticated: bool) -> str | None:
    """Why `seascope serve` must not start on `host` (None: it may). Beyond loopback without a token,
    anyone on the network could drive the robot's tools, so that needs an explicit opt-in."""
    if token or allow_unauthenticated or is_loopback(host):
        return None
    return (
        f"refusing to serve on {host!r} without SEASCOPE_API_TOKEN: anyone who can reach this machine could "
        "start jobs, delete media and open streams. Set SEASCOPE_API_TOKEN, bind to 127.0.0.1, or pass "
        "--allow-unauthenticated if this network is trusted."
    )


def public_host(request_host: str | None, bind_host: str) -> str:
    """The host to put in links: the request's host, else the bind address unless it is a wildcard."""
    if request_host:
        return f"[{request_host}]" if ":" in request_host else request_host
    if bind_host in ("0.0.0.0", "::", ""):
        return "127.0.0.1"
    return f"[{bind_host}]" if ":" in bind_host else bind_host
