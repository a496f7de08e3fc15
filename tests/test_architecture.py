"""Imports run one way (read from the source with `ast`, nothing is imported to check it):

- `app/systems/**` never imports `app.views` or `app.api`;
- nothing under `app/` imports `training` — the training commands are mounted by name from one
  place, the `PLUGINS` table of `app/cli.py` (the only file allowed to name a `training.` module);
- `app/core/**` never imports `app.systems`, `app.views` or `app.api`;
- `app/systems/**` never imports `onnxruntime` (ONNX models run through `OnnxModel` + a named decoder);
- the data engine (`synth/`) has no import cycle (not even through imports inside functions);
- a system's registration is never wrapped in `try/except ImportError` (a broken system fails loudly).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "app"
#: The one place allowed to name training modules (lazy plugin lookup by module-name string).
TRAINING_NAME_WHITELIST = {APP / "cli.py"}


def _modules(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, top_level_only: bool = False, module: str | None = None) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in the file (relative imports resolved against
    `module`, by default the file's own dotted name)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    pkg = (module or _module_name(path)).split(".")
    if path.name != "__init__.py":
        pkg = pkg[:-1]
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    out = []
    for node in nodes:
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(pkg[: len(pkg) - node.level + 1] + ([base] if base else []))
            out.append((node.lineno, base))
            out += [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return out


def _violations(folder: Path, forbidden: tuple[str, ...]) -> list[str]:
    bad = []
    for path in _modules(folder):
        for line, name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in forbidden):
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    return sorted(set(bad))


def test_the_import_reader_sees_every_form(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("import app.views.x\nfrom app.api import deps\ndef f():\n    from ..views import timeline\n")
    found = _imports(probe, module="app.systems.probe")
    assert (1, "app.views.x") in found and (2, "app.api.deps") in found
    assert (4, "app.views.timeline") in found  # relative, inside a function
    assert _imports(probe, top_level_only=True, module="app.systems.probe") == [
        (1, "app.views.x"),
        (2, "app.api"),
        (2, "app.api.deps"),
    ]


def test_systems_never_import_views_or_api():
    assert _violations(APP / "systems", ("app.views", "app.api")) == []


def test_core_never_imports_systems_views_or_api():
    assert _violations(APP / "core", ("app.systems", "app.views", "app.api")) == []


def test_no_system_owns_an_onnx_session():  # ONNX models run through OnnxModel (selection + thread budget)
    assert _violations(APP / "systems", ("onnxruntime",)) == []


def test_app_never_imports_training():
    assert _violations(APP, ("training",)) == []


def test_only_the_cli_plugin_table_names_training_modules():
    named = []
    for path in _modules(APP):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and node.value.startswith("training.")
                and " " not in node.value
            ):
                named.append(path)
    assert set(named) <= TRAINING_NAME_WHITELIST, sorted({str(p.relative_to(ROOT)) for p in named})


def _cycles(folder: Path) -> list[list[str]]:
    """Import cycles between the modules under `folder`, counting imports inside functions too."""
    mods = {_module_name(p): p for p in _modules(folder)}
    graph = {m: {n for _, n in _imports(p) if n in mods and n != m} for m, p in mods.items()}
    cycles, state = [], {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycles.append(stack[stack.index(n) :] + [n])
            elif n not in state:
                visit(n, stack + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    return cycles


def test_synth_has_no_import_cycle():  # datasets ↔ samples went through synth.lowres
    assert _cycles(ROOT / "synth") == []


@pytest.mark.parametrize(
    "path", ["app/pipeline/registry.py", "app/pipeline/lanes.py", "app/views/timeline.py", "app/systems/__init__.py"]
)
def test_system_registration_is_not_guarded_by_import_errors(path):
    tree = ast.parse((ROOT / path).read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Try):
            caught = {ast.unparse(h.type) for h in node.handlers if h.type is not None}
            assert not caught & {"ImportError", "ModuleNotFoundError"}, f"{path}:{node.lineno} swallows an import error"


def test_every_system_registers_its_stages_pipelines_and_lanes():
    from app.pipeline.core import STAGE_TYPES
    from app.pipeline.lanes import LANE_BUILDERS
    from app.pipeline.registry import BUILTIN_PIPELINES
    from app.systems import lane_builders, pipelines, stage_types

    stages = stage_types()
    assert {
        "roi-enhance",
        "roi-sesr",
        "on-demand-enhance",
        "gesture-fsm",
        "mdpm",
        "follow-detect",
        "follow-servo",
    } <= set(stages)
    assert all(STAGE_TYPES[k] is v for k, v in stages.items())
    ids = {p.id for p in BUILTIN_PIPELINES}
    assert {p.id for p in pipelines()} <= ids and {"roi-enhance", "gestures", "mdpm", "follow"} <= ids
    assert all(b in LANE_BUILDERS for b in lane_builders())
