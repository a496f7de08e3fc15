import numpy as np

from app.systems.saliency.roi import contour_rois, meanshift_rois
from app.systems.saliency.spectral_residual import spectral_residual


def _scene():
    rng = np.random.default_rng(0)
    img = np.full((120, 160, 3), 90, np.uint8) + rng.integers(0, 6, (120, 160, 3)).astype(np.uint8)
    img[40:70, 100:130] = (250, 220, 40)  # one conspicuous object
    return img


def test_spectral_residual_peaks_on_the_object():
    sal = spectral_residual(_scene())
    assert sal.shape == (120, 160) and sal.dtype == np.float32 and 0 <= sal.min() and sal.max() <= 1
    assert sal[40:70, 100:130].mean() > 3 * sal[:, :60].mean()


def test_rois_find_two_blobs_largest_first():
    sal = np.zeros((100, 200), np.float32)
    sal[10:40, 10:50] = 1.0  # big
    sal[60:80, 150:170] = 0.9  # small
    for boxes in (meanshift_rois(sal, bandwidth=30), contour_rois(sal)):
        assert len(boxes) == 2
        x, y, w, h = boxes[0]
        assert (x, y) == (10, 10) and (w, h) == (40, 30)
        assert boxes[1][0] == 150
    assert meanshift_rois(np.zeros((50, 50), np.float32)) == []


def test_guided_pipelines_run_and_report():
    from app.frames import Frame
    from app.inference.registry import Registry
    from app.pipeline.registry import Pipelines

    pipes = Pipelines(Registry())
    img = _scene()
    # the classical saliency stage (learned SVAM-Net models, when shipped, are auto-picked first)
    res = pipes.build("roi-enhance", {"roi-enhance": {"saliency": "spectral-residual"}}).process(Frame(img))
    out = res.outputs
    assert out["enhanced"].shape == img.shape and 0 < out["enhanced_share"] < 1
    x, y, w, h = out["rois"][0]["box"]
    assert x <= 100 and y <= 40 and x + w >= 130 and y + h >= 70  # the RoI covers the object
    res = pipes.build("roi-sesr", {"roi-sesr": {"saliency": "spectral-residual"}}).process(Frame(img))
    bx = res.outputs["roi"]["box"]
    assert res.outputs["sesr"].shape[0] == bx[3] * res.outputs["roi"]["scale"]
    run = pipes.build(
        "on-demand-enhance", {"on-demand-enhance": {"quality": "uiqm", "uiqm_low": 100.0, "uiqm_high": 200.0}}
    )
    r1 = run.process(Frame(img))
    assert r1.outputs["enhancing"] == 1 and not np.array_equal(r1.outputs["enhanced"], img)
    run = pipes.build(
        "on-demand-enhance", {"on-demand-enhance": {"quality": "uiqm", "uiqm_low": -100.0, "uiqm_high": -50.0}}
    )
    r2 = run.process(Frame(img))
    assert r2.outputs["enhancing"] == 0 and np.array_equal(r2.outputs["enhanced"], img)


def test_on_demand_gate_uses_the_quality_cards_operating_threshold():
    from app.frames import Frame
    from app.inference.card import ModelCard, OutputSpec
    from app.inference.classical import FunctionModel
    from app.inference.registry import Registry
    from app.pipeline.registry import Pipelines

    reg = Registry()
    card = ModelCard(
        id="q-fake",
        name="fake quality",
        task="quality",
        kind="classical",
        outputs=[OutputSpec(name="quality", kind="scalar")],
        operating_threshold={"youden_j_real_dev_euvp": 0.3},
    )
    score = {"q": 0.0}
    reg.register(card, lambda: FunctionModel(card, lambda img: {"quality": score["q"]}), origin="test")
    run = Pipelines(reg).build(
        "on-demand-enhance", {"on-demand-enhance": {"quality": "q-fake", "enhancer": "gw-clahe"}}
    )
    img = _scene()
    seq = []
    for q in (0.5, 0.27, 0.32, 0.34, 0.36, 0.2):  # gate at 0.3 ± 0.05: on below 0.25, off above 0.35
        score["q"] = q
        seq.append(run.process(Frame(img)).outputs["enhancing"])
    assert seq == [0, 0, 0, 0, 0, 1]
    for q, want in ((0.24, 1), (0.3, 1), (0.34, 1), (0.36, 0)):
        score["q"] = q
        assert run.process(Frame(img)).outputs["enhancing"] == want
