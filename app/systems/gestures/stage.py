"""`gesture-fsm`: the stateful pipeline stage that decodes per-frame gesture tokens into instructions.

Reads the `tokens` output of an earlier recognizer stage (`robochatgest` or
`robochatgest-classical`) and writes, per frame:
- `fsm_state`: the live decoder state (`GestureDecoder.state()` plus the pair seen this frame and
  the token registered on it, if any);
- `instruction`: the instruction (or menu selection) completed on this frame, else None;
- `instructions_so_far`: every instruction completed since the run started.

Params: `consecutive` (frames per transition; 0 = the instruction set's value, default 10),
`instructions` (path of a user TOML file; "" = default), `source` (output name to read), `menu`.
"""

from __future__ import annotations

from typing import Any

from app.frames import Frame
from app.inference.base import ParamError, coerce_like
from app.inference.card import OutputSpec
from app.pipeline.core import StageSpec
from app.systems.gestures.fsm import GestureDecoder
from app.systems.gestures.instructions import InstructionSetError, load_instruction_set

STAGE_TYPE = "gesture-fsm"
DEFAULTS: dict[str, Any] = {"consecutive": 0, "instructions": "", "source": "tokens", "menu": True}


def slot_token(value: Any) -> str | None:
    """`{"token": …}` / a token string / None → the token string or None."""
    if isinstance(value, dict):
        return value.get("token")
    return value


class GestureFSMStage:
    def __init__(self, spec: StageSpec, registry: Any = None) -> None:
        self.name = spec.name or STAGE_TYPE
        unknown = sorted(set(spec.params) - set(DEFAULTS))
        if unknown:
            raise ParamError(
                f"stage {self.name!r} ({STAGE_TYPE}) has no parameter(s) {unknown}; known: {sorted(DEFAULTS)}"
            )
        p = {k: coerce_like(DEFAULTS[k], spec.params.get(k, v), f"{self.name}.{k}") for k, v in DEFAULTS.items()}
        if p["consecutive"] < 0:
            raise ParamError(f"{self.name}.consecutive must be >= 1 (0 = the instruction set's value)")
        try:
            iset = load_instruction_set(p["instructions"] or None)
        except InstructionSetError as exc:
            raise ParamError(str(exc)) from None
        self.params = p
        self.decoder = GestureDecoder(p["consecutive"] or None, iset, menu=p["menu"])

    def output_specs(self) -> dict[str, OutputSpec]:
        return {
            "fsm_state": OutputSpec(
                name="fsm_state",
                kind="json",
                dtype="json",
                description="live decoder state: state, mode, partial, candidate pair/count",
            ),
            "instruction": OutputSpec(
                name="instruction",
                kind="json",
                dtype="json",
                description="instruction completed on this frame (or null)",
            ),
            "instructions_so_far": OutputSpec(
                name="instructions_so_far",
                kind="json",
                dtype="json",
                description="all instructions completed in this run",
            ),
        }

    def __call__(self, frame: Frame, ctx: dict[str, Any]) -> dict[str, Any]:
        toks = ctx.get(self.params["source"])
        if not isinstance(toks, dict):
            raise ParamError(
                f"stage {self.name!r}: no {self.params['source']!r} output of a gesture recognizer "
                "before it (put `robochatgest` first)"
            )
        left, right = slot_token(toks.get("left")), slot_token(toks.get("right"))
        step = self.decoder.step(left, right, frame.index, frame.timestamp)
        state = self.decoder.state()
        state["pair"] = [left, right]
        state["registered"] = step.token
        return {
            "fsm_state": state,
            "instruction": step.instruction,
            "instructions_so_far": list(self.decoder.instructions),
        }

    def reset(self) -> None:
        self.decoder.reset()


#: Stage types of this system (registered by `app.systems.stage_types`).
STAGES = {STAGE_TYPE: GestureFSMStage}
