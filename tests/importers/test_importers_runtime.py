"""Official-weights importer without TensorFlow: hand-made Keras .h5 files, the PyTorch formats,
the registry install, the CLI and its errors (runs in the normal CI)."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from app.importers import keras_graph, official, pytorch_funie
from app.importers.convert import convert_file
from app.importers.errors import ImportWeightsError
from app.importers.registry_install import install

ort = pytest.importorskip("onnxruntime")
SHARED = Path(__file__).resolve().parents[2].parent / "shared"
REF = SHARED / "reference" / "architectures"
DISC_PTH = REF / "funie_gan_discriminator.pytorch_state_dict.pth"


# -- helpers -----------------------------------------------------------------------------------
def write_keras_h5(path: Path, layers: dict[str, dict[str, np.ndarray]], model_config: dict | None = None) -> Path:
    """A Keras-2-style HDF5: weights-only layout, or a full-model save when `model_config` is given."""
    with h5py.File(path, "w") as f:
        root = f
        if model_config is not None:
            f.attrs["model_config"] = json.dumps(model_config).encode()
            root = f.create_group("model_weights")
        root.attrs["layer_names"] = np.array([n.encode() for n in layers])
        root.attrs["keras_version"] = b"2.2.4"
        root.attrs["backend"] = b"tensorflow"
        for name, ws in layers.items():
            g = root.create_group(name)
            g.attrs["weight_names"] = np.array([f"{name}/{k}:0".encode() for k in ws])
            for k, arr in ws.items():
                g.create_dataset(f"{name}/{k}:0", data=arr)
    return path


def random_weights(plan: keras_graph.Plan, seed: int = 0) -> dict[str, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, np.ndarray]] = {}
    for name, (_cls, exp) in plan.expected.items():
        ws = {}
        for k, shape in exp.items():
            if k == "kernel":
                ws[k] = rng.normal(0, 1 / np.sqrt(np.prod(shape[:-1])), shape)
            elif k == "moving_variance":
                ws[k] = rng.uniform(0.5, 2.0, shape)
            elif k == "gamma":
                ws[k] = rng.uniform(0.6, 1.4, shape)
            else:
                ws[k] = rng.normal(0, 0.2, shape)
            ws[k] = ws[k].astype(np.float32)
        out[name] = ws
    return out


def tiny_graph() -> dict:
    """Conv 5×5/2 'same' (pads 1/2) → LeakyReLU → BN → Conv 3×3/2 'same' (0/1, ReLU) → Up2 → concat with
    the first block → ZeroPadding → Conv 4×4/1 'same' (1/2, tanh), Keras-2.2 JSON layout."""

    def layer(cls, name, inputs, **cfg):
        return {
            "class_name": cls,
            "name": name,
            "config": {"name": name, **cfg},
            "inbound_nodes": [[[i, 0, 0, {}] for i in inputs]] if inputs else [],
        }

    conv = dict(padding="same", activation="linear", use_bias=True, data_format="channels_last", dilation_rate=[1, 1])
    layers = [
        layer("InputLayer", "input_1", [], batch_input_shape=[None, 12, 16, 3]),
        layer("Conv2D", "conv2d_1", ["input_1"], filters=4, kernel_size=[5, 5], strides=[2, 2], **conv),
        layer("LeakyReLU", "leaky_re_lu_1", ["conv2d_1"], alpha=0.2),
        layer("BatchNormalization", "batch_normalization_1", ["leaky_re_lu_1"], axis=-1, momentum=0.8, epsilon=0.001),
        layer(
            "Conv2D",
            "conv2d_2",
            ["batch_normalization_1"],
            filters=6,
            kernel_size=[3, 3],
            strides=[2, 2],
            **{**conv, "activation": "relu"},
        ),
        layer("Dropout", "dropout_1", ["conv2d_2"], rate=0.5),
        layer("UpSampling2D", "up_sampling2d_1", ["dropout_1"], size=[2, 2]),
        layer("Concatenate", "concatenate_1", ["up_sampling2d_1", "batch_normalization_1"], axis=-1),
        layer("ZeroPadding2D", "zero_padding2d_1", ["concatenate_1"], padding=[[1, 0], [0, 2]]),
        layer(
            "Conv2D",
            "conv2d_3",
            ["zero_padding2d_1"],
            filters=3,
            kernel_size=[4, 4],
            strides=[1, 1],
            **{**conv, "activation": "tanh"},
        ),
    ]
    return {
        "class_name": "Model",
        "keras_version": "2.2.4",
        "config": {
            "name": "tiny",
            "layers": layers,
            "input_layers": [["input_1", 0, 0]],
            "output_layers": [["conv2d_3", 0, 0]],
        },
    }


def np_conv_same(x: np.ndarray, k: np.ndarray, b: np.ndarray, s: int) -> np.ndarray:
    """NHWC reference with TF 'same' padding written out (out = ceil(in/s), extra pixel bottom/right)."""
    n, h, w, _ = x.shape
    kh, kw, _, cout = k.shape
    pads = []
    for size, kk in ((h, kh), (w, kw)):
        out = -(-size // s)
        total = max((out - 1) * s + kk - size, 0)
        pads.append((total // 2, total - total // 2))
    xp = np.pad(x, ((0, 0), pads[0], pads[1], (0, 0)))
    win = np.lib.stride_tricks.sliding_window_view(xp, (kh, kw), axis=(1, 2))[:, ::s, ::s]  # n,oh,ow,c,kh,kw
    return np.einsum("nyxcij,ijco->nyxo", win, k, optimize=True) + b


def np_tiny(x: np.ndarray, w: dict) -> np.ndarray:
    c1 = np_conv_same(x, w["conv2d_1"]["kernel"], w["conv2d_1"]["bias"], 2)
    a1 = np.where(c1 > 0, c1, 0.2 * c1)
    bn = w["batch_normalization_1"]
    b1 = bn["gamma"] * (a1 - bn["moving_mean"]) / np.sqrt(bn["moving_variance"] + 1e-3) + bn["beta"]
    c2 = np.maximum(np_conv_same(b1, w["conv2d_2"]["kernel"], w["conv2d_2"]["bias"], 2), 0)
    up = c2.repeat(2, axis=1).repeat(2, axis=2)
    cat = np.concatenate([up, b1], axis=-1)
    zp = np.pad(cat, ((0, 0), (1, 0), (0, 2), (0, 0)))
    return np.tanh(np_conv_same(zp, w["conv2d_3"]["kernel"], w["conv2d_3"]["bias"], 1))


def run_onnx(model, *xs: np.ndarray) -> list[np.ndarray]:
    sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    return sess.run(None, {i.name: x for i, x in zip(sess.get_inputs(), xs)})


# -- Keras .h5 ---------------------------------------------------------------------------------
@pytest.mark.parametrize("full_model", [False, True])
def test_tiny_keras_h5_matches_numpy_reference(tmp_path: Path, full_model: bool) -> None:
    cfg = tiny_graph()
    plan = keras_graph.analyse(keras_graph.parse(cfg))
    assert plan.shapes["conv2d_1"] == (4, 6, 8) and plan.shapes["conv2d_3"] == (3, 7, 10)
    w = random_weights(plan, seed=3)
    from app.importers.keras_h5 import read_h5

    h5 = read_h5(write_keras_h5(tmp_path / "tiny.h5", w, cfg if full_model else None))
    assert h5.full_model is full_model
    conv = keras_graph.convert(h5.model_config or cfg, h5)
    pads = {
        n.output[0]: next(list(a.ints) for a in n.attribute if a.name == "pads")
        for n in conv.model.graph.node
        if n.op_type == "Conv"
    }
    assert pads["conv2d_1"] == [1, 1, 2, 2]  # 5×5 stride 2 on even input: 1 top/left, 2 bottom/right
    assert pads["conv2d_2.preact"] == [0, 0, 1, 1]  # 3×3 stride 2: 0 / 1
    assert conv.parameters == sum(a.size for ws in w.values() for a in ws.values())
    x = np.random.default_rng(0).uniform(-1, 1, (1, 12, 16, 3)).astype(np.float32)
    (got,) = run_onnx(conv.model, np.ascontiguousarray(x.transpose(0, 3, 1, 2)))
    ref = np_tiny(x.astype(np.float64), {k: {kk: vv.astype(np.float64) for kk, vv in v.items()} for k, v in w.items()})
    assert got.shape == (1, 3, 7, 10)
    assert np.max(np.abs(got.transpose(0, 2, 3, 1) - ref)) < 1e-5


def test_keras22_name_offset_is_matched_by_creation_order(tmp_path: Path) -> None:
    """The graph says conv2d_1…, the file (a tf.keras session) says conv2d, conv2d_1, … (offset −1)."""
    cfg = tiny_graph()
    plan = keras_graph.analyse(keras_graph.parse(cfg))
    w = random_weights(plan, seed=5)

    def tfkeras_name(n: str) -> str:
        prefix, idx = n.rsplit("_", 1)
        return prefix if idx == "1" else f"{prefix}_{int(idx) - 1}"

    from app.importers.keras_h5 import read_h5

    h5 = read_h5(write_keras_h5(tmp_path / "shifted.h5", {tfkeras_name(k): v for k, v in w.items()}))
    conv = keras_graph.convert(cfg, h5)
    assert any("conv2d" in n and "offset -1" in n for n in conv.notes)
    direct = keras_graph.convert(cfg, w)
    x = np.random.default_rng(1).uniform(-1, 1, (1, 3, 12, 16)).astype(np.float32)
    assert np.array_equal(run_onnx(conv.model, x)[0], run_onnx(direct.model, x)[0])


def test_keras_errors_name_the_layer(tmp_path: Path) -> None:
    cfg = tiny_graph()
    plan = keras_graph.analyse(keras_graph.parse(cfg))
    w = random_weights(plan)
    from app.importers.keras_h5 import read_h5

    missing = {k: v for k, v in w.items() if k != "conv2d_2"}
    with pytest.raises(ImportWeightsError, match="conv2d_2.*missing"):
        keras_graph.convert(cfg, read_h5(write_keras_h5(tmp_path / "missing.h5", missing)))
    bad = {**w, "conv2d_3": {"kernel": np.zeros((3, 3, 10, 3), np.float32), "bias": np.zeros(3, np.float32)}}
    with pytest.raises(ImportWeightsError, match=r"conv2d_3.*kernel.*\(3, 3, 10, 3\).*\(4, 4, 10, 3\)"):
        keras_graph.convert(cfg, read_h5(write_keras_h5(tmp_path / "bad.h5", bad)))
    dense = json.loads(json.dumps(cfg))
    dense["config"]["layers"][5]["class_name"] = "Dense"
    with pytest.raises(ImportWeightsError, match="dropout_1.*'Dense' is not supported"):
        keras_graph.analyse(keras_graph.parse(dense))
    with pytest.raises(ImportWeightsError, match="not an HDF5"):
        from app.importers.keras_h5 import read_h5 as rh

        (tmp_path / "x.h5").write_bytes(b"nope")
        rh(tmp_path / "x.h5")


@pytest.mark.shared
def test_builtin_graphs_equal_the_released_json() -> None:
    if not REF.is_dir():
        pytest.skip(f"{REF} not present")
    keys = (
        "filters",
        "kernel_size",
        "strides",
        "padding",
        "activation",
        "use_bias",
        "epsilon",
        "alpha",
        "size",
        "axis",
        "batch_input_shape",
        "dilation_rate",
        "center",
        "scale",
        "data_format",
    )
    for arch, fname in official.REFERENCE_JSON.items():
        ref = keras_graph.parse((REF / fname).read_text())
        ours = keras_graph.parse(official.GRAPHS[arch]())
        assert (ref.inputs, ref.outputs) == (ours.inputs, ours.outputs)
        r = {lyr.name: lyr for lyr in ref.layers}
        o = {lyr.name: lyr for lyr in ours.layers}
        assert set(r) == set(o), arch
        for name, a in r.items():
            b = o[name]
            assert (a.cls, a.inputs) == (b.cls, b.inputs), name
            for k in keys:
                va, vb = a.config.get(k), b.config.get(k)
                if isinstance(va, float):
                    assert vb == pytest.approx(va, rel=1e-6), (name, k)
                else:
                    assert va == vb, (arch, name, k, va, vb)
            if a.cls == "UpSampling2D":
                assert a.config.get("interpolation", "nearest") == b.config["interpolation"] == "nearest"


def official_funie_h5(tmp_path: Path, seed: int = 0) -> Path:
    cfg = official.GRAPHS["funie-gan-paired"]()
    plan = keras_graph.analyse(keras_graph.parse(cfg))
    assert sum(a.size for ws in random_weights(plan).values() for a in ws.values()) == 4_215_843
    return write_keras_h5(tmp_path / "model_15320_.h5", random_weights(plan, seed))


def test_cli_imports_official_funie_h5_into_the_registry(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from app.cli import _mount_plugins, cli
    from app.inference.registry import Registry

    _mount_plugins()
    h5 = official_funie_h5(tmp_path)
    models = tmp_path / "models"
    runner = CliRunner()
    res = runner.invoke(cli, ["import-weights", str(h5), "--arch", "funie-gan-paired", "--models-dir", str(models)])
    assert res.exit_code == 0, res.output
    card = json.loads((models / "funie-gan-official" / "card.json").read_text())
    assert card["parameters"] == 4_215_843
    assert card["inputs"][0]["value_range"] == [-1.0, 1.0] and card["inputs"][0]["resize"] == "tile"
    assert card["inputs"][0]["network_size"] == [256, 256]
    assert card["training"]["source"] == "official release by the authors (Islam et al.)"
    assert card["license"] == "MIT (FUnIE-GAN / Deep-SESR repositories)"
    reg = Registry(user_dir=models, builtin=False)
    assert reg.ids() == ["funie-gan-official"] and not reg.problems
    rc = reg.card("funie-gan-official")
    assert rc.task == "enhance" and rc.source == "user" and rc.outputs[0].name == "enhanced"
    x = np.random.default_rng(0).uniform(-1, 1, (1, 3, 256, 256)).astype(np.float32)
    sess = ort.InferenceSession(str(models / "funie-gan-official" / "model.onnx"), providers=["CPUExecutionProvider"])
    (y,) = sess.run(None, {"input": x})
    assert y.shape == (1, 3, 256, 256) and np.abs(y).max() <= 1.0
    # an installed id is not silently replaced; --force replaces it atomically
    again = runner.invoke(cli, ["import-weights", str(h5), "--arch", "funie-gan-paired", "--models-dir", str(models)])
    assert again.exit_code == 2 and "--force" in again.output
    forced = runner.invoke(
        cli,
        [
            "import-weights",
            str(h5),
            "--arch",
            "funie-gan-paired",
            "--models-dir",
            str(models),
            "--force",
            "--id",
            "funie-gan-official",
        ],
    )
    assert forced.exit_code == 0, forced.output
    assert sorted(p.name for p in models.iterdir()) == ["funie-gan-official"]


def test_cli_errors_exit_2(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from app.cli import _mount_plugins, cli

    _mount_plugins()
    runner = CliRunner()
    h5 = official_funie_h5(tmp_path)
    models = str(tmp_path / "models")
    res = runner.invoke(cli, ["import-weights", str(h5), "--arch", "funie-gan-x", "--models-dir", models])
    assert res.exit_code == 2 and "unknown --arch 'funie-gan-x'" in res.output
    res = runner.invoke(cli, ["import-weights", str(h5), "--arch", "deep-sesr-2x-1d", "--models-dir", models])
    assert res.exit_code == 2 and "conv2d_1" in res.output  # the SESR graph's layers are not in a FUnIE file
    with h5py.File(h5, "a") as f:
        del f["conv2d_9"]
        names = [n for n in f.attrs["layer_names"] if n != b"conv2d_9"]
        f.attrs["layer_names"] = np.array(names)
    res = runner.invoke(cli, ["import-weights", str(h5), "--arch", "funie-gan-paired", "--models-dir", models])
    assert res.exit_code == 2 and "conv2d" in res.output and "missing" in res.output
    if DISC_PTH.is_file():
        res = runner.invoke(
            cli, ["import-weights", str(DISC_PTH), "--arch", "funie-gan-paired", "--models-dir", models]
        )
        assert res.exit_code == 2 and "funie-gan-pytorch" in res.output
    assert not (tmp_path / "models").exists() or not any((tmp_path / "models").iterdir())


# -- PyTorch .pth ------------------------------------------------------------------------------
@pytest.mark.shared
def test_reference_discriminator_state_dict_converts(tmp_path: Path) -> None:
    if not DISC_PTH.is_file():
        pytest.skip(f"{DISC_PTH} not present")
    sd = pytorch_funie.load_state_dict(DISC_PTH)
    layout = pytorch_funie.discriminator_layout()
    assert len(sd) == len(layout) == 24
    assert {k: tuple(v.shape) for k, v in sd.items()} == layout
    assert pytorch_funie.count_parameters(sd) == 696_672
    assert sd["model.3.num_batches_tracked"].dtype == np.int64 and int(sd["model.3.num_batches_tracked"]) == 951102
    res = convert_file(DISC_PTH, "funie-gan-pytorch")
    assert not res.registered and res.card["parameters"] == 696_672
    rng = np.random.default_rng(0)
    a, c = (rng.uniform(-1, 1, (1, 3, 256, 256)).astype(np.float32) for _ in range(2))
    (y,) = run_onnx(res.model, a, c)
    assert y.shape == (1, 1, 16, 16) and np.isfinite(y).all()
    folder, _ = install(res.model, res.card, tmp_path / "models", registered=False)
    assert (folder / "component.json").is_file() and not (folder / "card.json").exists()
    torch = pytest.importorskip("torch")
    try:
        from training.models.discriminators import FunieDiscriminator
    except ImportError:
        pytest.skip("training package not importable")
    net = FunieDiscriminator().eval()
    net.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in sd.items()}, strict=True)
    with torch.no_grad():
        ref = net(torch.from_numpy(a), torch.from_numpy(c)).numpy()
    assert np.max(np.abs(ref - y)) < 1e-4 * max(1.0, float(np.abs(ref).max()))


def test_pth_reader_matches_torch_zip_and_legacy(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    g = torch.Generator().manual_seed(0)
    base = torch.randn(6, 4, generator=g)
    sd = {
        "a.weight": torch.randn(3, 2, 4, 4, generator=g),
        "a.t": base.t(),  # non-contiguous view
        "a.slice": base[2:5, 1],
        "n": torch.tensor(951102),
        "h": torch.randn(5, generator=g).half(),
        "i": torch.arange(7, dtype=torch.int32),
    }
    for legacy in (False, True):
        p = tmp_path / f"sd_{legacy}.pth"
        torch.save(sd, p, _use_new_zipfile_serialization=not legacy)
        got = pytorch_funie.load_state_dict(p)
        assert list(got) == list(sd)
        for k, v in sd.items():
            assert got[k].dtype == v.numpy().dtype and np.array_equal(got[k], v.numpy()), (legacy, k)
    evil = tmp_path / "evil.pth"

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    torch.save({"x": Evil()}, evil)
    with pytest.raises(ImportWeightsError, match="refused"):
        pytorch_funie.load_state_dict(evil)


def _torch_generator():
    import torch
    from torch import nn

    class Down(nn.Module):
        def __init__(self, cin, cout, bn):
            super().__init__()
            layers = [nn.Conv2d(cin, cout, 4, 2, 1, bias=False)]
            if bn:
                layers.append(nn.BatchNorm2d(cout, momentum=0.8))
            layers.append(nn.LeakyReLU(0.2))
            self.model = nn.Sequential(*layers)

        def forward(self, x):
            return self.model(x)

    class Up(nn.Module):
        def __init__(self, cin, cout):
            super().__init__()
            self.model = nn.Sequential(
                nn.ConvTranspose2d(cin, cout, 4, 2, 1, bias=False),
                nn.BatchNorm2d(cout, momentum=0.8),
                nn.ReLU(inplace=True),
            )

        def forward(self, x, skip):
            return torch.cat((self.model(x), skip), 1)

    class Gen(nn.Module):
        def __init__(self):
            super().__init__()
            for i, (cin, cout, bn) in enumerate(pytorch_funie.GEN_DOWN, 1):
                setattr(self, f"down{i}", Down(cin, cout, bn))
            for i, (cin, cout) in enumerate(pytorch_funie.GEN_UP, 1):
                setattr(self, f"up{i}", Up(cin, cout))
            self.final = nn.Sequential(
                nn.Upsample(scale_factor=2), nn.ZeroPad2d((1, 0, 1, 0)), nn.Conv2d(64, 3, 4, padding=1), nn.Tanh()
            )

        def forward(self, x):
            d1 = self.down1(x)
            d2 = self.down2(d1)
            d3 = self.down3(d2)
            d4 = self.down4(d3)
            d5 = self.down5(d4)
            u = self.up4(self.up3(self.up2(self.up1(d5, d4), d3), d2), d1)
            return self.final(u)

    return Gen()


def test_pytorch_generator_converts_and_matches_torch(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    net = _torch_generator()
    with torch.no_grad():  # trained-looking BN statistics
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.normal_(0, 0.1)
                m.running_var.uniform_(0.5, 2.0)
                m.weight.uniform_(0.6, 1.4)
                m.bias.normal_(0, 0.1)
    net.eval()
    sd = net.state_dict()
    assert {k: tuple(v.shape) for k, v in sd.items()} == pytorch_funie.generator_layout()
    assert sum(v.numel() for k, v in sd.items() if "running" not in k and "num_batches" not in k) == 7_019_587
    pth = tmp_path / "funie_generator.pth"
    torch.save(sd, pth)
    res = convert_file(pth, "funie-gan-pytorch")
    assert res.registered and res.card["id"] == "funie-gan-pytorch-official"
    x = np.random.default_rng(0).uniform(-1, 1, (1, 3, 256, 256)).astype(np.float32)
    (y,) = run_onnx(res.model, x)
    with torch.no_grad():
        ref = net(torch.from_numpy(x)).numpy()
    assert float(ref.std()) > 1e-3
    assert np.max(np.abs(ref - y)) < 1e-4
    bad = dict(sd)
    bad["up2.model.0.weight"] = torch.zeros(512, 128, 4, 4)
    torch.save(bad, pth)
    with pytest.raises(ImportWeightsError, match=r"up2.model.0.weight has shape \(512, 128, 4, 4\)"):
        convert_file(pth, "funie-gan-pytorch")


def test_deep_sesr_card_and_sibling_json(tmp_path: Path) -> None:
    cfg = official.GRAPHS["deep-sesr-2x-1d"]()
    plan = keras_graph.analyse(keras_graph.parse(cfg))
    h5 = write_keras_h5(tmp_path / "deep_sesr_2x_1d.h5", random_weights(plan, seed=2))
    (tmp_path / "deep_sesr_2x_1d.json").write_text(json.dumps(cfg))  # released next to the weights
    res = convert_file(h5, "deep-sesr-2x-1d")
    assert "deep_sesr_2x_1d.json beside the weights" in res.card["training"]["graph"]
    folder, card = install(res.model, res.card, tmp_path / "models")
    from app.inference.registry import Registry

    rc = Registry(user_dir=tmp_path / "models", builtin=False).card("deep-sesr-2x-official")
    assert rc.task == "sesr" and rc.parameters == 2_457_479 and rc.scale == 2
    assert [(o.name, o.kind, o.onnx_output) for o in rc.outputs] == [
        ("enhanced_lr", "image", 0),
        ("sesr", "image", 1),
        ("saliency", "score_map", 2),
    ]
    assert tuple(rc.outputs[2].value_range) == (0.0, 1.0) and rc.inputs[0].network_size == (320, 240)
    import onnx

    m = onnx.load(str(folder / "model.onnx"))
    dims = [[d.dim_value for d in o.type.tensor_type.shape.dim] for o in m.graph.output]
    assert [o.name for o in m.graph.output] == ["enhanced_lr", "sesr", "saliency"]
    assert dims == [[1, 3, 240, 320], [1, 3, 480, 640], [1, 1, 240, 320]]
