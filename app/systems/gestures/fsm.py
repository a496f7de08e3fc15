"""RoboChatGest instruction decoder: a deterministic finite-state machine over gesture pairs.

Per frame the decoder gets a pair `(left, right)` of gesture tokens (None = no / unrecognised
hand). Rules (docs `gestures.md`, dissertation §4 "FSM-based Instruction Decoder"):

1. **N consecutive frames.** A pair *registers* only on the N-th consecutive frame it is seen
   (`consecutive`, default 10). A pair seen for fewer than N frames changes nothing at all.
2. **Repeated vs new pair.** Holding a pair longer does not register it again. A registered pair
   is compared with the last registered *observation* (which may be "no hands" or an unmapped
   pair): a different pair registers — two Num tokens {ok,5} {ok,0} give two digits — and the same
   pair registers again only after something else was held for N frames in between (lower the
   hands to enter "55"). Pairs are compared, not states (the authors' code compared states, so two
   Num digits in a row were lost).
3. **Mapping.** A registered pair becomes an instruction token by `MAPPING` (the full table).
   Pairs outside the table have no transition: they are ignored, so a wrong gesture can never
   produce a wrong instruction.
4. **Grammar.** IDLE accepts only the start tokens STOP and CONTD. After a start token (or AND)
   come the tasks the instruction set allows in that mode (CONTD: SNAP, or PARAM #n followed by
   INCREASE / DECREASE / DEFAULT); Num digits append to the last task's argument (or to the step
   count of INCREASE / DECREASE); AND joins a further task; GO completes the instruction (when
   it is complete: EXEC needs a known program number, required arguments present, values in range)
   and returns to IDLE. Any token with no transition from the current state is ignored. With
   `restart_on_start_token` a start token in mid-instruction starts over.
5. **Menu mode** (a separate small FSM): {ok, ok} registered while the decoder is IDLE arms it;
   the next registered pair {n, n}, n in 1..5, selects menu n (any other non-empty registered
   pair disarms it).

Completed instructions are dicts:
`{"mode": "STOP", "actions": [{"task": "HOVER", "duration_s": 50}], "tokens": ["STOP", "HOVER",
"5", "0", "GO"], "pairs": [...], "text": "STOP HOVER 5 0 GO", "start_frame", "end_frame",
"start_s", "end_s"}` — the start is the first frame of the start token's hold, the end the frame
GO registered on.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from app.systems.gestures.instructions import InstructionSet, load_instruction_set
from app.systems.gestures.tokens import TOKENS

NUMBERS = ("0", "1", "2", "3", "4", "5")
Pair = tuple[str | None, str | None]


def _build_mapping() -> dict[tuple[str, str], tuple[str, int | None]]:
    m: dict[tuple[str, str], tuple[str, int | None]] = {
        ("0", "0"): ("STOP", None),
        ("pic", "0"): ("CONTD", None),
        ("5", "5"): ("HOVER", None),
        ("5", "1"): ("FOLLOW", None),
        ("0", "left"): ("LEFT", None),
        ("0", "right"): ("RIGHT", None),
        ("right", "right"): ("UP", None),
        ("left", "left"): ("DOWN", None),
        ("pic", "pic"): ("SNAP", None),
        ("pic", "2"): ("EXEC", None),
        ("left", "pic"): ("DECREASE", None),
        ("right", "pic"): ("INCREASE", None),
        ("ok", "pic"): ("DEFAULT", None),
        ("pic", "ok"): ("AND", None),
        ("ok", "ok"): ("GO", None),
    }
    for n in NUMBERS:
        m[("ok", n)] = ("NUM", int(n))
        m[(n, "pic")] = ("PARAM", int(n))
    return m


#: gesture pair (left, right) → (instruction token, its number for NUM / PARAM)
MAPPING: dict[tuple[str, str], tuple[str, int | None]] = _build_mapping()
START_TOKENS = ("STOP", "CONTD")
TASK_TOKENS = ("HOVER", "FOLLOW", "LEFT", "RIGHT", "UP", "DOWN", "SNAP", "EXEC")
PARAM_OPS = ("INCREASE", "DECREASE", "DEFAULT")


def token_text(kind: str, value: int | None) -> str:
    if kind == "NUM":
        return str(value)
    if kind == "PARAM":
        return f"PARAM#{value}"
    return kind


def normalize_token(value: Any) -> str | None:
    """A token from user / JSON input: '0'..'5' (ints allowed), left, right, pic, ok; None / '' → None."""
    if value is None:
        return None
    if isinstance(value, dict):
        return normalize_token(value.get("token"))
    if isinstance(value, bool):
        raise ValueError(f"not a gesture token: {value!r}")
    if isinstance(value, int):
        value = str(value)
    if not isinstance(value, str):
        raise ValueError(f"not a gesture token: {value!r}")
    v = value.strip().lower()
    if v in ("", "none", "null", "-"):
        return None
    if v not in TOKENS:
        raise ValueError(f"unknown gesture token {value!r}; tokens: {', '.join(TOKENS)}")
    return v


@dataclass
class _Action:
    task: str
    digits: str = ""
    param: int | None = None
    op: str | None = None


@dataclass
class _Partial:
    mode: str
    actions: list[_Action] = field(default_factory=list)
    tokens: list[str] = field(default_factory=list)
    pairs: list[list[str | None]] = field(default_factory=list)
    start_frame: int = 0
    start_s: float | None = None
    state: str = "MODE"  # MODE (expects a task / PARAM) · TASK · PARAM · PARAM_OP
    last_progress: int = 0


@dataclass
class Step:
    """What one frame did."""

    registered: Pair | None = None  # the pair that registered on this frame
    token: str | None = None  # its instruction token text, when it made a transition
    instruction: dict[str, Any] | None = None  # the instruction (or menu selection) completed on this frame


class GestureDecoder:
    """Stateful decoder: feed one pair per frame with `step`, read `instructions` / `state()`."""

    def __init__(
        self, consecutive: int | None = None, instruction_set: InstructionSet | None = None, menu: bool = True
    ) -> None:
        self.iset = instruction_set or load_instruction_set()
        n = self.iset.consecutive if consecutive is None else int(consecutive)
        if n < 1:
            raise ValueError(f"consecutive must be >= 1, got {consecutive!r}")
        self.consecutive = n
        self.menu_enabled = menu
        self.reset()

    # -- lifecycle -------------------------------------------------------------------------------
    def reset(self) -> None:
        self.instructions: list[dict[str, Any]] = []
        self._cand: Pair | None = None
        self._count = 0
        self._run_start: tuple[int, float | None] = (0, None)
        self._last_stable: Pair | None = None
        self._partial: _Partial | None = None
        self._menu_armed: tuple[int, float | None] | None = None
        self._frames = 0

    # -- per frame -------------------------------------------------------------------------------
    def step(self, left: Any, right: Any, frame: int | None = None, t: float | None = None) -> Step:
        """Feed the pair of one frame (tokens or None). `frame` defaults to a running count; without
        `t` (seconds) the instruction's `start_s` / `end_s` are None."""
        pair: Pair = (normalize_token(left), normalize_token(right))
        idx = self._frames if frame is None else int(frame)
        ts = None if t is None else float(t)
        self._frames += 1
        if pair == self._cand:
            self._count += 1
        else:
            self._cand, self._count = pair, 1
            self._run_start = (idx, ts)
        out = Step()
        if self._count == self.consecutive:
            if pair != self._last_stable:
                self._last_stable = pair
                out.registered = pair
                self._register(pair, idx, ts, out)
        p = self._partial
        if (
            p is not None
            and self.iset.timeout_frames > 0
            and out.instruction is None
            and idx - p.last_progress > self.iset.timeout_frames
        ):
            self._partial = None
        return out

    def feed(self, pairs: Iterable[Sequence[Any]], timestamps: Sequence[float] | None = None) -> list[dict[str, Any]]:
        """Decode a whole sequence of pairs; returns the instructions completed (also kept in `instructions`)."""
        done = []
        for i, pr in enumerate(pairs):
            res = self.step(pr[0], pr[1], i, None if timestamps is None else timestamps[i])
            if res.instruction is not None:
                done.append(res.instruction)
        return done

    # -- transitions -----------------------------------------------------------------------------
    def _register(self, pair: Pair, idx: int, ts: float | None, out: Step) -> None:
        was_idle = self._partial is None
        if self._menu_step(pair, was_idle, idx, ts, out):
            return
        if pair[0] is None or pair[1] is None:
            return
        mapped = MAPPING.get((pair[0], pair[1]))
        if mapped is None:
            return  # no transition for pairs outside the table
        kind, value = mapped
        if self._transition(kind, value, pair, idx, ts, out):
            out.token = token_text(kind, value)

    def _menu_step(self, pair: Pair, was_idle: bool, idx: int, ts: float | None, out: Step) -> bool:
        if not self.menu_enabled:
            return False
        if self._menu_armed is not None:
            left, r = pair
            if left is not None and left == r and left in NUMBERS and left != "0":
                n = int(left)
                start_frame, start_s = self._menu_armed
                self._menu_armed = None
                name = self.iset.menu.get(n)
                instr = {
                    "mode": "MENU",
                    "menu": n,
                    "menu_name": name,
                    "actions": [{"task": "MENU", "menu": n, "name": name}],
                    "tokens": ["MENU", str(n)],
                    "pairs": [["ok", "ok"], [left, r]],
                    "text": f"MENU {n}",
                    "start_frame": start_frame,
                    "end_frame": idx,
                    "start_s": start_s,
                    "end_s": ts,
                }
                self.instructions.append(instr)
                out.instruction, out.token = instr, f"MENU {n}"
                return True
            if left is not None or r is not None:
                self._menu_armed = None  # any other non-empty pair disarms
        if was_idle and pair == ("ok", "ok"):
            self._menu_armed = self._run_start
            out.token = "MENU?"
            return True
        return False

    def _start(self, kind: str, pair: Pair) -> None:
        f0, t0 = self._run_start
        self._partial = _Partial(
            mode=kind, tokens=[kind], pairs=[list(pair)], start_frame=f0, start_s=t0, last_progress=f0
        )

    def _transition(self, kind: str, value: int | None, pair: Pair, idx: int, ts: float | None, out: Step) -> bool:
        iset = self.iset
        p = self._partial
        if kind in START_TOKENS:
            if kind not in iset.modes:
                return False
            if p is None or iset.restart_on_start_token:
                self._start(kind, pair)
                return True
            return False
        if p is None:
            return False  # from IDLE only the start tokens
        ok = False
        after_and = bool(p.tokens) and p.tokens[-1] == "AND"
        mode = iset.modes[p.mode]
        if p.state == "MODE":
            allowed = iset.and_tasks if after_and else mode.tasks
            if kind in TASK_TOKENS and kind in allowed and kind in iset.tasks:
                p.actions.append(_Action(kind))
                p.state, ok = "TASK", True
            elif kind == "PARAM" and mode.params and value in iset.params:
                p.actions.append(_Action("PARAM", param=value))
                p.state, ok = "PARAM", True
        elif p.state == "TASK":
            act = p.actions[-1]
            spec = iset.tasks[act.task]
            if kind == "NUM" and spec.argument and self._digit_ok(act.digits, value, spec.max):
                act.digits += str(value)
                ok = True
            elif kind in ("AND", "GO") and self._action_complete(act):
                ok = self._join_or_finish(kind, p, idx, ts, out)
        elif p.state == "PARAM":
            if kind in PARAM_OPS:
                p.actions[-1].op = kind
                p.state, ok = "PARAM_OP", True
        elif p.state == "PARAM_OP":
            act = p.actions[-1]
            if kind == "NUM" and act.op != "DEFAULT" and self._digit_ok(act.digits, value, 10**iset.max_digits - 1):
                act.digits += str(value)
                ok = True
            elif kind in ("AND", "GO") and (not act.digits or int(act.digits) >= 1):
                ok = self._join_or_finish(kind, p, idx, ts, out)
        if ok and self._partial is not None:
            p.tokens.append(token_text(kind, value))
            p.pairs.append(list(pair))
            p.last_progress = idx
        return ok

    def _digit_ok(self, digits: str, value: int | None, maximum: int) -> bool:
        if value is None or len(digits) >= self.iset.max_digits:
            return False
        return int(digits + str(value)) <= maximum

    def _action_complete(self, act: _Action) -> bool:
        spec = self.iset.tasks[act.task]
        if not act.digits:
            return not spec.required
        v = int(act.digits)
        if v < spec.min or v > spec.max:
            return False
        if act.task == "EXEC" and self.iset.programs and v not in self.iset.programs:
            return False  # programs must be known to the robot beforehand
        return True

    def _join_or_finish(self, kind: str, p: _Partial, idx: int, ts: float | None, out: Step) -> bool:
        if kind == "AND":
            p.state = "MODE"
            return True
        p.tokens.append("GO")
        p.pairs.append(["ok", "ok"])
        instr = self._render(p, idx, ts)
        self.instructions.append(instr)
        self._partial = None
        out.instruction = instr
        return True

    def _render(self, p: _Partial, idx: int, ts: float | None) -> dict[str, Any]:
        actions = []
        for a in p.actions:
            if a.task == "PARAM":
                pspec = self.iset.params.get(a.param) if a.param is not None else None
                d: dict[str, Any] = {
                    "task": "PARAM",
                    "param": a.param,
                    "name": pspec.name if pspec else None,
                    "op": a.op,
                }
                if a.op in ("INCREASE", "DECREASE"):
                    d["steps"] = int(a.digits) if a.digits else 1
                actions.append(d)
                continue
            spec = self.iset.tasks[a.task]
            d = {"task": a.task}
            if spec.argument:
                d[spec.argument] = int(a.digits) if a.digits else None
            if a.task == "EXEC" and a.digits:
                d["program_name"] = self.iset.programs.get(int(a.digits))
            actions.append(d)
        return {
            "mode": p.mode,
            "actions": actions,
            "tokens": list(p.tokens),
            "pairs": [list(x) for x in p.pairs],
            "text": " ".join(p.tokens),
            "start_frame": p.start_frame,
            "end_frame": idx,
            "start_s": p.start_s,
            "end_s": ts,
        }

    # -- introspection ---------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """The live FSM state (JSON-able): decoder state, partial instruction, candidate pair, menu."""
        p = self._partial
        if p is None:
            name = "MENU" if self._menu_armed is not None else "IDLE"
        else:
            last = p.tokens[-1]
            name = "NUM" if last.isdigit() else "PARAM" if last.startswith("PARAM#") else last
        return {
            "state": name,
            "mode": p.mode if p else None,
            "expecting": p.state if p else ("MENU_NUMBER" if self._menu_armed is not None else "START"),
            "partial": " ".join(p.tokens) if p else "",
            "candidate": {
                "pair": list(self._cand) if self._cand is not None else None,
                "count": self._count,
                "needed": self.consecutive,
            },
            "menu_armed": self._menu_armed is not None,
            "completed": len(self.instructions),
        }


def expand_pairs(seq: Iterable[Sequence[Any]], hold: int) -> list[Pair]:
    """Each pair repeated `hold` times (handy for writing token sequences by hand / tests)."""
    out: list[Pair] = []
    for pr in seq:
        out.extend([(pr[0], pr[1])] * hold)
    return out
