"""`seascope synth ...`: generate datasets, clips and realism reports from the data engine.

seascope synth enhance   --n 100 --out data/euvp_synth --seed 0 [--water jerlov:II] [--size 320x240]
seascope synth sesr      ... UFO-120 layout (lrd/hr/mask, --factor 2|3|4, --order U|F|O)
seascope synth sr        ... USR-248 layout (hr, lr_2x/lr_4x/lr_8x; --factors 2,4,8)
seascope synth saliency  ... images/ + masks/
seascope synth suim      ... SUIM images/ + masks/ (BMP, official RGB codes)
seascope synth divers    ... every ground-truth layer per sample ('full' layout)
seascope synth stereo    ... stereo pairs (known baseline)
seascope synth multiview ... leader stereo + followers at known 6-DOF poses
seascope synth video     --n 1 --seconds 10 ... mp4 + per-frame ground truth JSON
seascope synth realism   --real ../shared/data/real-dev   (statistics table, EMD per statistic)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

synth_cli = typer.Typer(
    help="Synthetic underwater data engine (physics-based scenes, exact ground truth).", no_args_is_help=True
)

LAYOUT_OF = {
    "enhance": "euvp",
    "sesr": "ufo120",
    "sr": "usr248",
    "saliency": "saliency",
    "suim": "suim",
    "divers": "full",
    "stereo": "full",
    "multiview": "full",
}


def _size(s: str) -> tuple[int, int]:
    try:
        w, h = s.lower().split("x")
        return int(w), int(h)
    except ValueError:
        raise typer.BadParameter(f"--size expects WxH, got {s!r}") from None


def _water(specs: list[str]) -> dict:
    from synth.water import parse_water

    out: dict = {}
    try:
        for s in specs:
            out.update(parse_water(s))
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    return out


def _progress():
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    # progress on stderr: stdout carries the command's result alone
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
    )


def _generate(
    mode: str,
    n: int,
    out: Path,
    seed: int,
    water: list[str],
    size: str,
    preset: str,
    factor: int = 2,
    factors: str = "2,4,8",
    order: str = "U",
) -> None:
    from synth.samples import SampleGenerator
    from synth.writers import DatasetWriter

    wh = _size(size)
    overrides = _water(water)
    gen = SampleGenerator(mode, wh, seed, overrides, preset)
    meta = {
        "mode": mode,
        "n": n,
        "seed": seed,
        "size": list(wh),
        "water_overrides": overrides,
        "preset": preset,
        "factor": factor,
        "factors": factors,
        "order": order,
    }
    fl = tuple(int(f) for f in factors.split(",") if f.strip())
    with _progress() as prog, DatasetWriter(out, LAYOUT_OF[mode], meta, factor, fl, order) as w:
        task = prog.add_task(f"synth {mode}", total=n)
        for i in range(n):
            w.add(gen.sample(i))
            prog.advance(task)
    typer.echo(
        json.dumps({"out": str(out), "layout": LAYOUT_OF[mode], "samples": n, "manifest": str(out / "manifest.json")})
    )


def _mode_command(mode: str, doc: str):
    def cmd(
        n: int = typer.Option(10, "--n", min=1, help="number of samples"),
        out: Path = typer.Option(..., "--out", help="output folder"),
        seed: int = typer.Option(0, "--seed"),
        water: list[str] = typer.Option([], "--water", help="e.g. jerlov:II or surface_z=5 (repeatable)"),
        size: str = typer.Option("320x240", "--size", help="WxH"),
        preset: str = typer.Option("default", "--preset", help="randomisation preset (default | untuned)"),
        factor: int = typer.Option(2, "--factor", help="sesr: LR factor (2, 3, 4, 8)"),
        factors: str = typer.Option("2,4,8", "--factors", help="sr: LR factors"),
        order: str = typer.Option("U", "--order", help="LR order: U (blur, down), F (random), O (down, blur)"),
    ) -> None:
        _generate(mode, n, out, seed, water, size, preset, factor, factors, order)

    cmd.__doc__ = doc
    synth_cli.command(mode)(cmd)


for _m, _d in [
    ("enhance", "EUVP-like paired folders (trainA degraded / trainB clean)."),
    ("sesr", "UFO-120 layout: lrd / hr / mask."),
    ("sr", "USR-248 layout: hr / lr_Nx."),
    ("saliency", "Images with saliency masks (HD, RO, FV, WR salient)."),
    ("suim", "SUIM layout: images / masks (BMP, official RGB codes)."),
    ("divers", "Diver scenes with every ground-truth layer (boxes, OpenPose-18 key-points)."),
    ("stereo", "Stereo pairs with a known baseline."),
    ("multiview", "Leader stereo + followers at known relative 6-DOF poses."),
]:
    _mode_command(_m, _d)


@synth_cli.command("video")
def video(
    n: int = typer.Option(1, "--n", min=1, help="number of clips"),
    out: Path = typer.Option(..., "--out"),
    seed: int = typer.Option(0, "--seed"),
    water: list[str] = typer.Option([], "--water"),
    size: str = typer.Option("640x480", "--size"),
    seconds: float = typer.Option(10.0, "--seconds", min=0.2),
    fps: float = typer.Option(15.0, "--fps"),
    kick_hz: float = typer.Option(1.5, "--kick-hz", min=0.2, max=4.0, help="flipper oscillation frequency"),
    baseline: Optional[float] = typer.Option(None, "--baseline", help="render a stereo clip with this baseline (m)"),
    preset: str = typer.Option("default", "--preset"),
) -> None:
    """Temporally coherent clips (following camera, kicking fins, drifting snow) + ground truth JSON."""
    from synth.sample_media import render_clip
    from synth.video import SequenceConfig

    res = []
    with _progress() as prog:
        for k in range(n):
            cfg = SequenceConfig(
                seconds, fps, _size(size), seed + k, _water(water), preset, kick_hz, stereo_baseline=baseline
            )
            task = prog.add_task(f"clip {k}", total=cfg.n_frames)
            path = out / (f"clip_{k:03d}" + ("/left.mp4" if baseline else ".mp4"))
            res.append(render_clip(path, cfg, progress=lambda task=task: prog.advance(task)))
    typer.echo(json.dumps(res, indent=2))


@synth_cli.command("realism")
def realism(
    real: Path = typer.Option(..., "--real", help="folder of real underwater images (searched recursively)"),
    n: int = typer.Option(40, "--n", help="synthetic samples per preset"),
    preset: list[str] = typer.Option(["untuned", "default"], "--preset", help="presets to compare"),
    seed: int = typer.Option(0, "--seed"),
    size: str = typer.Option("320x240", "--size"),
    json_path: Optional[Path] = typer.Option(None, "--json", help="also write the numbers here"),
) -> None:
    """Statistics of degraded renders vs real images: EMD per statistic (table)."""
    from app.media.images import read_image
    from synth import realism as R

    if not real.is_dir():
        raise typer.BadParameter(f"{real} is not a folder")
    files = R.collect_real(real)
    if not files:
        raise typer.BadParameter(f"no images under {real}")
    real_st = R.stats_of(read_image(p) for p in files)
    results = {}
    with _progress() as prog:
        for p in preset:
            task = prog.add_task(f"preset {p}", total=n)
            syn = R.stats_of(R.synthetic_images(n, p, seed, _size(size), progress=lambda task=task: prog.advance(task)))
            results[p] = R.compare(real_st, syn)
    typer.echo(R.format_table(results, f"{len(files)} real images vs {n} renders per preset"))
    if json_path:
        json_path.write_text(json.dumps({"real_images": len(files), "results": results}, indent=2))
