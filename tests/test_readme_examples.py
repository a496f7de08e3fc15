"""Every `seascope …` example in the README's fenced shell blocks runs as written, on the files it
names, in README order (later examples read what earlier ones wrote), from a scratch folder that
sees the repository's `sample_media/` and `docs/` and a `../shared` beside it.

Selection (each README line is one test; the id is the line itself):
- **run as written**: exit 0, and where the command prints JSON its stdout parses as JSON alone
  (machine output on stdout only).
- **shrunk** (long-running; same command, tiny input): `run … .mp4` gets `--max-frames 2`;
  `synth … --n N` runs with `--n 2`; `sample-media` writes a 1 s `--quick` clip into the scratch
  folder (never over the repository's); evaluations on the real-dev sets read a mini real-dev of
  2 files per folder (symlinks into ../shared, through `SEASCOPE_REAL_DEV`).
- **skipped**: `serve` (a server: the browser tests cover it), `train*` (minutes to hours),
  `bench` and `tune` (benchmarks, never part of the tests), `import-weights` (needs the authors'
  released weight files, which are not shipped), and anything reading ../shared when it is absent.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = (ROOT / ".." / "shared").resolve()
EXE = Path(sys.executable).with_name("seascope")

SKIP = {
    "serve": "starts a server (covered by the browser tests)",
    "train": "training runs for minutes to hours",
    "bench": "benchmarks are never part of the tests",
    "tune": "measures every backend × precision (a benchmark, minutes)",
    "import-weights": "needs the authors' released weight files (not shipped)",
}
SHARED_DEFAULTS = ("eval-restoration", "eval saliency --model", "eval suim", "eval quality")
JSON_OUT = ("run ", "eval", "synth ")  # and every command given --json


def readme_commands() -> list[str]:
    """`seascope …` lines of the README's ```bash blocks, comments dropped, in order."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    out = []
    for block in re.findall(r"```(?:bash|sh|shell)\n(.*?)```", text, re.S):
        for line in block.splitlines():
            if line.strip().startswith("seascope "):
                words = shlex.split(line, comments=True)
                out.append(shlex.join(words) if "|" not in words else " ".join(words))
    return out


COMMANDS = readme_commands()


def _needs_shared(cmd: str) -> bool:
    return "../shared" in cmd or cmd.removeprefix("seascope ").startswith(SHARED_DEFAULTS)


def _skip_reason(cmd: str) -> str | None:
    sub = cmd.split()[1]
    for k, why in SKIP.items():
        if sub == k or sub.startswith(k + "-") or (k == "train" and sub.startswith("train")):
            return why
    if _needs_shared(cmd) and not SHARED.is_dir():
        return f"{SHARED} not available (../shared is absent on this machine)"
    return None


def _mini_real_dev(dst: Path, n: int = 2) -> Path:
    """Symlinks to the first ``n`` files of every leaf folder of the real-dev sets (nothing copied)."""
    src = SHARED / "data" / "real-dev"
    for d in sorted(p for p in src.rglob("*") if p.is_dir()):
        files = sorted(f for f in d.iterdir() if f.is_file())
        if not files or "gestures" in d.parts:
            continue
        t = dst / d.relative_to(src)
        t.mkdir(parents=True, exist_ok=True)
        for f in files[:n]:
            (t / f.name).symlink_to(f)
    return dst


def _shrink(args: list[str], scratch: Path) -> list[str]:
    a = list(args)
    if a[0] == "run" and any(x.endswith(".mp4") for x in a):
        a += ["--max-frames", "2"]
    if a[0] == "synth" and "--n" in a:
        a[a.index("--n") + 1] = "2"
    if a[0] == "sample-media":
        a += ["--quick", "--seconds", "1", "--out", str(scratch / "sample-media-out")]
    if a[:2] == ["synth", "realism"] and SHARED.is_dir():
        a = [str(scratch / "mini-real-dev") if x.rstrip("/") == "../shared/data/real-dev" else x for x in a]
        a += ["--n", "4"]
    return a


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    base = tmp_path_factory.mktemp("readme")
    work = base / "work"
    work.mkdir()
    for name in ("sample_media", "docs"):
        (work / name).symlink_to(ROOT / name)
    if SHARED.is_dir():
        (base / "shared").symlink_to(SHARED)
        _mini_real_dev(work / "mini-real-dev")
    return work


#: values printed by earlier examples that later ones use as shell variables ($DID)
VARS: dict[str, str] = {}


def _run(cmd: str, scratch: Path) -> subprocess.CompletedProcess:
    args = _shrink(shlex.split(cmd)[1:], scratch)
    for k, v in VARS.items():
        args = [a.replace(f"${k}", v) for a in args]
    missing = [a for a in args if a.startswith("$")]
    if missing:
        pytest.fail(f"{cmd}: {missing} come from an earlier example that did not run")
    env = {
        **os.environ,
        "SEASCOPE_DATA_DIR": str(scratch / "seascope-data"),
        "SEASCOPE_BACKEND": "onnxruntime:fp32",
        "SEASCOPE_INTRA_OP_THREADS": "2",
    }
    if SHARED.is_dir() and cmd.removeprefix("seascope ").startswith(SHARED_DEFAULTS):
        env["SEASCOPE_REAL_DEV"] = str(scratch / "mini-real-dev")
    prog = [str(EXE)] if EXE.exists() else [sys.executable, "-m", "app.cli"]
    return subprocess.run(prog + args, cwd=scratch, env=env, capture_output=True, text=True, timeout=300)


def test_the_readme_has_runnable_examples():
    assert len(COMMANDS) >= 25
    assert "seascope version" in COMMANDS
    assert not [c for c in COMMANDS if re.search(r"…|\[--|\{\w+,|\bN\b|\bDIR\b", c) and not _skip_reason(c)], (
        "synopsis lines (placeholders) where a runnable example belongs"
    )


@pytest.mark.parametrize("cmd", COMMANDS)
def test_readme_example(cmd, scratch):
    why = _skip_reason(cmd)
    if why:
        pytest.skip(why)
    res = _run(cmd, scratch)
    assert res.returncode == 0, f"{cmd}\nstdout: {res.stdout[-2000:]}\nstderr: {res.stderr[-3000:]}"
    sub = cmd.removeprefix("seascope ")
    if sub.startswith("datasets import"):
        VARS["DID"] = res.stdout.strip()
        assert re.fullmatch(r"[0-9a-f]{16}", VARS["DID"]), res.stdout
    if (sub.startswith(JSON_OUT) or " --json" in sub) and not sub.startswith("synth realism"):
        try:  # stdout is the JSON alone: tables, progress and logs go to stderr
            json.loads(res.stdout)
        except json.JSONDecodeError as exc:
            pytest.fail(f"{cmd}: stdout is not JSON ({exc}): {res.stdout[:300]!r}")
    if sub.startswith("gestures"):
        assert res.stderr.strip() == "", f"native log noise on stderr: {res.stderr[:500]}"
    if "menu3_sequence --consecutive" in sub:
        assert [(i["mode"], i["menu"]) for i in json.loads(res.stdout)["instructions"]] == [("MENU", 3)]
    if "--tokens docs/examples/tokens.json" in sub:
        assert "STOP HOVER 5 0 GO" in res.stdout
    if sub == "version":
        from app import __version__

        assert res.stdout.strip() == __version__
