"""`--arch` → converter, and the model-card fields of each released network.

| arch | file | graph | default id | task |
|---|---|---|---|---|
| funie-gan-paired | Keras .h5 | .h5 model_config, `--graph`, `<stem>.json` beside it, else [G] | funie-gan-official | enhance |
| funie-gan-unpaired | Keras .h5 | same | funie-gan-up-official | enhance |
| deep-sesr-2x-1d | Keras .h5 | same | deep-sesr-2x-official | sesr (scale 2) |
| funie-gan-pytorch | PyTorch .pth (generator) | §2.3 layout | funie-gan-pytorch-official | enhance |
| funie-gan-pytorch | PyTorch .pth (discriminator) | §2.4 layout | funie-gan-discriminator-official | (unregistered part) |
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.importers.errors import ImportWeightsError

ARCHES = ("funie-gan-paired", "funie-gan-unpaired", "deep-sesr-2x-1d", "funie-gan-pytorch")
LICENSE = "MIT (FUnIE-GAN / Deep-SESR repositories)"
SOURCE = "official release by the authors (Islam et al.)"
FUNIE_REFS = [
    "Islam, Xia, Sattar. Fast Underwater Image Enhancement for Improved Visual Perception. IEEE RA-L 2020",
    "https://github.com/xahidbuffon/FUnIE-GAN",
]
SESR_REFS = [
    "Islam, Luo, Sattar. Simultaneous Enhancement and Super-Resolution of Underwater Imagery for "
    "Improved Visual Perception. RSS 2020",
    "https://github.com/xahidbuffon/Deep-SESR",
]


@dataclass
class Result:
    """A converted model: ONNX + the card fields (everything but `weights`, filled on install)."""

    model: Any  # onnx.ModelProto
    card: dict[str, Any]
    registered: bool = True  # False: a training-side component (the discriminator), not a serving model
    notes: list[str] = field(default_factory=list)


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _image_input(w: int, h: int) -> dict[str, Any]:
    return {
        "name": "image",
        "kind": "image",
        "shape": "(H, W, 3)",
        "dtype": "uint8",
        "color_order": "RGB",
        "value_range": [-1.0, 1.0],
        "network_size": [w, h],
        "resize": "tile",
    }


def _image_output(name: str, idx: int, desc: str) -> dict[str, Any]:
    return {
        "name": name,
        "kind": "image",
        "shape": "(H, W, 3)" if name != "sesr" else "(2H, 2W, 3)",
        "dtype": "uint8",
        "value_range": [-1.0, 1.0],
        "onnx_output": idx,
        "description": desc,
    }


def _graph_for(arch: str, h5, file: Path, graph: Path | None) -> tuple[dict[str, Any], str]:
    from app.importers import official

    if graph is not None:
        if not Path(graph).is_file():
            raise ImportWeightsError(f"--graph {graph}: no such file")
        return json.loads(Path(graph).read_text(encoding="utf-8")), f"--graph {Path(graph).name}"
    if h5.model_config is not None:
        return h5.model_config, "model_config stored in the .h5 (full-model save)"
    sibling = file.with_suffix(".json")
    if sibling.is_file():
        try:
            cfg = json.loads(sibling.read_text(encoding="utf-8"))
            if isinstance(cfg, dict) and "config" in cfg:
                return cfg, f"{sibling.name} beside the weights"
        except ValueError:
            pass
    return official.GRAPHS[arch](), "built-in copy of the released graph (app/importers/official.py)"


def convert_keras(file: Path, arch: str, graph: Path | None = None) -> Result:
    from app.importers import keras_graph, keras_h5

    h5 = keras_h5.read_h5(file)
    cfg, graph_src = _graph_for(arch, h5, file, graph)
    if arch == "deep-sesr-2x-1d":
        names = ["enhanced_lr", "sesr", "saliency"]
    else:
        names = ["enhanced"]
    plan = keras_graph.analyse(keras_graph.parse(cfg))
    if len(plan.graph.outputs) != len(names):
        raise ImportWeightsError(
            f"--arch {arch} expects {len(names)} output(s) ({', '.join(names)}), the graph "
            f"({graph_src}) has {len(plan.graph.outputs)}: {plan.graph.outputs} — wrong --arch?"
        )
    conv = keras_graph.convert(
        cfg,
        h5,
        output_names=names,
        doc=f"{arch} converted by seascope import-weights",
        metadata={"source_file": file.name, "arch": arch},
    )
    _, H, W = plan.input_shape
    for oname, shape in conv.outputs:
        if oname in ("enhanced", "enhanced_lr") and shape != (3, H, W):
            raise ImportWeightsError(f"output {oname!r}: shape {shape}, expected (3, {H}, {W}) — wrong --arch?")
        if oname == "sesr" and shape != (3, 2 * H, 2 * W):
            raise ImportWeightsError(f"output 'sesr': shape {shape}, expected (3, {2 * H}, {2 * W}) — wrong --arch?")
        if oname == "saliency" and shape != (1, H, W):
            raise ImportWeightsError(f"output 'saliency': shape {shape}, expected (1, {H}, {W}) — wrong --arch?")
    training = {
        "source": SOURCE,
        "source_file": file.name,
        "source_sha256": sha256_of(file),
        "source_format": "keras-h5" + (" (full model)" if h5.full_model else " (weights only)"),
        "keras_version": h5.keras_version,
        "graph": graph_src,
        "converter": "seascope import-weights",
        "name_matching": conv.notes or "exact layer names",
    }
    if arch == "deep-sesr-2x-1d":
        card = {
            "id": "deep-sesr-2x-official",
            "name": "Deep SESR 2× FENet-1d (official weights)",
            "task": "sesr",
            "architecture": "Deep SESR 2× with FENet-1d (released Keras graph, §3.2): 9 residual dense blocks, "
            "global fusion, LR-enhancement, 2× SESR and saliency (AAN) heads",
            "scale": 2,
            "inputs": [_image_input(W, H)],
            "outputs": [
                _image_output("enhanced_lr", 0, "enhanced image at input resolution (conv2d_42, tanh)"),
                _image_output("sesr", 1, "enhanced 2× super-resolved image (conv2d_45, tanh)"),
                {
                    "name": "saliency",
                    "kind": "score_map",
                    "shape": "(H, W)",
                    "dtype": "float32",
                    "value_range": [0.0, 1.0],
                    "onnx_output": 2,
                    "description": "saliency map (conv2d_48, sigmoid)",
                },
            ],
            "references": SESR_REFS,
            "dissertation": "Ch. 6 (Deep SESR)",
        }
    else:
        paired = arch == "funie-gan-paired"
        card = {
            "id": "funie-gan-official" if paired else "funie-gan-up-official",
            "name": f"FUnIE-GAN{'' if paired else '-UP'} (official weights, {'paired' if paired else 'unpaired'})",
            "task": "enhance",
            "architecture": "FUnIE-GAN generator (released Keras graph, §2.1): 5-level U-Net, stride-2 convs "
            "(5×5, 4×4, 4×4, 3×3, 3×3), nearest up-sampling, tanh output",
            "inputs": [_image_input(W, H)],
            "outputs": [_image_output("enhanced", 0, "enhanced RGB image, same size as the input")],
            "references": FUNIE_REFS,
            "dissertation": "Ch. 5 (FUnIE-GAN)",
        }
    card.update(
        {
            "version": "1.0.0",
            "kind": "onnx",
            "parameters": conv.parameters,
            "training": training,
            "license": LICENSE,
            "tile_overlap": 32,
            "notes": f"Converted from the authors' Keras weights by `seascope import-weights --arch {arch}`; "
            f"fixed network size {W}×{H}, larger or smaller images are tiled.",
        }
    )
    return Result(conv.model, card, True, conv.notes)


def convert_pytorch(file: Path) -> Result:
    from app.importers import pytorch_funie as pf

    sd = pf.load_state_dict(file)
    which = pf.detect(sd)
    training = {
        "source": SOURCE,
        "source_file": file.name,
        "source_sha256": sha256_of(file),
        "source_format": "pytorch state dict (read without torch)",
        "converter": "seascope import-weights",
        "state_dict_keys": len(sd),
    }
    card: dict[str, Any]
    if which == "generator":
        model = pf.generator_onnx(sd)
        card = {
            "id": "funie-gan-pytorch-official",
            "name": "FUnIE-GAN (official PyTorch weights)",
            "task": "enhance",
            "architecture": "FUnIE-GAN generator, authors' PyTorch port (§2.3): 4×4 stride-2 convs, transposed-conv "
            "decoder, BatchNorm eps 1e-5",
            "inputs": [_image_input(256, 256)],
            "outputs": [_image_output("enhanced", 0, "enhanced RGB image, same size as the input")],
            "references": FUNIE_REFS,
            "dissertation": "Ch. 5 (FUnIE-GAN)",
        }
        registered = True
    else:
        model = pf.discriminator_onnx(sd)
        card = {
            "id": "funie-gan-discriminator-official",
            "name": "FUnIE-GAN PatchGAN discriminator (official PyTorch)",
            "task": "quality",
            "architecture": "FUnIE-GAN PatchGAN discriminator, authors' PyTorch port (§2.4)",
            "inputs": [
                {
                    "name": "judged",
                    "kind": "image",
                    "shape": "(256, 256, 3)",
                    "value_range": [-1.0, 1.0],
                    "network_size": [256, 256],
                },
                {
                    "name": "condition",
                    "kind": "image",
                    "shape": "(256, 256, 3)",
                    "value_range": [-1.0, 1.0],
                    "network_size": [256, 256],
                },
            ],
            "outputs": [
                {
                    "name": "patch_scores",
                    "kind": "score_map",
                    "shape": "(16, 16)",
                    "dtype": "float32",
                    "onnx_output": 0,
                    "description": "least-squares GAN patch scores (linear)",
                }
            ],
            "references": FUNIE_REFS,
            "dissertation": "Ch. 5 (FUnIE-GAN)",
        }
        registered = False
    card.update(
        {
            "version": "1.0.0",
            "kind": "onnx",
            "parameters": pf.count_parameters(sd),
            "training": training,
            "license": LICENSE,
            "tile_overlap": 32,
            "notes": "Converted from the authors' PyTorch state dict by `seascope import-weights --arch "
            "funie-gan-pytorch`.",
        }
    )
    if not registered:
        card["notes"] += (
            " Training-side component with two inputs (judged image, condition): written beside the "
            "models as component.json, not registered as a serving model."
        )
    return Result(model, card, registered)


def convert_file(file: Path, arch: str, graph: Path | None = None) -> Result:
    file = Path(file)
    if arch not in ARCHES:
        raise ImportWeightsError(f"unknown --arch {arch!r}; choose one of: {', '.join(ARCHES)}")
    if not file.is_file():
        raise ImportWeightsError(f"{file}: no such file")
    if arch == "funie-gan-pytorch":
        if graph is not None:
            raise ImportWeightsError("--graph applies to Keras .h5 files only")
        return convert_pytorch(file)
    import h5py

    with open(file, "rb") as fh:
        head = fh.read(8)
    if not h5py.is_hdf5(file):
        hint = " (a PyTorch checkpoint? use --arch funie-gan-pytorch)" if head[:2] == b"PK" else ""
        raise ImportWeightsError(f"{file.name}: not a Keras HDF5 file{hint}")
    return convert_keras(file, arch, graph)
