"""CLI polish: lazy start-up, missing data → exit 2 with where it goes, readable import errors,
native log noise kept off the terminal."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXE = Path(sys.executable).with_name("seascope")


def _seascope(*args: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    prog = [str(EXE)] if EXE.exists() else [sys.executable, "-m", "app.cli"]
    return subprocess.run(
        prog + list(args),
        capture_output=True,
        text=True,
        timeout=180,
        cwd=cwd or ROOT,
        env={**os.environ, **(env or {})},
    )


def test_version_loads_no_plugin_and_no_heavy_module():
    code = (
        "import sys; sys.argv = ['seascope', 'version']\n"
        "import app.cli\n"
        "try:\n    app.cli.main()\nexcept SystemExit:\n    pass\n"
        "heavy = [m for m in ('sqlalchemy', 'numpy', 'cv2', 'onnxruntime', 'synth.cli', 'training.cli',"
        " 'app.annotation.service', 'app.bench') if m in sys.modules]\n"
        "print('HEAVY', heavy)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert res.returncode == 0, res.stderr
    from app import __version__

    assert res.stdout.splitlines()[0] == __version__
    assert "HEAVY []" in res.stdout


def test_help_still_lists_every_plugin_command():
    res = _seascope("--help")
    assert res.returncode == 0
    for name in ("gestures", "datasets", "synth", "eval-restoration", "bench", "tune", "version"):
        assert name in res.stdout


def test_plugin_is_mounted_when_invoked():
    from app.cli import _invoked

    assert _invoked(["version"]) == "" and _invoked(["gestures", "decode"]) == "gestures"
    assert _invoked(["--help"]) is None and _invoked([]) is None and _invoked(["nope"]) is None
    res = _seascope("gestures", "instructions")
    assert res.returncode == 0 and json.loads(res.stdout)["consecutive"] == 10


@pytest.mark.parametrize(
    "args",
    [
        ["eval-restoration", "funie-gan"],
        ["eval-restoration", "deep-sesr-2x"],
        ["eval", "suim", "--classes", "5"],
        ["eval", "quality"],
        ["eval", "saliency", "--model", "default"],
    ],
)
def test_eval_without_real_dev_exits_2_and_says_where_the_data_goes(args, tmp_path):
    res = _seascope(*args, env={"SEASCOPE_REAL_DEV": str(tmp_path / "real-dev")})
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert "real-dev evaluation sets go in" in res.stderr and "SEASCOPE_REAL_DEV" in res.stderr
    assert str(tmp_path / "real-dev") in res.stderr


def test_eval_restoration_unknown_model_is_a_message():
    res = _seascope("eval-restoration", "nope")
    assert res.returncode == 2 and "unknown model 'nope'" in res.stderr and "Traceback" not in res.stderr


def test_datasets_import_errors_give_the_reason(tmp_path):
    env = {"SEASCOPE_DATA_DIR": str(tmp_path / "data")}
    res = _seascope("datasets", "import", str(tmp_path / "missing"), "--format", "suim", "--name", "x", env=env)
    assert res.returncode == 2 and "folder not found" in res.stderr and "Traceback" not in res.stderr
    (tmp_path / "empty").mkdir()
    res = _seascope("datasets", "import", str(tmp_path / "empty"), "--format", "suim", "--name", "x", env=env)
    assert res.returncode == 2 and "no images found" in res.stderr
    res = _seascope("datasets", "list", env=env)
    assert "x" not in res.stdout.split()  # the failed import left no empty dataset behind
    res = _seascope("datasets", "import", str(tmp_path / "empty"), "--format", "coco", "--name", "x", env=env)
    assert res.returncode == 2 and "no COCO JSON" in res.stderr


def test_native_stderr_is_silenced_while_python_stderr_still_reaches_the_user():
    code = (
        "import os, sys\n"
        "from app.core.native_logs import native_stderr_silenced\n"
        "with native_stderr_silenced():\n"
        "    os.write(2, b'W0000 native noise\\n')\n"
        "    print('error: ours', file=sys.stderr)\n"
        "    print('{\"ok\": true}')\n"
        "os.write(2, b'after\\n')\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout == '{"ok": true}\n'
    assert "native noise" not in res.stderr and "error: ours" in res.stderr and "after" in res.stderr
    res = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
        env={**os.environ, "SEASCOPE_NATIVE_LOGS": "1"},
    )
    assert "native noise" in res.stderr
