"""The tests skipped because ../shared is absent are named once, on one summary line."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path


def test_missing_shared_skips_are_summarised_on_one_line(tmp_path):
    suite = tmp_path / "repo" / "tests"  # ../shared of this copy does not exist
    suite.mkdir(parents=True)
    shutil.copy(Path(__file__).with_name("conftest.py"), suite / "conftest.py")
    (suite / "test_needs_data.py").write_text(
        "import pytest\nfrom conftest import shared_path\n\n"
        "def test_one():\n    shared_path('data', 'real-dev', 'euvp')\n\n"
        "def test_two():\n    shared_path('data', 'real-dev', 'suim')\n\n"
        "def test_other():\n    pytest.skip('needs a GPU')\n\n"
        "def test_runs():\n    assert 1 + 1 == 2\n"
    )
    res = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(suite)],
        capture_output=True,
        text=True,
        cwd=suite.parent,
        timeout=120,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    lines = [ln for ln in res.stdout.splitlines() if "../shared absent" in ln]
    assert len(lines) == 1, res.stdout
    assert lines[0].startswith("2 skipped: ../shared absent")
    assert "test_one" in lines[0] and "test_two" in lines[0] and "test_other" not in lines[0]
    assert "1 passed, 3 skipped" in res.stdout
