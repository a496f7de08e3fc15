"""Official Keras graphs → our importer → ONNX, numerically equal to Keras (optional CI step).

Skips unless `tensorflow` + `tf_keras` are importable and `../shared/reference` exists. For each
released graph: build it from its JSON with `tf_keras.models.model_from_json`, give every weight
random values (BatchNorm moving mean/variance too, so inference-mode BN is tested), save `.h5`
(weights-only, and a full-model save whose `model_config` the importer reads), import it with
`seascope import-weights`' converter, and require max |ONNX − Keras| < 1e-4 on random inputs for
every output. Run by `.ci/keras_check.sh` in its own venv.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
REF = SHARED / "reference" / "architectures"

tf = pytest.importorskip("tensorflow")
tf_keras = pytest.importorskip("tf_keras")
ort = pytest.importorskip("onnxruntime")
if not REF.is_dir():
    pytest.skip(f"{REF} not present", allow_module_level=True)

from app.importers.convert import convert_file  # noqa: E402
from app.importers.official import REFERENCE_JSON  # noqa: E402
from app.importers.registry_install import install  # noqa: E402

TOL = 1e-4
RESULTS: dict[str, float] = {}


def _randomise(model, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for layer in model.layers:
        ws = layer.get_weights()
        if not ws:
            continue
        names = [w.name.split("/")[-1].split(":")[0] for w in layer.weights]
        new = []
        for name, w in zip(names, ws):
            if name == "kernel":
                fan = np.prod(w.shape[:-1])
                new.append(rng.normal(0, 1.0 / np.sqrt(fan), w.shape))
            elif name == "bias":
                new.append(rng.normal(0, 0.05, w.shape))
            elif name == "gamma":
                new.append(rng.uniform(0.6, 1.4, w.shape))
            elif name == "beta":
                new.append(rng.normal(0, 0.1, w.shape))
            elif name == "moving_mean":
                new.append(rng.normal(0, 0.2, w.shape))
            elif name == "moving_variance":
                new.append(rng.uniform(0.5, 2.0, w.shape))
            else:  # pragma: no cover
                raise AssertionError(f"unexpected weight {layer.name}/{name}")
        layer.set_weights([np.asarray(a, np.float32) for a in new])


@pytest.fixture(scope="module")
def keras_models():
    cache: dict[str, object] = {}

    def get(arch: str):
        if arch not in cache:
            tf_keras.backend.clear_session()
            model = tf_keras.models.model_from_json((REF / REFERENCE_JSON[arch]).read_text())
            _randomise(model, seed=len(cache) + 1)
            cache[arch] = model
        return cache[arch]

    return get


CASES = [
    ("funie-gan-paired", "weights"),
    ("funie-gan-paired", "full"),
    ("funie-gan-unpaired", "weights"),
    ("deep-sesr-2x-1d", "weights"),
]  # the full-model (model_config) path is graph-independent: one FUnIE case covers it


@pytest.mark.shared
@pytest.mark.parametrize("arch,save", CASES)
def test_keras_h5_import_matches_keras(arch: str, save: str, keras_models, tmp_path: Path) -> None:
    model = keras_models(arch)
    h5 = tmp_path / f"{arch}.h5"
    if save == "weights":
        model.save_weights(str(h5))  # weights only: the importer uses its built-in copy of the graph
    else:
        model.save(str(h5), save_format="h5")  # full model: the importer reads the stored model_config
    result = convert_file(h5, arch)
    assert result.card["parameters"] == model.count_params()
    if save == "full":
        assert "model_config" in result.card["training"]["graph"]
    folder, card = install(result.model, result.card, tmp_path / "models")
    sess = ort.InferenceSession(str(folder / "model.onnx"), providers=["CPUExecutionProvider"])
    _, c, h, w = sess.get_inputs()[0].shape
    rng = np.random.default_rng(7)
    n = 2 if arch.startswith("funie") else 1
    worst = 0.0
    for _ in range(n):
        x = rng.uniform(-1, 1, (1, h, w, c)).astype(np.float32)
        ref = model(tf.constant(x), training=False)
        ref = [r.numpy() for r in (ref if isinstance(ref, (list, tuple)) else [ref])]
        got = sess.run(None, {sess.get_inputs()[0].name: np.ascontiguousarray(x.transpose(0, 3, 1, 2))})
        assert len(got) == len(ref) == len(card["outputs"])
        for spec, r in zip(card["outputs"], ref):
            g = got[spec["onnx_output"]].transpose(0, 2, 3, 1)
            assert g.shape == r.shape, (spec["name"], g.shape, r.shape)
            assert float(np.std(r)) > 1e-3, f"{spec['name']}: degenerate reference output"
            diff = float(np.max(np.abs(g - r)))
            worst = max(worst, diff)
            assert diff < TOL, f"{arch} ({save}) output {spec['name']}: max |ONNX − Keras| = {diff:.3g}"
    RESULTS[f"{arch}/{save}"] = worst
    print(f"\n{arch} ({save} save): max |ONNX − Keras| = {worst:.3g}")


def test_report_max_diffs() -> None:
    """Writes the per-graph maxima to $KERAS_CHECK_REPORT when set (keras_check.sh prints them)."""
    if not RESULTS:
        pytest.skip("no equivalence case ran")
    target = os.environ.get("KERAS_CHECK_REPORT")
    if not target:
        pytest.skip("KERAS_CHECK_REPORT not set")
    Path(target).write_text(json.dumps({"tolerance": TOL, "max_abs_diff": RESULTS}, indent=2) + "\n")
