"""Where the bundled folders are: `static/` (web assets) and `sample_media/` (demo footage).

In a source checkout (and an editable install) they sit at the repository root beside `app/`;
a wheel ships them inside the package as `app/static` and `app/sample_media` (see setup.py).
`bundled()` returns the packaged copy when there is one, else the checkout's.
"""

from __future__ import annotations

from pathlib import Path

#: the `app` package folder
PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: the repository root in a checkout (site-packages in a wheel install)
CHECKOUT_DIR = PACKAGE_DIR.parent


def bundled(name: str, package_dir: Path = PACKAGE_DIR) -> Path:
    """`package_dir / name` when it exists (wheel install), else `package_dir.parent / name` (checkout)."""
    inside = package_dir / name
    return inside if inside.is_dir() else package_dir.parent / name


STATIC_DIR = bundled("static")
SAMPLE_MEDIA_DIR = bundled("sample_media")
