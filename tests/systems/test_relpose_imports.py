"""The relative-pose system imports neither synth/ nor mediapipe at module import time."""

import subprocess
import sys


def test_no_synth_or_mediapipe_at_import():
    code = (
        "import sys, app.systems.relative_pose.bench, app.systems.relative_pose.models, "
        "app.systems.relative_pose.pipeline, app.api.routes.pose, app.views.pose_view; "
        "bad = [m for m in ('synth', 'mediapipe') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def test_bench_command_registered():
    import typer
    from typer.testing import CliRunner

    from app.systems.relative_pose.bench import register

    app = typer.Typer()
    register(app)

    @app.command("other")
    def other() -> None:  # a second command keeps typer in multi-command mode
        pass

    r = CliRunner().invoke(app, ["pose", "--help"])
    assert r.exit_code == 0 and "--noise-px" in r.output and "--leader" in r.output
