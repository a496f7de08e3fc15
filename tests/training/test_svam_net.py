"""SVAM-Net (Ch. 7): parameter counts vs architectures.md §6.3, shapes, inference branches, losses."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from training import losses_saliency as L  # noqa: E402
from training.models.common import count_params  # noqa: E402
from training.models.svam_net import SvamLight, SvamNet, SvamTopDown, init_weights, postprocess  # noqa: E402


@pytest.fixture(scope="module")
def full():
    return SvamNet(1.0)


def test_param_counts_match_the_published_graphs(full):
    assert count_params(full) == 29_107_908  # 4 outputs, as trained
    assert sum(p.numel() for p in full.parameters()) == 29_104_324  # trainable
    assert count_params(SvamTopDown(full)) == 24_973_121  # e1:5 → SAM_td → RRM
    assert count_params(SvamLight(full)) == 16_486_977  # e1:5 (to conv5_3) → SAM_bu
    # pre-training model = backbone + d5..d2 + the 193-parameter 1×1 head (not part of SVAM-Net)
    td = full.sam_td
    pre = count_params(full.backbone) + sum(count_params(m) for m in (td.d5, td.d4, td.d3, td.d2)) + 193
    assert pre == 24_011_649


def test_shapes_and_branches_share_weights():
    torch.manual_seed(0)
    net = SvamNet(0.25)
    init_weights(net)
    net.eval()
    x = torch.randn(2, 3, 64, 96)
    with torch.no_grad():
        out = net(x)
        assert {k: tuple(v.shape) for k, v in out.items()} == {k: (2, 1, 64, 96) for k in ("aux", "bu", "td", "tdr")}
        td = SvamTopDown(net, post=False)(x)
        bu = SvamLight(net, post=False)(x)
        assert torch.allclose(td, torch.sigmoid(out["tdr"]), atol=1e-6)
        assert torch.allclose(bu, torch.sigmoid(out["bu"]), atol=1e-6)
        assert torch.allclose(net.pretrain_forward(x), out["td"], atol=1e-6)
        y = SvamLight(net)(x)
    assert float(y.min()) >= 0 and float(y.amax(dim=(1, 2, 3)).min()) == pytest.approx(1.0, abs=1e-5)


def test_postprocess_floor_and_max_normalisation():
    p = torch.tensor([0.1, 0.19, 0.2, 0.4]).view(1, 1, 2, 2)
    q = postprocess(p).flatten().tolist()
    assert q[:2] == [0.0, 0.0] and q[2] == pytest.approx(0.5, abs=1e-6) and q[3] == pytest.approx(1.0, abs=1e-6)


def test_bce_and_wce_known_values():
    z = torch.zeros(1, 1, 4, 4)
    assert float(L.bce(z, torch.ones_like(z))) == pytest.approx(math.log(2), abs=1e-6)
    assert float(L.wce(z, torch.ones_like(z))) == pytest.approx(1.12 * math.log(2), abs=1e-6)
    assert float(L.wce(z, torch.zeros_like(z))) == pytest.approx(math.log(2), abs=1e-6)  # negatives unweighted
    s = torch.full((1, 1, 2, 2), 2.0)
    assert float(L.bce(s, torch.zeros_like(s))) == pytest.approx(math.log(1 + math.e**2), abs=1e-5)


def test_laplacian_edge_map_known_values():
    y = torch.zeros(1, 1, 5, 5)
    y[0, 0, 2, 2] = 1.0
    e = L.edge_map(y)[0, 0]
    assert float(e[2, 2]) == pytest.approx(math.tanh(8.0), abs=1e-6)
    assert float(e[1, 1]) == pytest.approx(math.tanh(1.0), abs=1e-6)  # |tanh(-1)|
    assert float(e[0, 0]) == 0.0
    assert float(L.edge_map(y, "relu")[0, 0, 1, 1]) == 0.0  # the code's ReLU drops the negative side
    const = torch.ones(1, 1, 6, 6)
    assert float(L.edge_map(const)[0, 0, 2:4, 2:4].abs().max()) == 0.0  # flat interior has no edge
    with pytest.raises(ValueError):
        L.edge_map(y, "sobel")


def test_ble_is_small_for_a_matching_prediction_and_large_otherwise():
    y = torch.zeros(1, 1, 16, 16)
    y[..., 4:12, 4:12] = 1.0
    good = (y * 2 - 1) * 12.0  # logits of a near-perfect map
    bad = -good
    assert float(L.ble(good, y)) < float(L.ble(bad, y))
    assert float(L.wce(good, y)) < 1e-4


def test_e2e_loss_weights():
    torch.manual_seed(0)
    y = (torch.rand(2, 1, 8, 8) > 0.5).float()
    logits = {k: torch.randn(2, 1, 8, 8) for k in ("aux", "bu", "td", "tdr")}
    t = L.e2e_loss(logits, y)
    expect = (
        0.5 * t["aux_bce"]
        + 1.0 * (0.7 * t["bu_wce"] + 0.3 * t["bu_ble"])
        + 2.0 * (0.7 * t["td_wce"] + 0.3 * t["td_ble"])
        + 4.0 * t["tdr_bce"]
    )
    assert float(t["total"]) == pytest.approx(float(expect), rel=1e-6)
    assert float(t["aux_bce"]) == pytest.approx(float(L.bce(logits["aux"], y)), rel=1e-6)
    assert float(L.pretrain_loss(logits["td"], y)["total"]) == pytest.approx(float(L.bce(logits["td"], y)), rel=1e-6)


def test_one_training_step_reduces_the_loss():
    torch.manual_seed(0)
    net = SvamNet(0.125)
    init_weights(net)
    x = torch.randn(1, 3, 32, 32)
    y = torch.zeros(1, 1, 32, 32)
    y[..., 8:24, 8:24] = 1.0
    opt = torch.optim.Adam(net.parameters(), 3e-4, betas=(0.5, 0.999))
    first = None
    for _ in range(3):
        loss = L.e2e_loss(net(x), y)["total"]
        first = first if first is not None else float(loss.detach())
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        assert float(L.e2e_loss(net(x), y)["total"]) < first


def test_suim_saliency_configuration():
    from training.svam_train import suim_saliency

    # colours: BW black, HD blue, PF green, WR cyan, RO red, RI magenta, FV yellow, SR white
    cols = np.array(
        [
            [0, 0, 0],
            [0, 0, 255],
            [0, 255, 0],
            [0, 255, 255],
            [255, 0, 0],
            [255, 0, 255],
            [255, 255, 0],
            [255, 255, 255],
        ],
        np.uint8,
    )[None]
    assert suim_saliency(cols)[0].tolist() == [0, 1, 0, 1, 1, 0, 1, 0]


def test_batches_and_crops_keep_binary_masks():
    from training.svam_train import Batches, object_crop

    rng = np.random.default_rng(0)
    x = rng.integers(0, 256, (3, 40, 40, 3), dtype=np.uint8)
    y = np.zeros((3, 40, 40), np.uint8)
    y[:, 10:14, 20:26] = 1
    img, m = object_crop(x[0], y[0], 32, rng)
    assert img.shape == (32, 32, 3) and m.shape == (32, 32) and set(np.unique(m)) <= {0, 1}
    assert m.mean() > y[0].mean()  # zoomed on the object
    real = [(rng.integers(0, 256, (30, 50, 3), dtype=np.uint8), (rng.random((30, 50)) > 0.5).astype(np.uint8))]
    xb, yb = Batches(x, y, real, 32, 0.5, 0, zoom_share=0.5)(6)
    assert xb.shape == (6, 3, 32, 32) and xb.dtype == np.float32 and -1.0 <= xb.min() and xb.max() <= 1.0
    assert yb.shape == (6, 1, 32, 32) and set(np.unique(yb)) <= {0.0, 1.0}


def test_train_saliency_runs_and_resumes(tmp_path, monkeypatch):
    import csv

    import training.svam_train as T

    rng = np.random.default_rng(0)
    x = rng.integers(0, 256, (4, 32, 32, 3), dtype=np.uint8)
    y = np.zeros((4, 32, 32), np.uint8)
    y[:, 8:20, 8:20] = 1
    monkeypatch.setattr(T, "synth_cache", lambda *a, **k: (x, y))
    monkeypatch.setattr(T, "real_suim_items", lambda: [])
    monkeypatch.setattr(T, "ufo_eval_items", lambda size: [])
    kw = dict(
        stage="e2e",
        out=tmp_path / "run",
        init=None,
        batch=2,
        size=32,
        width=0.125,
        lr=0.0,
        n_synth=4,
        real_share=0.0,
        zoom_share=0.5,
        edge="abs",
        seed=0,
        threads=1,
        max_minutes=0.0,
        ckpt_every=1,
        val_every=0,
        cache=tmp_path,
    )
    T.train_saliency(steps=2, resume=False, **kw)
    T.train_saliency(steps=3, resume=True, **kw)
    rows = list(csv.DictReader(open(tmp_path / "run" / "log.csv")))
    assert [int(r["step"]) for r in rows] == [1, 2, 3]
    assert {"total", "aux_bce", "bu_wce", "bu_ble", "td_wce", "td_ble", "tdr_bce"} <= set(rows[0])
    ck = torch.load(tmp_path / "run" / "final.pt", weights_only=False)
    assert ck["step"] == 3 and ck["config"]["steps_done"] == 3
    assert (tmp_path / "run" / "loss.png").is_file()
