"""Dataset writers in the dissertation's layouts, plus a manifest with every parameter.

Layouts (``root/`` ...):

* ``euvp``    ``trainA/NAME.jpg`` (degraded) and ``trainB/NAME.jpg`` (clean) -- EUVP paired folders.
* ``ufo120``  ``lrd/NAME.jpg`` (degraded, 7x7 GB + BD at ``factor``), ``hr/NAME.jpg`` (clean HR),
  ``mask/NAME.png`` (saliency, 0/255: HD, RO, FV, WR).
* ``usr248``  ``hr/NAME.png`` and ``lr_2x/``, ``lr_4x/``, ``lr_8x/`` (clean renders; ``factors``).
* ``suim``    ``images/NAME.jpg`` (degraded) and ``masks/NAME.bmp`` (official SUIM RGB codes).
* ``saliency`` ``images/NAME.jpg`` (degraded) and ``masks/NAME.png`` (0/255).
* ``full``    ``NAME/{clean,degraded}.png, depth.png`` (uint16 millimetres, 0 = open water),
  ``classes.bmp`` (SUIM RGB), ``saliency.png``, ``instances.png`` (uint16) and the sample's JSON
  entry; stereo / multi-view samples get one sub-folder per view.

``manifest.json`` at the root: ``{"layout", "version", "generator": {...}, "samples": [{"name",
"files", ...every Sample.manifest() field}]}``. :func:`read_dataset` reads any layout back.
"""

from __future__ import annotations

import json
import zlib
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from synth.datasets import make_lr
from synth.samples import MultiViewSample, Sample, StereoSample, suim_rgb

__all__ = ["LAYOUTS", "DatasetWriter", "write_sample_full", "read_dataset", "MANIFEST_VERSION"]

LAYOUTS = ("euvp", "ufo120", "usr248", "suim", "saliency", "full")
MANIFEST_VERSION = 1


def _imwrite(path: Path, img: np.ndarray, quality: int = 95) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    arr = img[..., ::-1] if img.ndim == 3 else img
    params = [cv2.IMWRITE_JPEG_QUALITY, quality] if path.suffix.lower() in (".jpg", ".jpeg") else []
    if not cv2.imwrite(str(path), np.ascontiguousarray(arr), params):
        raise OSError(f"could not write {path}")
    return path.name


def _imread(path: Path, unchanged: bool = False) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED if unchanged else cv2.IMREAD_COLOR)
    if img is None:
        raise OSError(f"could not read {path}")
    if img.ndim == 3:
        img = np.ascontiguousarray(img[..., ::-1])
    return img


def write_sample_full(s: Sample, d: Path) -> dict[str, str]:
    """All layers of one view into folder ``d``; returns the file map."""
    d.mkdir(parents=True, exist_ok=True)
    files = {
        "clean": _imwrite(d / "clean.png", s.clean),
        "degraded": _imwrite(d / "degraded.png", s.degraded),
        "depth": _imwrite(d / "depth.png", np.clip(np.round(s.depth * 1000), 0, 65535).astype(np.uint16)),
        "classes": _imwrite(d / "classes.bmp", suim_rgb(s.classes)),
        "saliency": _imwrite(d / "saliency.png", s.saliency * 255),
        "instances": _imwrite(d / "instances.png", s.instances.astype(np.uint16)),
    }
    (d / "sample.json").write_text(json.dumps({**s.manifest(), "files": files}))
    return files


class DatasetWriter:
    """Write samples into ``root`` in ``layout``; call :meth:`close` (or use ``with``) to write the manifest."""

    def __init__(
        self,
        root: str | Path,
        layout: str,
        generator: dict[str, Any] | None = None,
        factor: int = 2,
        factors: tuple[int, ...] = (2, 4, 8),
        order: str = "U",
    ) -> None:
        if layout not in LAYOUTS:
            raise ValueError(f"unknown layout {layout!r}; choose from {', '.join(LAYOUTS)}")
        self.root, self.layout = Path(root), layout
        self.factor, self.factors, self.order = factor, tuple(factors), order
        self.generator = dict(generator or {})
        self.entries: list[dict] = []
        self.root.mkdir(parents=True, exist_ok=True)

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def add(self, sample, name: str | None = None) -> dict:
        name = name or f"{len(self.entries):05d}"
        r = self.root
        if isinstance(sample, (StereoSample, MultiViewSample)):
            if self.layout != "full":
                raise ValueError("stereo / multi-view samples need the 'full' layout")
            views = (
                {"left": sample.left, "right": sample.right}
                if isinstance(sample, StereoSample)
                else {
                    "leader_left": sample.leader.left,
                    "leader_right": sample.leader.right,
                    **{f"follower_{k}": f for k, f in enumerate(sample.followers)},
                }
            )
            files = {k: write_sample_full(v, r / name / k) for k, v in views.items()}
            entry = {"name": name, "files": files, **sample.manifest()}
        else:
            s: Sample = sample
            rng = np.random.default_rng([zlib.crc32(name.encode()), len(self.entries)])
            if self.layout == "euvp":
                files = {
                    "A": "trainA/" + _imwrite(r / "trainA" / f"{name}.jpg", s.degraded),
                    "B": "trainB/" + _imwrite(r / "trainB" / f"{name}.jpg", s.clean),
                }
            elif self.layout == "ufo120":
                files = {
                    "lrd": "lrd/"
                    + _imwrite(r / "lrd" / f"{name}.jpg", make_lr(s.degraded, self.factor, self.order, rng)),
                    "hr": "hr/" + _imwrite(r / "hr" / f"{name}.jpg", s.clean),
                    "mask": "mask/" + _imwrite(r / "mask" / f"{name}.png", s.saliency * 255),
                }
            elif self.layout == "usr248":
                files = {"hr": "hr/" + _imwrite(r / "hr" / f"{name}.png", s.clean)}
                for f in self.factors:
                    files[f"lr_{f}x"] = f"lr_{f}x/" + _imwrite(
                        r / f"lr_{f}x" / f"{name}.png", make_lr(s.clean, f, self.order, rng)
                    )
            elif self.layout == "suim":
                files = {
                    "image": "images/" + _imwrite(r / "images" / f"{name}.jpg", s.degraded),
                    "mask": "masks/" + _imwrite(r / "masks" / f"{name}.bmp", suim_rgb(s.classes)),
                }
            elif self.layout == "saliency":
                files = {
                    "image": "images/" + _imwrite(r / "images" / f"{name}.jpg", s.degraded),
                    "mask": "masks/" + _imwrite(r / "masks" / f"{name}.png", s.saliency * 255),
                }
            else:
                files = {k: f"{name}/{v}" for k, v in write_sample_full(s, r / name).items()}
            entry = {"name": name, "files": files, **s.manifest()}
        self.entries.append(entry)
        return entry

    def close(self) -> Path:
        m = {
            "layout": self.layout,
            "version": MANIFEST_VERSION,
            "generator": self.generator,
            "lr": {"factor": self.factor, "factors": list(self.factors), "order": self.order, "kernel": [7, 7]},
            "samples": self.entries,
        }
        p = self.root / "manifest.json"
        tmp = p.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(m))
        tmp.replace(p)
        return p


def read_dataset(root: str | Path) -> tuple[dict, list[dict[str, np.ndarray]]]:
    """Read a written dataset back: ``(manifest, [ {file key: array} per sample ])``. Masks come
    back as written (SUIM RGB, 0/255 saliency); depth as uint16 millimetres."""
    root = Path(root)
    man = json.loads((root / "manifest.json").read_text())
    out = []
    for e in man["samples"]:
        arrays: dict[str, np.ndarray] = {}
        files = e["files"]
        if man["layout"] == "full" and files and isinstance(next(iter(files.values())), dict):
            for view, fm in files.items():
                for k, f in fm.items():
                    arrays[f"{view}/{k}"] = _imread(
                        root / e["name"] / view / f, unchanged=k in ("depth", "instances", "saliency")
                    )
        else:
            for k, f in files.items():
                arrays[k] = _imread(
                    root / f, unchanged=k in ("depth", "instances", "saliency", "mask") and not f.endswith(".bmp")
                )
        out.append(arrays)
    return man, out
