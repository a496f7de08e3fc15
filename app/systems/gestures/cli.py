"""`seascope gestures …`: recognize hand-gesture tokens, decode token sequences into instructions."""

from __future__ import annotations

import json
from pathlib import Path
from typing import NoReturn, Optional

import typer

from app.core.native_logs import native_stderr_silenced

gestures_cli = typer.Typer(help="RoboChatGest: hand-gesture tokens and the instruction decoder.", no_args_is_help=True)


def _fail(message: str, code: int = 2) -> NoReturn:
    typer.secho(f"error: {message}", err=True, fg="red")
    raise typer.Exit(code)


def _params(pairing: str, min_confidence: Optional[float]) -> dict:
    p: dict = {"pairing": pairing}
    if min_confidence is not None:
        p["min_confidence"] = min_confidence
    return p


@gestures_cli.command("recognize")
def recognize(
    images: list[Path] = typer.Argument(..., help="image file(s)"),
    json_out: bool = typer.Option(False, "--json", help="print JSON"),
    backend: str = typer.Option("robochatgest", help="robochatgest | robochatgest-classical"),
    pairing: str = typer.Option("image", help="left/right convention: image | diver | handedness"),
    min_confidence: Optional[float] = typer.Option(None, help="below this a hand's token is null"),
) -> None:
    """Per image: the hands found with token and confidence, and the left/right pair."""
    from app.systems.gestures.models import models

    entries = {c.id: load for c, load in models()}
    if backend not in entries:
        _fail(f"unknown backend {backend!r}; backends: {sorted(entries)}")
    with native_stderr_silenced():
        results = _recognize_all(entries[backend], images, pairing, min_confidence)
    if json_out:
        typer.echo(json.dumps(results, indent=2))
        return
    for r in results:
        hands = ", ".join(f"{h['token']} ({h['confidence']:.2f})" for h in r["hands"]) or "no hands"
        pair = [s["token"] if s else None for s in (r["left"], r["right"])]
        typer.echo(f"{r['image']}: pair {pair} · hands: {hands}")


def _recognize_all(load, images: list[Path], pairing: str, min_confidence: Optional[float]) -> list[dict]:
    from app.inference.base import ParamError
    from app.media import MediaError, read_image
    from app.systems.gestures.landmarks import MediapipeMissing

    results = []
    try:
        model = load()
        for path in images:
            if not path.is_file():
                _fail(f"{path} is not a file")
            out = model.predict(read_image(path), **_params(pairing, min_confidence))["tokens"]
            results.append({"image": str(path), **out})
    except MediapipeMissing as exc:
        _fail(str(exc), code=4)
    except ParamError as exc:
        _fail(str(exc))
    except MediaError as exc:
        _fail(str(exc), code=3)
    return results


@gestures_cli.command("decode")
def decode(
    input: Optional[Path] = typer.Argument(None, help="video, or folder of frames (name order)"),
    tokens: Optional[Path] = typer.Option(None, "--tokens", help="decode a token-sequence JSON file instead"),
    consecutive: Optional[int] = typer.Option(
        None, "--consecutive", "-n", min=1, help="frames a pair must be held (default: instruction set, 10)"
    ),
    instructions: Optional[Path] = typer.Option(None, help="instruction-set TOML (default: the built-in one)"),
    json_out: bool = typer.Option(False, "--json", help="print JSON"),
    backend: str = typer.Option("robochatgest", help="robochatgest | robochatgest-classical"),
    pairing: str = typer.Option("image", help="left/right convention: image | diver | handedness"),
    step: int = typer.Option(1, min=1, help="use every n-th frame"),
    max_frames: Optional[int] = typer.Option(None, min=1),
) -> None:
    """Decode instructions from footage (recognize + FSM) or from a token list (`--tokens`).

    Output: `{"frames": [{"left", "right"}…], "instructions": [{"text": "STOP HOVER GO", …}…]}`.
    """
    if (input is None) == (tokens is None):
        _fail("give either INPUT (video / folder of frames) or --tokens FILE.json")
    with native_stderr_silenced():
        dec, frames = _decode(input, tokens, consecutive, instructions, backend, pairing, step, max_frames)
    result = {"consecutive": dec.consecutive, "frames": frames, "instructions": dec.instructions}
    if json_out:
        typer.echo(json.dumps(result, indent=2))
        return
    typer.echo(f"{len(frames)} frames, N = {dec.consecutive}: {len(dec.instructions)} instruction(s)")
    for ins in dec.instructions:
        typer.echo(f"  frames {ins['start_frame']}–{ins['end_frame']}: {ins['text']}  {json.dumps(ins['actions'])}")


def _decode(input, tokens, consecutive, instructions, backend, pairing, step, max_frames):
    """The decoder after every frame (or token pair) went through it, and the per-frame records."""
    from app.inference.base import ParamError
    from app.media import MediaError
    from app.systems.gestures.instructions import InstructionSetError
    from app.systems.gestures.landmarks import MediapipeMissing
    from app.systems.gestures.service import TokenInputError, make_decoder, parse_token_frames, recognize_frames

    try:
        dec = make_decoder(consecutive, instructions)
        frames: list[dict] = []
        if tokens is not None:
            try:
                data = json.loads(tokens.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError) as exc:
                _fail(f"cannot read {tokens}: {exc}")
            pairs, times = parse_token_frames(data)
            for i, (left, r) in enumerate(pairs):
                dec.step(left, r, i, None if times is None else times[i])
                frames.append({"index": i, "left": left, "right": r})
        else:
            if not input.exists():
                _fail(f"input {input} does not exist")
            for frame, tok in recognize_frames(input, backend, {"pairing": pairing}, step, max_frames):
                left = tok["left"]["token"] if tok["left"] else None
                r = tok["right"]["token"] if tok["right"] else None
                dec.step(left, r, frame.index, frame.timestamp)
                frames.append(
                    {"index": frame.index, "t": round(frame.timestamp, 4), "left": tok["left"], "right": tok["right"]}
                )
    except (TokenInputError, InstructionSetError, ParamError, ValueError) as exc:
        _fail(str(exc))
    except MediapipeMissing as exc:
        _fail(str(exc), code=4)
    except MediaError as exc:
        _fail(str(exc), code=3)
    return dec, frames


@gestures_cli.command("instructions")
def show_instructions(instructions: Optional[Path] = typer.Option(None, help="instruction-set TOML")) -> None:
    """Print the instruction set the decoder uses (JSON)."""
    from app.systems.gestures.instructions import InstructionSetError, load_instruction_set

    try:
        typer.echo(json.dumps(load_instruction_set(instructions).summary(), indent=2))
    except InstructionSetError as exc:
        _fail(str(exc))
