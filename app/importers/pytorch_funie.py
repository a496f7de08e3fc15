"""The authors' PyTorch FUnIE-GAN checkpoints (architectures.md §2.3 generator, §2.4 discriminator) → ONNX.

Loading a `.pth` without torch: `load_state_dict` reads both PyTorch serialisations with a
**restricted unpickler** — only `collections.OrderedDict`, `torch._utils._rebuild_tensor_v2` /
`_rebuild_parameter` and the `torch.*Storage` type tags are resolvable, so a checkpoint cannot
run code — and rebuilds every tensor as a numpy array from its storage bytes (dtype, offset, size,
stride):
- zip format (torch ≥ 1.6): `<root>/data.pkl` + one raw little-endian file per storage in
  `<root>/data/<key>` (`<root>/byteorder` honoured);
- legacy format (torch < 1.6): magic number, protocol, sys-info, the pickled dict, the storage key
  list, then each storage as an int64 element count followed by its bytes.
torch is never imported at runtime (it is used only by the tests to cross-check this reader). A
checkpoint that wraps the state dict (`{"state_dict": …}` or `{"model": …}`) is unwrapped.

ONNX layout (NCHW, input in [−1, 1]):
- generator: Conv(k4 s2 p1, no bias) [→ BN eps 1e-5] → LeakyReLU 0.2 ×5 (BN on down2…4);
  ConvTranspose(k4 s2 p1, no bias) → BN → ReLU → concat(decoder, skip) ×4; nearest Up2 →
  ZeroPad2d(1,0,1,0) + Conv(k4, p1) folded into one Conv with pads (2, 2, 1, 1) → tanh;
- discriminator: concat(judged, condition) on channels → 4 × [Conv(k4 s2 p1, bias) [→ BN] →
  LeakyReLU 0.2] → ZeroPad2d(1,0,1,0) + Conv(256→1, k4, p1, no bias) → 16×16 patch scores.
"""

from __future__ import annotations

import io
import pickle
import struct
import zipfile
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np

from app.importers.errors import ImportWeightsError
from app.importers.onnx_build import OnnxBuilder

_DTYPES = {
    "FloatStorage": np.float32,
    "DoubleStorage": np.float64,
    "HalfStorage": np.float16,
    "BFloat16Storage": None,
    "LongStorage": np.int64,
    "IntStorage": np.int32,
    "ShortStorage": np.int16,
    "CharStorage": np.int8,
    "ByteStorage": np.uint8,
    "BoolStorage": np.bool_,
}
_LEGACY_MAGIC = 0x1950A86A20F9469CFC6C


class _StorageType:
    def __init__(self, name: str) -> None:
        if name not in _DTYPES or _DTYPES[name] is None:
            raise ImportWeightsError(f"checkpoint uses unsupported storage type torch.{name}")
        self.dtype = np.dtype(_DTYPES[name])


class _Storage:
    def __init__(self, dtype: np.dtype, data: np.ndarray) -> None:
        self.dtype = dtype
        self.data = data  # 1-D array of the storage's elements


def _rebuild_tensor(
    storage: _Storage, offset: int, size: tuple[int, ...], stride: tuple[int, ...], *_: Any
) -> np.ndarray:
    flat = storage.data
    if not size:
        return np.array(flat[offset], dtype=storage.dtype)
    need = offset + sum((s - 1) * st for s, st in zip(size, stride)) + 1
    if need > flat.size:
        raise ImportWeightsError(f"checkpoint tensor of size {tuple(size)} runs past its storage ({flat.size})")
    view = np.lib.stride_tricks.as_strided(
        flat[offset:], shape=tuple(size), strides=tuple(st * flat.itemsize for st in stride)
    )
    return np.array(view)  # copy: contiguous, owns its memory


def _rebuild_parameter(data: np.ndarray, *_: Any) -> np.ndarray:
    return data


class _Unpickler(pickle.Unpickler):
    def __init__(self, fh: io.BufferedIOBase, load_storage) -> None:
        super().__init__(fh)
        self._load_storage = load_storage

    def find_class(self, module: str, name: str) -> Any:
        if module == "collections" and name == "OrderedDict":
            return OrderedDict
        if module == "torch._utils" and name in ("_rebuild_tensor_v2", "_rebuild_tensor"):
            return _rebuild_tensor
        if module == "torch._utils" and name == "_rebuild_parameter":
            return _rebuild_parameter
        if module == "torch" and name.endswith("Storage"):
            return _StorageType(name)
        raise ImportWeightsError(
            f"checkpoint refers to {module}.{name}: not a plain state dict of tensors "
            "(refused: only tensors and dicts are read)"
        )

    def persistent_load(self, pid: Any) -> Any:
        if not (isinstance(pid, tuple) and pid and pid[0] == "storage"):
            raise ImportWeightsError(f"checkpoint: unexpected persistent id {pid!r}")
        return self._load_storage(pid)


def _load_zip(path: Path) -> Any:
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
        pkl = [n for n in names if n.endswith("data.pkl")]
        if not pkl:
            raise ImportWeightsError(f"{path.name}: zip without data.pkl — not a PyTorch checkpoint")
        root = pkl[0][: -len("data.pkl")]
        order = "little"
        if f"{root}byteorder" in names:
            order = zf.read(f"{root}byteorder").decode().strip() or "little"
        cache: dict[str, _Storage] = {}

        def storage(pid: tuple) -> _Storage:
            _, stype, key, _location, numel = pid[:5]
            if key not in cache:
                dtype = stype.dtype.newbyteorder("<" if order == "little" else ">")
                raw = zf.read(f"{root}data/{key}")
                data = np.frombuffer(raw, dtype=dtype).astype(stype.dtype, copy=False)
                if data.size < int(numel):
                    raise ImportWeightsError(f"{path.name}: storage {key} is truncated")
                cache[key] = _Storage(stype.dtype, data)
            return cache[key]

        return _Unpickler(io.BytesIO(zf.read(pkl[0])), storage).load()


def _load_legacy(path: Path) -> Any:
    raw = path.read_bytes()
    fh = io.BytesIO(raw)

    class _Plain(pickle.Unpickler):
        def find_class(self, module: str, name: str) -> Any:  # header pickles hold only plain data
            raise ImportWeightsError(f"{path.name}: unexpected {module}.{name} in the checkpoint header")

    try:
        magic = _Plain(fh).load()
    except (pickle.UnpicklingError, EOFError, ValueError) as exc:
        raise ImportWeightsError(f"{path.name}: not a PyTorch checkpoint ({exc})") from exc
    if magic != _LEGACY_MAGIC:
        raise ImportWeightsError(f"{path.name}: not a PyTorch checkpoint (bad magic number)")
    _Plain(fh).load()  # protocol version
    _Plain(fh).load()  # sys info
    pending: dict[str, tuple[_StorageType, int, Any]] = {}
    storages: dict[str, _Storage] = {}

    class _Lazy(_Storage):
        def __init__(self, key: str, dtype: np.dtype, view: Any) -> None:
            self.key, self.dtype, self.view = key, dtype, view

    # tensors reference storages that are only read after the main pickle: rebuild in two passes
    def storage(pid: tuple) -> _Storage:
        padded: tuple[Any, ...] = (*pid, None)  # a 5-tuple has no view
        _, stype, key, _location, numel, view = padded[:6]
        pending.setdefault(key, (stype, int(numel), view))
        return _Lazy(key, stype.dtype, view)

    records: list[tuple] = []

    def deferred(st: _Storage, offset: int, size: tuple, stride: tuple, *rest: Any) -> Any:
        rec = ("tensor", st, offset, tuple(size), tuple(stride))
        records.append(rec)
        return rec

    class _Main(_Unpickler):
        def find_class(self, module: str, name: str) -> Any:
            if module == "torch._utils" and name in ("_rebuild_tensor_v2", "_rebuild_tensor"):
                return deferred
            return super().find_class(module, name)

    obj = _Main(fh, storage).load()
    keys = _Plain(fh).load()
    for key in keys:
        stype, numel, _ = pending[key]
        (count,) = struct.unpack("<q", fh.read(8))
        nbytes = count * stype.dtype.itemsize
        storages[key] = _Storage(
            stype.dtype, np.frombuffer(fh.read(nbytes), dtype=stype.dtype.newbyteorder("<")).astype(stype.dtype)
        )

    def resolve(v: Any) -> Any:
        if isinstance(v, tuple) and len(v) == 5 and v[0] == "tensor" and isinstance(v[1], _Lazy):
            lazy = v[1]
            base = storages[lazy.key]
            off = v[2]
            if lazy.view is not None:  # (view_key, offset, size)
                off += int(lazy.view[1])
            return _rebuild_tensor(base, off, v[3], v[4])
        if isinstance(v, dict):
            return type(v)((k, resolve(x)) for k, x in v.items())
        if isinstance(v, list):
            return [resolve(x) for x in v]
        return v

    return resolve(obj)


def load_state_dict(path: Path) -> "OrderedDict[str, np.ndarray]":
    """A `.pth` state dict as `{key: numpy array}` — no torch needed, no code executed."""
    path = Path(path)
    if not path.is_file():
        raise ImportWeightsError(f"{path}: no such file")
    try:
        obj = _load_zip(path) if zipfile.is_zipfile(path) else _load_legacy(path)
    except ImportWeightsError:
        raise
    except Exception as exc:  # any malformed file is the user's input error
        raise ImportWeightsError(
            f"{path.name}: cannot read the PyTorch checkpoint ({type(exc).__name__}: {exc})"
        ) from exc
    for wrapper in ("state_dict", "model", "generator", "net"):
        if isinstance(obj, dict) and wrapper in obj and isinstance(obj[wrapper], dict):
            obj = obj[wrapper]
    if not isinstance(obj, dict) or not all(isinstance(v, np.ndarray) for v in obj.values()):
        raise ImportWeightsError(f"{path.name}: not a state dict of tensors")
    out: OrderedDict[str, np.ndarray] = OrderedDict()
    for k, v in obj.items():
        out[k[len("module.") :] if k.startswith("module.") else k] = v
    return out


# -- layouts -----------------------------------------------------------------------------------
def _bn(prefix: str, c: int) -> dict[str, tuple[int, ...]]:
    return {f"{prefix}.{k}": (c,) for k in ("weight", "bias", "running_mean", "running_var")} | {
        f"{prefix}.num_batches_tracked": ()
    }


GEN_DOWN = [(3, 32, False), (32, 128, True), (128, 256, True), (256, 256, True), (256, 256, False)]
GEN_UP = [(256, 256), (512, 256), (512, 128), (256, 32)]
DISC = [(6, 32, False), (32, 64, True), (64, 128, True), (128, 256, True)]  # model.{0,2,5,8}; BN {3,6,9}


def generator_layout() -> dict[str, tuple[int, ...]]:
    lay: dict[str, tuple[int, ...]] = {}
    for i, (cin, cout, bn) in enumerate(GEN_DOWN, 1):
        lay[f"down{i}.model.0.weight"] = (cout, cin, 4, 4)
        if bn:
            lay |= _bn(f"down{i}.model.1", cout)
    for i, (cin, cout) in enumerate(GEN_UP, 1):
        lay[f"up{i}.model.0.weight"] = (cin, cout, 4, 4)
        lay |= _bn(f"up{i}.model.1", cout)
    lay["final.2.weight"] = (3, 64, 4, 4)
    lay["final.2.bias"] = (3,)
    return lay


def discriminator_layout() -> dict[str, tuple[int, ...]]:
    lay: dict[str, tuple[int, ...]] = {}
    idx = 0
    for cin, cout, bn in DISC:
        lay[f"model.{idx}.weight"] = (cout, cin, 4, 4)
        lay[f"model.{idx}.bias"] = (cout,)
        if bn:
            lay |= _bn(f"model.{idx + 1}", cout)
            idx += 3
        else:
            idx += 2
    lay["model.12.weight"] = (1, 256, 4, 4)
    return lay


def detect(sd: dict[str, np.ndarray]) -> str:
    """'generator' or 'discriminator' from the keys."""
    if any(k.startswith("down1.") for k in sd):
        return "generator"
    if any(k.startswith("model.0.") for k in sd):
        return "discriminator"
    raise ImportWeightsError(
        f"state dict keys {list(sd)[:6]} … match neither the FUnIE-GAN PyTorch generator "
        "(down1…down5, up1…up4, final) nor its discriminator (model.0 … model.12)"
    )


def check_layout(sd: dict[str, np.ndarray], layout: dict[str, tuple[int, ...]], what: str) -> None:
    missing = [k for k in layout if k not in sd]
    extra = [k for k in sd if k not in layout]
    if missing or extra:
        raise ImportWeightsError(
            f"FUnIE-GAN PyTorch {what}: missing keys {missing[:8]}"
            f"{' …' if len(missing) > 8 else ''}; unexpected keys {extra[:8]}"
        )
    for k, shape in layout.items():
        if tuple(sd[k].shape) != tuple(shape):
            raise ImportWeightsError(
                f"FUnIE-GAN PyTorch {what}: {k} has shape {tuple(sd[k].shape)}, expected {tuple(shape)}"
            )


def count_parameters(sd: dict[str, np.ndarray]) -> int:
    return int(
        sum(v.size for k, v in sd.items() if not k.endswith(("running_mean", "running_var", "num_batches_tracked")))
    )


def _f32(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


def _bn_node(b: OnnxBuilder, x: str, sd: dict[str, np.ndarray], prefix: str, eps: float) -> str:
    names = [
        b.const(f"{prefix}.{k}", _f32(sd[f"{prefix}.{k}"])) for k in ("weight", "bias", "running_mean", "running_var")
    ]
    return b.node("BatchNormalization", [x, *names], f"{prefix}.out", epsilon=eps)


def generator_onnx(sd: dict[str, np.ndarray], size: tuple[int, int] = (256, 256), eps: float = 1e-5):
    """The PyTorch generator as ONNX: input `input` (1, 3, H, W) in [−1, 1] → `enhanced` (1, 3, H, W)."""
    check_layout(sd, generator_layout(), "generator")
    h, w = size
    if h % 32 or w % 32:
        raise ImportWeightsError(f"generator input size {h}×{w}: must be a multiple of 32")
    b = OnnxBuilder("funie_gan_generator_pytorch")
    x = "input"
    skips = []
    for i, (_cin, _cout, bn) in enumerate(GEN_DOWN, 1):
        p = f"down{i}.model"
        x = b.node(
            "Conv",
            [x, b.const(f"{p}.0.weight", _f32(sd[f"{p}.0.weight"]))],
            f"{p}.0.out",
            kernel_shape=[4, 4],
            strides=[2, 2],
            pads=[1, 1, 1, 1],
        )
        if bn:
            x = _bn_node(b, x, sd, f"{p}.1", eps)
        x = b.node("LeakyRelu", [x], f"down{i}.out", alpha=0.2)
        skips.append(x)
    for i in range(1, 5):
        p = f"up{i}.model"
        x = b.node(
            "ConvTranspose",
            [x, b.const(f"{p}.0.weight", _f32(sd[f"{p}.0.weight"]))],
            f"{p}.0.out",
            kernel_shape=[4, 4],
            strides=[2, 2],
            pads=[1, 1, 1, 1],
        )
        x = _bn_node(b, x, sd, f"{p}.1", eps)
        x = b.node("Relu", [x], f"{p}.2.out")
        x = b.node("Concat", [x, skips[4 - i]], f"up{i}.out", axis=1)  # u_i ‖ d_(5−i)
    scales = b.const("final.0.scales", np.array([1, 1, 2, 2], np.float32))
    x = b.node(
        "Resize",
        [x, "", scales],
        "final.0.out",
        mode="nearest",
        coordinate_transformation_mode="asymmetric",
        nearest_mode="floor",
    )
    x = b.node(
        "Conv",
        [x, b.const("final.2.weight", _f32(sd["final.2.weight"])), b.const("final.2.bias", _f32(sd["final.2.bias"]))],
        "final.2.out",
        kernel_shape=[4, 4],
        strides=[1, 1],
        pads=[2, 2, 1, 1],
    )
    b.node("Tanh", [x], "enhanced")
    return b.model(
        [("input", [1, 3, h, w])],
        [("enhanced", [1, 3, h, w])],
        doc="FUnIE-GAN generator (authors' PyTorch layout), converted by seascope.importers",
    )


def discriminator_onnx(sd: dict[str, np.ndarray], size: tuple[int, int] = (256, 256), eps: float = 1e-5):
    """The PyTorch PatchGAN discriminator as ONNX: `judged`, `condition` (1, 3, H, W) → `patch_scores`."""
    check_layout(sd, discriminator_layout(), "discriminator")
    h, w = size
    b = OnnxBuilder("funie_gan_discriminator_pytorch")
    x = b.node("Concat", ["judged", "condition"], "model.input", axis=1)
    idx = 0
    for _cin, _cout, bn in DISC:
        x = b.node(
            "Conv",
            [
                x,
                b.const(f"model.{idx}.weight", _f32(sd[f"model.{idx}.weight"])),
                b.const(f"model.{idx}.bias", _f32(sd[f"model.{idx}.bias"])),
            ],
            f"model.{idx}.out",
            kernel_shape=[4, 4],
            strides=[2, 2],
            pads=[1, 1, 1, 1],
        )
        if bn:
            x = _bn_node(b, x, sd, f"model.{idx + 1}", eps)
        x = b.node("LeakyRelu", [x], f"model.{idx + (2 if bn else 1)}.out", alpha=0.2)
        idx += 3 if bn else 2
    b.node(
        "Conv",
        [x, b.const("model.12.weight", _f32(sd["model.12.weight"]))],
        "patch_scores",
        kernel_shape=[4, 4],
        strides=[1, 1],
        pads=[2, 2, 1, 1],
    )
    oh, ow = h // 16, w // 16
    return b.model(
        [("judged", [1, 3, h, w]), ("condition", [1, 3, h, w])],
        [("patch_scores", [1, 1, oh, ow])],
        doc="FUnIE-GAN PatchGAN discriminator (authors' PyTorch layout), converted by seascope.importers",
    )
