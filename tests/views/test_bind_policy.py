"""`seascope serve` beyond loopback needs a token or an explicit opt-in; links use the request's host."""

from __future__ import annotations

from types import SimpleNamespace

from typer.testing import CliRunner

from app.views.access import bind_refusal, public_host


def test_serve_on_all_interfaces_without_token_refuses_to_start(tmp_path, monkeypatch):
    from app.cli import cli

    monkeypatch.delenv("SEASCOPE_API_TOKEN", raising=False)
    started = []
    monkeypatch.setattr("uvicorn.run", lambda *a, **k: started.append(k))
    r = CliRunner().invoke(cli, ["serve", "--host", "0.0.0.0", "--data-dir", str(tmp_path / "d"), "--no-dashboard"])
    assert r.exit_code == 2, r.output
    assert "SEASCOPE_API_TOKEN" in r.output and "--allow-unauthenticated" in r.output
    assert started == []

    r = CliRunner().invoke(
        cli,
        ["serve", "--host", "0.0.0.0", "--data-dir", str(tmp_path / "d"), "--no-dashboard", "--allow-unauthenticated"],
    )
    assert r.exit_code == 0, r.output
    assert started and started[0]["host"] == "0.0.0.0" and "warning" in r.output

    monkeypatch.setenv("SEASCOPE_API_TOKEN", "tok")
    r = CliRunner().invoke(cli, ["serve", "--host", "0.0.0.0", "--data-dir", str(tmp_path / "d"), "--no-dashboard"])
    assert r.exit_code == 0, r.output
    assert len(started) == 2


def test_bind_refusal_rules():
    assert bind_refusal("127.0.0.1", None, False) is None
    assert bind_refusal("localhost", None, False) is None
    assert bind_refusal("::1", None, False) is None
    assert bind_refusal("0.0.0.0", None, False)
    assert bind_refusal("192.168.2.2", None, False)
    assert bind_refusal("0.0.0.0", "tok", False) is None
    assert bind_refusal("0.0.0.0", None, True) is None


def test_root_redirect_uses_the_request_host_not_the_bind_address(tmp_path):
    from fastapi.testclient import TestClient

    from app.core.config import Settings
    from app.main import create_app

    s = Settings(data_dir=tmp_path / "d", dashboard=False, host="0.0.0.0", api_token="t", intra_op_threads=1)
    app = create_app(s)
    with TestClient(app, base_url="http://192.168.2.2:8000") as c:
        app.state.dashboard = SimpleNamespace(port=8181, stop=lambda: None)
        r = c.get("/", follow_redirects=False)
    assert r.status_code in (302, 307)
    assert r.headers["location"] == "http://192.168.2.2:8181/"


def test_public_host_never_returns_a_wildcard():
    assert public_host(None, "0.0.0.0") == "127.0.0.1"
    assert public_host(None, "::") == "127.0.0.1"
    assert public_host("rov.local", "0.0.0.0") == "rov.local"
    assert public_host("::1", "0.0.0.0") == "[::1]"
    assert public_host(None, "10.0.0.5") == "10.0.0.5"
