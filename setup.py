"""Packaging of what pyproject.toml cannot express: the repository-root folders `static/` (web
assets) and `sample_media/` (demo footage) ship *inside* the `app` package of a wheel, as
`app/static` and `app/sample_media`; `app.core.paths` finds them there or, in a source checkout,
beside `app/`. `training/` (PyTorch trainers) is not installed: its `seascope train*` commands
mount only from a checkout. Everything else (metadata, dependencies, scripts) is in pyproject.toml.
"""

from setuptools import find_namespace_packages, setup

#: installed packages; `training*` is deliberately absent
PACKAGES = find_namespace_packages(include=["app*", "synth*"], exclude=["*.__pycache__"])
#: repository-root folders mapped into the app package
BUNDLED = {"app.static": "static", "app.sample_media": "sample_media"}
#: the bundled folders and their sub-folders, as (data-only) packages of `app`
BUNDLED_PACKAGES = [f"{pkg}.{sub}" if sub else pkg for pkg, folder in BUNDLED.items()
                    for sub in ["", *find_namespace_packages(where=folder)]]
PACKAGE_DATA = {
    "app": ["models/**/*", "systems/**/*.json", "systems/**/*.toml"],
    **{pkg: ["**/*"] for pkg in BUNDLED},
}

if __name__ == "__main__":
    setup(packages=PACKAGES + BUNDLED_PACKAGES, package_dir=BUNDLED, package_data=PACKAGE_DATA)
