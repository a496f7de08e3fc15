import subprocess
import sys
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from synth.scene.diver import DiverStyle, diver_skeleton
from synth.video import SequenceConfig, render_sequence

ROOT = Path(__file__).resolve().parents[2]


def test_flippers_oscillate_at_the_kick_frequency():
    st = DiverStyle(kick_hz=1.6)
    a = [diver_skeleton(st, t)[0][10] for t in np.linspace(0, 2, 81)]
    z = np.array(a)[:, 2]
    assert z.max() - z.min() > 0.1
    j0, _ = diver_skeleton(st, 0.3)
    j1, _ = diver_skeleton(st, 0.3 + 1 / 1.6)
    assert np.allclose(j0, j1, atol=1e-9)
    half, _ = diver_skeleton(st, 0.3 + 0.5 / 1.6)
    assert not np.allclose(j0[10], half[10], atol=1e-3)


def test_sequence_is_deterministic_and_coherent():
    cfg = SequenceConfig(seconds=0.2, fps=15, size=(96, 72), seed=3)
    a = [s for _, s in render_sequence(cfg)]
    b = [s for _, s in render_sequence(cfg)]
    assert len(a) == 3
    for x, y in zip(a, b):
        assert np.array_equal(x.degraded, y.degraded) and np.array_equal(x.instances, y.instances)
    # consecutive frames are similar (temporal coherence) but not identical
    d = np.abs(a[0].clean.astype(int) - a[1].clean.astype(int)).mean()
    assert 0 < d < 25


def test_synth_cli_enhance(tmp_path):
    from synth.cli import synth_cli

    r = CliRunner().invoke(
        synth_cli, ["enhance", "--n", "2", "--out", str(tmp_path), "--size", "64x48", "--water", "jerlov:II"]
    )
    assert r.exit_code == 0, r.output
    assert len(list((tmp_path / "trainA").glob("*.jpg"))) == 2
    assert '"jerlov": "II"' in (tmp_path / "manifest.json").read_text()
    bad = CliRunner().invoke(synth_cli, ["enhance", "--out", str(tmp_path), "--water", "jerlov:ZZ"])
    assert bad.exit_code != 0


def test_app_does_not_import_synth_at_import_time():
    code = "import sys, app.views.synthetic, app.cli; print(any(m == 'synth' or m.startswith('synth.') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
