"""Packaging (issue 20, item 3): a wheel holds `app` and `synth` only (no top-level `training`),
and ships `static/` and `sample_media/` inside `app`, where `app.core.paths` finds them.

The configuration is read from setup.py / pyproject.toml without building a wheel (a build takes
tens of seconds: the shipped ONNX models are ~46 MB)."""

from __future__ import annotations

import runpy
from pathlib import Path

from app.core import paths

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def _setup_config() -> dict:
    return runpy.run_path(str(ROOT / "setup.py"), run_name="seascope_setup_config")


def test_training_is_not_installed_and_every_app_package_is():
    cfg = _setup_config()
    pkgs = set(cfg["PACKAGES"])
    assert not [p for p in pkgs if p == "training" or p.startswith("training.")]
    assert {"app", "synth"} <= pkgs
    regular = {
        ".".join(f.parent.relative_to(ROOT).parts)
        for top in ("app", "synth")
        for f in (ROOT / top).rglob("__init__.py")
        if "__pycache__" not in f.parts
    }
    assert regular and regular <= pkgs, sorted(regular - pkgs)


def test_static_and_sample_media_are_package_data_of_app():
    cfg = _setup_config()
    assert cfg["BUNDLED"] == {"app.static": "static", "app.sample_media": "sample_media"}
    for pkg, folder in cfg["BUNDLED"].items():
        subdirs = {
            ".".join((pkg, *d.relative_to(ROOT / folder).parts))
            for d in (ROOT / folder).rglob("*")
            if d.is_dir() and "__pycache__" not in d.parts
        }
        assert subdirs <= set(cfg["BUNDLED_PACKAGES"]), sorted(subdirs - set(cfg["BUNDLED_PACKAGES"]))
        assert pkg in cfg["BUNDLED_PACKAGES"] and cfg["PACKAGE_DATA"][pkg] == ["**/*"]
    assert "models/**/*" in cfg["PACKAGE_DATA"]["app"]


def test_pyproject_leaves_packages_to_setup_py():
    # a [tool.setuptools] packages / package-data table would override setup.py's lists
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]
    st = tool.get("setuptools", {})
    assert "packages" not in st and "package-data" not in st and "package-dir" not in st
    assert "ruff" in tool and "mypy" in tool


def test_bundled_prefers_the_packaged_copy(tmp_path):
    pkg = tmp_path / "site" / "app"
    pkg.mkdir(parents=True)
    assert paths.bundled("static", pkg) == tmp_path / "site" / "static"  # a checkout: beside app/
    (pkg / "static").mkdir()
    assert paths.bundled("static", pkg) == pkg / "static"  # a wheel: inside app/


def test_checkout_resolves_to_the_repository_folders():
    assert paths.STATIC_DIR == ROOT / "static" and (paths.STATIC_DIR / "annotate" / "index.html").is_file()
    assert paths.SAMPLE_MEDIA_DIR == ROOT / "sample_media"
    from app.services import SAMPLE_CLIP

    assert SAMPLE_CLIP == ROOT / "sample_media" / "rov_sample.mp4" and SAMPLE_CLIP.is_file()
