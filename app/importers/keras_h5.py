"""Keras HDF5 weights: read them by layer name and match them to a graph's layers.

Layouts handled (architectures.md §1.5):
- weights-only save (`model.save_weights('x.h5')`): root attribute `layer_names`, one group per
  layer with attribute `weight_names` (`conv2d_6/kernel:0`, …);
- full-model save (`model.save('x.h5')`): the same under the group `model_weights`, plus the root
  attribute `model_config` (the model JSON) that `keras_graph` can convert directly.

Matching is **by name**. When the file's auto-generated names do not equal the graph's (a Keras
2.2.x session numbers the first `conv2d` as `conv2d_1`, tf.keras/tf_keras as `conv2d`; a rebuild
in a fresh session restarts the counters), layers are matched within each name prefix in creation
order (the numeric suffix, no suffix = 0) provided the counts agree — e.g. `conv2d_1…conv2d_10` ↔
`conv2d…conv2d_9` (offset −1) or the released `conv2d_6…conv2d_15` ↔ `conv2d_1…conv2d_10`. Every
array's shape is checked against what the graph needs; any mismatch names the layer.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.importers.errors import ImportWeightsError

_SUFFIX = re.compile(r"^(.*?)(?:_(\d+))?$")


def _text(v: Any) -> str:
    if isinstance(v, bytes):
        return v.decode("utf-8")
    if isinstance(v, np.ndarray) and v.shape == ():
        return _text(v.item())
    return str(v)


def _names(attr: Any) -> list[str]:
    if attr is None:
        return []
    return [_text(a) for a in np.atleast_1d(attr)]


def short_name(weight_name: str) -> str:
    """`conv2d_6/kernel:0` → `kernel`; `batch_normalization_4/moving_mean:0` → `moving_mean`."""
    base = weight_name.rsplit("/", 1)[-1]
    return base.split(":", 1)[0]


@dataclass
class H5Weights:
    path: Path
    layers: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # layer → short name → array
    order: dict[str, list[str]] = field(default_factory=dict)  # layer → short names in file order
    model_config: dict[str, Any] | None = None
    keras_version: str = ""
    backend: str = ""
    full_model: bool = False

    def weighted(self) -> list[str]:
        return [n for n, w in self.layers.items() if w]


def read_h5(path: Path) -> H5Weights:
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - h5py is a runtime dependency
        raise ImportWeightsError("h5py is not installed: pip install h5py") from exc
    path = Path(path)
    if not path.is_file():
        raise ImportWeightsError(f"{path}: no such file")
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        raise ImportWeightsError(f"{path}: not an HDF5 file ({exc})") from exc
    with fh:
        out = H5Weights(path=path)
        root = fh
        if "model_weights" in fh:
            root = fh["model_weights"]
            out.full_model = True
        cfg = fh.attrs.get("model_config")
        if cfg is not None:
            try:
                out.model_config = json.loads(_text(cfg))
            except ValueError as exc:
                raise ImportWeightsError(f"{path}: attribute model_config is not JSON ({exc})") from exc
        out.keras_version = _text(root.attrs.get("keras_version", fh.attrs.get("keras_version", "")))
        out.backend = _text(root.attrs.get("backend", fh.attrs.get("backend", "")))
        layer_names = _names(root.attrs.get("layer_names"))
        if not layer_names:
            if not any(isinstance(root[k], h5py.Group) for k in root):
                raise ImportWeightsError(f"{path}: no Keras layer groups (attribute layer_names missing)")
            layer_names = [k for k in root if isinstance(root[k], h5py.Group)]
        for lname in layer_names:
            if lname not in root:
                raise ImportWeightsError(f"{path}: layer {lname!r} is listed in layer_names but has no group")
            g = root[lname]
            wnames = _names(g.attrs.get("weight_names"))
            if not wnames and len(g):  # files without weight_names: every dataset below the group
                wnames = []
                g.visititems(lambda n, obj, acc=wnames: acc.append(n) if isinstance(obj, h5py.Dataset) else None)
            arrays: dict[str, np.ndarray] = {}
            order: list[str] = []
            for wn in wnames:
                try:
                    arr = np.asarray(g[wn])
                except KeyError as e:
                    raise ImportWeightsError(f"{path}: layer {lname!r} lists weight {wn!r} but it is missing") from e
                key = short_name(wn)
                if key in arrays:  # unusual names: keep them apart by position
                    key = f"{key}#{len(order)}"
                arrays[key] = arr
                order.append(key)
            out.layers[lname] = arrays
            out.order[lname] = order
        return out


def _split(name: str) -> tuple[str, int]:
    m = _SUFFIX.match(name)
    assert m is not None
    prefix, idx = m.group(1), m.group(2)
    return prefix, int(idx) if idx is not None else 0


def _pick(
    layer: str,
    cls: str,
    expected: dict[str, tuple[int, ...]],
    arrays: dict[str, np.ndarray],
    order: list[str],
    file_layer: str,
) -> dict[str, np.ndarray]:
    """The arrays the graph needs, by short name (by position when the names are unusual)."""
    if set(expected) <= set(arrays):
        chosen = {k: arrays[k] for k in expected}
    elif len(order) == len(expected):
        chosen = {k: arrays[o] for k, o in zip(expected, order)}
    else:
        raise ImportWeightsError(
            f"layer {layer!r} ({cls}): the weights file's layer {file_layer!r} has {order}, the graph needs "
            f"{list(expected)}"
        )
    for k, shape in expected.items():
        got = tuple(chosen[k].shape)
        if got != tuple(shape):
            raise ImportWeightsError(
                f"layer {layer!r} ({cls}) weight {k!r}: shape mismatch — the weights file ({file_layer!r}) has "
                f"{got}, the graph expects {tuple(shape)}"
            )
    return {k: np.asarray(v, dtype=np.float32) for k, v in chosen.items()}


def match_weights(
    expected: dict[str, tuple[str, dict[str, tuple[int, ...]]]], h5: H5Weights, notes: list[str] | None = None
) -> dict[str, dict[str, np.ndarray]]:
    """Map the graph's weighted layers (`name → (class, {short: shape})`) to the file's arrays.

    Per name prefix: exact names when every one of them is in the file with the right shapes;
    otherwise creation order within the prefix when the counts agree; otherwise an error naming
    the first layer that cannot be found.
    """
    notes = notes if notes is not None else []
    file_layers = h5.weighted()
    by_prefix_graph: dict[str, list[str]] = {}
    for name in expected:
        by_prefix_graph.setdefault(_split(name)[0], []).append(name)
    by_prefix_file: dict[str, list[str]] = {}
    for name in file_layers:
        by_prefix_file.setdefault(_split(name)[0], []).append(name)

    def shapes_ok(gname: str, fname: str) -> bool:
        _, exp = expected[gname]
        arrays = h5.layers.get(fname) or {}
        if set(exp) <= set(arrays):
            return all(tuple(arrays[k].shape) == tuple(s) for k, s in exp.items())
        order = h5.order.get(fname, [])
        return len(order) == len(exp) and all(tuple(arrays[o].shape) == tuple(s) for o, s in zip(order, exp.values()))

    mapping: dict[str, str] = {}
    for prefix, gnames in by_prefix_graph.items():
        if all(g in h5.layers and h5.layers[g] and shapes_ok(g, g) for g in gnames):
            mapping.update({g: g for g in gnames})
            continue
        fnames = by_prefix_file.get(prefix, [])
        gs = sorted(gnames, key=lambda n: _split(n)[1])
        fs = sorted(fnames, key=lambda n: _split(n)[1])
        if len(gs) == len(fs) and gs and all(shapes_ok(g, f) for g, f in zip(gs, fs)):
            mapping.update(dict(zip(gs, fs)))
            offs = sorted({_split(f)[1] - _split(g)[1] for g, f in zip(gs, fs)})
            notes.append(
                f"{prefix}: matched {len(gs)} layers by creation order (name offset "
                f"{offs[0] if len(offs) == 1 else offs}: {gs[0]} ← {fs[0]})"
            )
            continue
        # report the most useful error: a missing name, or a shape mismatch on a present one
        for g in gs:
            cls, exp = expected[g]
            if g in h5.layers and h5.layers[g]:
                _pick(g, cls, exp, h5.layers[g], h5.order[g], g)  # raises with the shapes
            else:
                have = ", ".join(fs[:12]) + (" …" if len(fs) > 12 else "") if fs else "none"
                raise ImportWeightsError(
                    f"layer {g!r} ({cls}) is missing from the weights file {h5.path.name} "
                    f"(its {prefix!r} layers: {have}; graph needs {len(gs)}, file has {len(fs)})"
                )
        raise ImportWeightsError(f"layers {gs}: cannot match the weights file's {fs}")  # pragma: no cover
    return {g: _pick(g, expected[g][0], expected[g][1], h5.layers[f], h5.order[f], f) for g, f in mapping.items()}
