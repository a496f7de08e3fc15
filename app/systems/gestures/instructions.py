"""The instruction set the decoder accepts, read from a user-editable TOML file.

Default: `app/systems/gestures/instructions.toml` beside this module; override with a path
(`load_instruction_set(path)`, CLI `--instructions`, stage param `instructions`) or the
environment variable `SEASCOPE_GESTURES_INSTRUCTIONS`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

DEFAULT_PATH = Path(__file__).with_name("instructions.toml")
ENV_VAR = "SEASCOPE_GESTURES_INSTRUCTIONS"
KNOWN_TASKS = ("HOVER", "FOLLOW", "LEFT", "RIGHT", "UP", "DOWN", "SNAP", "EXEC")
START_MODES = ("STOP", "CONTD")


class InstructionSetError(ValueError):
    pass


@dataclass(frozen=True)
class TaskSpec:
    name: str
    description: str = ""
    argument: str | None = "duration_s"  # name of the numeric argument (None = takes no number)
    required: bool = False
    min: int = 0
    max: int = 999


@dataclass(frozen=True)
class ParamSpec:
    number: int
    name: str
    description: str = ""
    values: tuple[float, ...] = ()
    default: int = 0  # index into values


@dataclass(frozen=True)
class ModeSpec:
    name: str
    description: str = ""
    tasks: tuple[str, ...] = ()
    params: bool = False


@dataclass(frozen=True)
class InstructionSet:
    modes: dict[str, ModeSpec]
    tasks: dict[str, TaskSpec]
    and_tasks: tuple[str, ...]
    programs: dict[int, str]
    params: dict[int, ParamSpec]
    menu: dict[int, str]
    consecutive: int = 10
    max_digits: int = 3
    restart_on_start_token: bool = True
    timeout_frames: int = 0
    source: str = ""
    raw: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def summary(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "consecutive": self.consecutive,
            "modes": {k: {"tasks": list(m.tasks), "params": m.params} for k, m in self.modes.items()},
            "and_tasks": list(self.and_tasks),
            "tasks": {
                k: {"argument": t.argument, "required": t.required, "min": t.min, "max": t.max}
                for k, t in self.tasks.items()
            },
            "programs": {str(k): v for k, v in self.programs.items()},
            "params": {
                str(k): {"name": p.name, "values": list(p.values), "default": p.default} for k, p in self.params.items()
            },
            "menu": {str(k): v for k, v in self.menu.items()},
        }


def _int_keys(table: dict | None, what: str) -> dict[int, Any]:
    out = {}
    for k, v in (table or {}).items():
        try:
            out[int(k)] = v
        except ValueError:
            raise InstructionSetError(f"{what}: key {k!r} is not a number") from None
    return out


def parse_instruction_set(raw: dict[str, Any], source: str = "") -> InstructionSet:
    """Validate a parsed TOML document into an InstructionSet (InstructionSetError names the problem)."""
    dec = raw.get("decoder", {})
    tasks: dict[str, TaskSpec] = {}
    for name, t in (raw.get("tasks") or {}).items():
        if name not in KNOWN_TASKS:
            raise InstructionSetError(f"{source}: unknown task {name!r}; tasks the mapping can express: {KNOWN_TASKS}")
        arg = t.get("argument", "duration_s") or None
        tasks[name] = TaskSpec(
            name,
            str(t.get("description", "")),
            arg,
            bool(t.get("required", False)),
            int(t.get("min", 0)),
            int(t.get("max", 999)),
        )
    modes: dict[str, ModeSpec] = {}
    for name, m in (raw.get("modes") or {}).items():
        if name not in START_MODES:
            raise InstructionSetError(f"{source}: unknown mode {name!r}; modes: {START_MODES}")
        ts = tuple(m.get("tasks", ()))
        missing = [t for t in ts if t not in tasks]
        if missing:
            raise InstructionSetError(f"{source}: mode {name} lists undeclared task(s) {missing}")
        modes[name] = ModeSpec(name, str(m.get("description", "")), ts, bool(m.get("params", False)))
    and_tasks = tuple((raw.get("and") or {}).get("tasks", tuple(tasks)))
    missing = [t for t in and_tasks if t not in tasks]
    if missing:
        raise InstructionSetError(f"{source}: [and] lists undeclared task(s) {missing}")
    params = {}
    for n, p in _int_keys(raw.get("params"), "params").items():
        if not 0 <= n <= 5:
            raise InstructionSetError(f"{source}: parameter #{n}: gestures can name parameters 0..5 only")
        params[n] = ParamSpec(
            n,
            str(p.get("name", f"param{n}")),
            str(p.get("description", "")),
            tuple(float(v) for v in p.get("values", ())),
            int(p.get("default", 0)),
        )
    consecutive = int(dec.get("consecutive", 10))
    if consecutive < 1:
        raise InstructionSetError(f"{source}: decoder.consecutive must be >= 1")
    return InstructionSet(
        modes=modes,
        tasks=tasks,
        and_tasks=and_tasks,
        programs={k: str(v) for k, v in _int_keys(raw.get("programs"), "programs").items()},
        params=params,
        menu={k: str(v) for k, v in _int_keys(raw.get("menu"), "menu").items() if 1 <= k <= 5},
        consecutive=consecutive,
        max_digits=int(dec.get("max_digits", 3)),
        restart_on_start_token=bool(dec.get("restart_on_start_token", True)),
        timeout_frames=int(dec.get("timeout_frames", 0)),
        source=source,
        raw=raw,
    )


def load_instruction_set(path: str | os.PathLike | None = None) -> InstructionSet:
    """The instruction set from `path`, else `$SEASCOPE_GESTURES_INSTRUCTIONS`, else the default file."""
    chosen = Path(path) if path else Path(os.environ[ENV_VAR]) if os.environ.get(ENV_VAR) else DEFAULT_PATH
    try:
        raw = tomllib.loads(chosen.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InstructionSetError(f"instruction set file {chosen} not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise InstructionSetError(f"instruction set file {chosen}: {exc}") from None
    return parse_instruction_set(raw, str(chosen))
