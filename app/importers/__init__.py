"""Importers for the authors' released checkpoints (Keras `.h5`, PyTorch `.pth`) → ONNX + model card.

Runtime code: numpy, h5py and onnx only (no torch, no tensorflow).

- `keras_h5`       — read a Keras HDF5 weights file (weights-only or full-model save) by layer name,
                     with the Keras-2.2 `_1` auto-name offset handled;
- `keras_graph`    — Keras model JSON (functional `Model` config) + weights → ONNX (NCHW);
- `official`       — the three released Keras graphs (FUnIE-GAN paired/unpaired, Deep SESR 2×
                     FENet-1d) rebuilt as configs, for weights-only files that come without a JSON;
- `pytorch_funie`  — the authors' PyTorch FUnIE-GAN state dicts (generator, discriminator) → ONNX;
                     `.pth` files are read by a restricted unpickler (no torch, no code execution);
- `convert`        — `--arch` → converter + model card fields;
- `registry_install` — write `<models_dir>/<id>/{model.onnx,card.json}` atomically;
- `cli`            — `seascope import-weights`.
"""

from app.importers.errors import ImportWeightsError

__all__ = ["ImportWeightsError"]
