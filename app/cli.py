"""`seascope` command line (typer). Thin: the same services as REST."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, NoReturn, Optional

import typer

from app import __version__

cli = typer.Typer(
    name="seascope",
    help="SeaScope — underwater vision workstation (after Islam, 2021).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
eval_cli = typer.Typer(help="Metrics over folders (table + JSON).", no_args_is_help=True)
cli.add_typer(eval_cli, name="eval")

#: Commands other systems contribute: (module, attribute, name, kind). kind "group" = a typer.Typer
#: mounted as a sub-command group, "loader" = a function returning one, "command" = a function
#: registered as a single command. Modules that are not present are skipped.
PLUGINS = (
    ("app.bench", "load", "bench", "loader"),
    ("synth.cli", "synth_cli", "synth", "group"),
    ("app.inference.tune", "tune_cli", "tune", "group"),
    ("app.importers.cli", "import_weights", "import-weights", "command"),
    ("training.cli", "train", "train", "command"),
    ("training.svam_train", "train_saliency", "train-saliency", "command"),
    ("training.suim_train", "train_suim", "train-suim", "command"),
    ("training.elight_train", "train_elight", "train-elight", "command"),
    ("training.evaluate", "eval_restoration", "eval-restoration", "command"),
    ("app.systems.gestures.cli", "gestures_cli", "gestures", "group"),
    ("app.annotation.cli", "datasets_cli", "datasets", "group"),
    ("app.batch.cli", "batch", "batch", "command"),
)


def _training_from_checkout() -> None:
    """`training/` is not installed (setup.py): from a source checkout its commands still mount."""
    from app.core.paths import CHECKOUT_DIR

    if (CHECKOUT_DIR / "training" / "__init__.py").is_file() and str(CHECKOUT_DIR) not in sys.path:
        sys.path.append(str(CHECKOUT_DIR))


def _mount_plugins(only: str | None = None) -> None:
    """Mount the plugin commands (all, or only the one named ``only``: importing every plugin
    costs seconds, so `seascope version` or `seascope gestures …` load just what they run)."""
    import importlib

    if getattr(cli, "_plugins_mounted", False):
        return
    done = cli.__dict__.setdefault("_plugins_done", set())
    for mod, attr, name, kind in PLUGINS:
        if (only is not None and name != only) or name in done:
            continue
        done.add(name)
        if mod.startswith("training."):
            _training_from_checkout()
        try:
            obj = getattr(importlib.import_module(mod), attr)
        except ModuleNotFoundError as exc:
            if exc.name and mod.startswith(exc.name):
                continue
            raise
        if kind == "command":
            cli.command(name=name)(obj)
        else:
            cli.add_typer(obj() if kind == "loader" else obj, name=name)
    if only is None:
        cli.__dict__["_plugins_mounted"] = True


def _invoked(argv: list[str]) -> str | None:
    """The plugin ``argv`` runs, ``""`` for a built-in command, None when unclear (help: mount all)."""
    first = next((a for a in argv if not a.startswith("-")), None)
    if first is None:
        return None
    if first in {p[2] for p in PLUGINS}:
        return first
    builtin = {c.name or (c.callback.__name__.replace("_", "-") if c.callback else "") for c in cli.registered_commands}
    builtin |= {g.name for g in cli.registered_groups if g.name}
    return "" if first in builtin else None


IMAGE_EXT = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"}


def fail(message: str, code: int = 2) -> NoReturn:
    typer.secho(f"error: {message}", err=True, fg="red")
    raise typer.Exit(code)


def _require_data(paths: list[Path], options: str) -> None:
    """Exit 2 with where the data goes when an evaluation folder is missing (no traceback)."""
    from app.core.real_dev import missing_data_message

    msg = missing_data_message(paths, options)
    if msg:
        fail(msg)


def parse_kv(pairs: list[str], raw_json: str | None) -> dict[str, Any]:
    params: dict[str, Any] = {}
    if raw_json:
        try:
            params.update(json.loads(raw_json))
        except json.JSONDecodeError as exc:
            fail(f"--params is not JSON: {exc}")
    for p in pairs:
        if "=" not in p:
            fail(f"--param expects key=value, got {p!r}")
        k, v = p.split("=", 1)
        try:
            params[k] = json.loads(v)
        except json.JSONDecodeError:
            params[k] = v
    return params


def _registry():
    from app.core.config import get_settings
    from app.inference.registry import Registry

    s = get_settings()
    return Registry(s.intra_op_threads, s.user_models_dir)


@cli.command()
def version() -> None:
    """Print the SeaScope version."""
    typer.echo(__version__)


@cli.command()
def serve(
    host: str = typer.Option(None, help="bind address (default 127.0.0.1)"),
    api_port: int = typer.Option(None, help="FastAPI port (default 8000)"),
    ui_port: int = typer.Option(None, help="viser dashboard port (default 8080)"),
    data_dir: Path = typer.Option(None, help="uploads, results and the SQLite database"),
    no_dashboard: bool = typer.Option(False, "--no-dashboard", help="REST API only"),
    allow_unauthenticated: bool = typer.Option(
        False, "--allow-unauthenticated", help="bind beyond loopback without SEASCOPE_API_TOKEN (trusted networks only)"
    ),
) -> None:
    """Start the REST API (OpenAPI at /docs) and the viser dashboard in one process."""
    import logging

    import uvicorn

    from app.core.config import Settings
    from app.main import create_app

    overrides: dict[str, Any] = {
        k: v
        for k, v in {"host": host, "api_port": api_port, "ui_port": ui_port, "data_dir": data_dir}.items()
        if v is not None
    }
    if no_dashboard:
        overrides["dashboard"] = False
    settings = Settings(**overrides)
    from app.core.access_policy import bind_refusal, is_loopback

    refusal = bind_refusal(settings.host, settings.api_token, allow_unauthenticated)
    if refusal:
        fail(refusal)
    if not is_loopback(settings.host) and not settings.api_token:
        typer.secho(
            f"warning: serving on {settings.host} without a token (--allow-unauthenticated)", err=True, fg="yellow"
        )
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from app.core.access_policy import public_host

    shown = public_host(None, settings.host)  # a URL one can open: never http://0.0.0.0
    typer.echo(
        f"SeaScope {__version__}: API http://{shown}:{settings.api_port}/docs · "
        f"dashboard http://{shown}:{settings.ui_port} · data {settings.data_dir.resolve()}"
    )
    app = create_app(settings)
    app.state.prepare_models = True  # start the default live models' backend selection in the background
    uvicorn.run(app, host=settings.host, port=settings.api_port, log_level="info")


@cli.command()
def models(
    json_out: bool = typer.Option(False, "--json", help="print the cards as a JSON list"),
    task: Optional[str] = typer.Option(None, help="only models of this task"),
) -> None:
    """List registered models (learned and classical) with their cards."""
    reg = _registry()
    cards = reg.cards(task)
    if json_out:
        from app.inference.served import card_out

        # runtime: the pinned / cached backend choice this machine serves (null: chosen on first use)
        typer.echo(json.dumps([card_out(reg, c, planned=True) for c in cards], indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    t = Table("id", "task", "kind", "version", "outputs", "licence", title="SeaScope models")
    for c in cards:
        t.add_row(c.id, c.task, c.kind, c.version, ", ".join(o.name for o in c.outputs), c.license)
    Console().print(t)


@cli.command("pipelines")
def pipelines_cmd(
    json_out: bool = typer.Option(False, "--json", help="print the named pipelines as a JSON list"),
) -> None:
    """List the named pipelines (id, name, stages); every model id is also a one-stage pipeline."""
    from app.pipeline.registry import Pipelines

    specs = Pipelines(_registry()).specs()
    rows: list[dict[str, Any]] = [
        {"id": p.id, "name": p.name, "description": p.description, "stages": [s.model_dump() for s in p.stages]}
        for p in specs
    ]
    if json_out:
        typer.echo(json.dumps(rows, indent=2))
        return
    for r in rows:
        typer.echo(f"{r['id']:<22} {' → '.join(s['name'] or s['model'] for s in r['stages'])}  ({r['name']})")


RUN_HELP = """Run a model or pipeline on an image, a folder/zip of images or a video.

Outputs: for an image `IMG.jpg`, each image-like output is written as `OUT_DIR/IMG.<output>.png`
and the other outputs (scores, boxes, timings) as `OUT_DIR/IMG.json`. For a video `CLIP.mp4`,
each image-like output becomes `OUT_DIR/CLIP.<output>.mp4` and `OUT_DIR/CLIP.json` is the index:
one entry per frame with its index, timestamp, non-image outputs and timings (`--frames` also
writes `OUT_DIR/CLIP/<frame index>/<output>.png`).
"""


@cli.command(help=RUN_HELP)
def run(
    model: str = typer.Argument(..., help="model or pipeline id (see `seascope models`)"),
    input: Path = typer.Argument(..., help="image, folder or zip of images, or video"),
    out_dir: Path = typer.Argument(..., help="output folder (created)"),
    param: list[str] = typer.Option([], "--param", "-p", help="model parameter key=value (repeatable)"),
    params: Optional[str] = typer.Option(None, help="parameters as a JSON object"),
    frames: bool = typer.Option(False, "--frames", help="videos: also write per-frame PNG folders"),
    step: int = typer.Option(1, min=1, help="videos: process every n-th frame"),
    max_frames: Optional[int] = typer.Option(None, min=1, help="videos: stop after this many frames"),
    overlay: bool = typer.Option(False, "--overlay", help="videos: burn frame/time/scores/boxes into the MP4s"),
) -> None:
    from app.inference.base import ParamError
    from app.media import MediaError
    from app.pipeline.registry import Pipelines, UnknownPipeline
    from app.workflows.run import run_on_path

    if not input.exists():
        fail(f"input {input} does not exist")
    try:
        pipelines = Pipelines(_registry())
        pipelines.build(model, parse_kv(param, params))
        summary = run_on_path(
            pipelines,
            model,
            input,
            out_dir,
            parse_kv(param, params),
            frames=frames,
            step=step,
            max_frames=max_frames,
            overlay=overlay,
        )
    except (UnknownPipeline, ParamError) as exc:
        fail(str(exc))
    except MediaError as exc:
        fail(str(exc), code=3)
    typer.echo(json.dumps(summary, indent=2))


@cli.command("sample-media")
def sample_media(
    out: Path = typer.Option(Path("sample_media"), help="output folder"),
    seconds: float = typer.Option(12.0, min=1.0),
    seed: int = typer.Option(0),
    quick: bool = typer.Option(False, "--quick", help="only the quick procedural stand-in clip and stills"),
) -> None:
    """Generate the project's own sample footage (deterministic for a seed): the ROV pilot's clip
    `rov_sample.mp4` from the data engine (its water model, textures and marine snow), stills, and
    the physics-based reef dive, stereo clip and multi-view set. `--quick` (or a missing data-engine
    extra) writes the procedural stand-in clip instead."""
    from synth.sample_clip import render_sample_clip, render_sample_images

    out.mkdir(parents=True, exist_ok=True)
    engine: Any = None
    if not quick:
        try:
            from synth import sample_media as engine
        except ImportError as exc:  # the data engine's extra (embreex) is not installed
            typer.echo(f"data engine unavailable ({exc}): writing the procedural stand-in clip", err=True)
    if engine is not None:
        clip = engine.render_rov_sample(out / "rov_sample.mp4", seconds=seconds, seed=seed)
    else:
        clip = render_sample_clip(out / "rov_sample.mp4", seconds=seconds, seed=seed)
    render_sample_images(out / "stills", seed=seed)
    if engine is not None:
        engine.render_sample_media(out, seed=seed)
    typer.echo(f"wrote {clip}, {out / 'stills'}" + ("" if engine is None else ", reef_dive.mp4, stereo/, multiview/"))


def _print_table(title: str, rows: list[tuple[str, str]]) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table("metric", "mean ± std", title=title)
    for r in rows:
        t.add_row(*r)
    Console(stderr=True).print(t)


@eval_cli.command("enhance")
def eval_enhance(
    ref: Path = typer.Option(..., help="folder of reference (ground-truth) images"),
    pred: Optional[Path] = typer.Option(None, help="folder of enhanced images (paired by file stem)"),
    model: Optional[str] = typer.Option(None, help="run this enhancement model on --input first"),
    input: Optional[Path] = typer.Option(None, help="folder of raw images for --model"),
    size: int = typer.Option(256, help="resize both to size×size first (the authors' protocol); 0 = no"),
    json_path: Optional[Path] = typer.Option(None, "--json", help="also write the full result here"),
) -> None:
    """PSNR / SSIM / UIQM (mean ± std) of enhanced images against references."""
    import tempfile

    from app.metrics.folders import evaluate_enhancement

    if (pred is None) == (model is None):
        fail("give either --pred DIR or --model ID with --input DIR")
    tmp = None
    if model is not None:
        if input is None or not input.is_dir():
            fail("--model needs --input DIR (a folder of raw images)")
        from app.pipeline.registry import Pipelines
        from app.workflows.run import run_on_path

        tmp = tempfile.TemporaryDirectory(prefix="seascope-eval-")
        pipelines = Pipelines(_registry())
        run_on_path(pipelines, model, input, Path(tmp.name), {}, only_outputs={"enhanced"})
        pred = Path(tmp.name)
    assert pred is not None  # --pred or --model (checked above)
    try:
        res = evaluate_enhancement(pred, ref, size=(size, size) if size else None)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    finally:
        if tmp is not None:
            tmp.cleanup()
    res["model"] = model
    _print_table(
        f"{model or pred} vs {ref} (n={res['n']})",
        [(k, f"{res[k]['mean']:.4f} ± {res[k]['std']:.4f}") for k in ("psnr", "ssim", "uiqm")],
    )
    if json_path:
        json_path.write_text(json.dumps(res, indent=2, default=float))
    typer.echo(json.dumps({k: res[k] for k in ("model", "n", "psnr", "ssim", "uiqm", "missing")}, default=float))


@eval_cli.command("saliency")
def eval_saliency(
    pred: Optional[Path] = typer.Option(None, help="folder of predicted saliency maps (with --gt)"),
    gt: Optional[Path] = typer.Option(
        None, help="folder of ground-truth masks (default with --model: real-dev ufo120/mask)"
    ),
    model: list[str] = typer.Option(
        [],
        "--model",
        help="run this registered model's `saliency` output on --images "
        "(repeatable; `default` = svam-net, svam-net-light, "
        "spectral-residual, deep-sesr-2x)",
    ),
    images: Optional[Path] = typer.Option(None, help="folder of images for --model (default: real-dev ufo120/lrd)"),
    threshold: int = typer.Option(128, help="--model: masks are binarised at >= threshold"),
    json_path: Optional[Path] = typer.Option(None, "--json", help="--model: write the full report (PR curves) here"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="--model: PR curves of all models in one PNG"),
) -> None:
    """Fβ^max (β²=0.3), S-measure (α=0.5) and MAE of saliency maps (--pred) or of models (--model) against masks."""
    from app.pipeline.outputs import jsonable

    if model:
        from app.metrics.saliency_eval import DEFAULT_MODELS, default_real_dev, evaluate_models, report_plot

        model = [m for name in model for m in (DEFAULT_MODELS if name == "default" else (name,))]

        images = images or default_real_dev() / "ufo120" / "lrd"
        gt = gt or default_real_dev() / "ufo120" / "mask"
        _require_data([images, gt], "--images DIR --gt DIR")
        try:
            rep = evaluate_models(_registry(), list(model), images, gt, threshold)
        except (FileNotFoundError, ValueError) as exc:
            fail(str(exc))
        rows = [(m.model, m.status, m.fbeta_max, m.s_measure, m.mae) for m in rep.models]
        for name, status, f, s, e in rows:
            typer.echo(
                f"{name:22s} " + (f"Fβmax {f:.4f}  S-measure {s:.4f}  MAE {e:.4f}" if status == "ok" else status),
                err=True,
            )
        if json_path:
            json_path.write_text(rep.model_dump_json(indent=2))
        if plot:
            report_plot(rep, plot)
        typer.echo(
            json.dumps(
                {"n": len(rep.names), "models": [m.model_dump(exclude={"precision", "recall"}) for m in rep.models]},
                indent=2,
            )
        )
        return
    if pred is None or gt is None:
        fail("give --pred DIR --gt DIR, or --model ID [--images DIR --gt DIR]")
    from app.metrics.folders import evaluate_saliency

    try:
        res = evaluate_saliency(pred, gt)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    typer.echo(json.dumps({k: v for k, v in jsonable(res).items() if k not in ("precision", "recall")}, indent=2))


@eval_cli.command("suim")
def eval_suim(
    model: list[str] = typer.Option(
        [], "--model", help="segmentation model id (repeatable; default: every registered segmentation model)"
    ),
    classes: int = typer.Option(8, help="5 (the dissertation's HD/WR/RO/RI/FV configuration) or 8"),
    images: Optional[Path] = typer.Option(None, help="folder of images (default: real-dev suim/images)"),
    masks: Optional[Path] = typer.Option(
        None, "--gt", "--masks", help="folder of SUIM RGB masks, paired by stem (default: real-dev suim/masks)"
    ),
    json_path: Optional[Path] = typer.Option(None, "--json", help="also write the full result here"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="confusion matrices (row-normalised) as a PNG"),
) -> None:
    """Per-class F score and IoU, mean F and mIoU of SUIM segmentation models (table + JSON)."""
    from app.metrics.suim_eval import confusion_plot, default_real_dev, evaluate_models, format_table

    if classes not in (5, 8):
        fail("--classes must be 5 or 8")
    images = images or default_real_dev() / "suim" / "images"
    masks = masks or default_real_dev() / "suim" / "masks"
    _require_data([images, masks], "--images DIR --masks DIR")
    reg = _registry()
    ids = list(model) or [c.id for c in reg.cards("segment")]
    if not ids:
        fail("no SUIM model registered")
    try:
        res = evaluate_models(reg, ids, images, masks, classes)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        fail(str(exc))
    typer.echo(format_table(res), err=True)
    payload = [r.model_dump() for r in res]
    if json_path:
        json_path.write_text(json.dumps(payload, indent=2))
    if plot:
        confusion_plot(res, plot)
    typer.echo(json.dumps(payload))


@eval_cli.command("detect")
def eval_detect(
    model: list[str] = typer.Option([], "--model", help="detector id (repeatable; default: the `divers` pipeline's)"),
    images: Path = typer.Option(..., help="folder of images"),
    gt: Path = typer.Option(
        ...,
        help="folder of ground truth per image stem: <stem>.json ({'boxes': [...]}, the "
        "REST box format) or a SUIM RGB mask (<stem>.png/.bmp; HD → diver, RO → robot)",
    ),
    iou: float = typer.Option(0.3, help="IoU a detection needs to match a ground-truth box"),
    score: float = typer.Option(0.5, help="operating point: detections at score >= this count"),
    json_path: Optional[Path] = typer.Option(None, "--json", help="also write the full result (PR curves) here"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PR curves of all models in one PNG"),
) -> None:
    """Recall, precision (at IoU ≥ --iou, score ≥ --score) and AP of diver/robot detectors (table + JSON)."""
    from app.metrics.detect_eval import evaluate_model, pair_gt, pr_plot
    from app.pipeline.best import TASK_PIPELINES, resolve

    reg = _registry()
    ids = list(model)
    if not ids:
        got = resolve(reg, next(t for t in TASK_PIPELINES if t.id == "divers"))
        ids = [got[0]] if got else []
    if not ids:
        fail("no detector registered")

    def boxes_of(model):  # the detector as `image -> boxes`, one closure per model
        return lambda img: model.predict(img)["boxes"]

    try:
        pairs = pair_gt(images, gt)
        res = [evaluate_model(boxes_of(reg.get(mid)), pairs, mid, iou, score) for mid in ids]
    except (FileNotFoundError, ValueError, KeyError) as exc:
        fail(str(exc))
    for r in res:
        for s_ in r.labels:
            typer.echo(
                f"{r.model:16s} {s_.label:6s} gt {s_.n_gt:4d}  det {s_.n_det:4d}  "
                f"recall {s_.recall if s_.recall is not None else float('nan'):.3f}  "
                f"precision {s_.precision if s_.precision is not None else float('nan'):.3f}  "
                f"AP {s_.ap if s_.ap is not None else float('nan'):.3f}",
                err=True,
            )
    payload = [r.model_dump(exclude={"labels": {"__all__": {"pr_recall", "pr_precision"}}}) for r in res]
    if json_path:
        json_path.write_text(json.dumps([r.model_dump() for r in res], indent=2))
    if plot:
        pr_plot(res, plot)
    typer.echo(json.dumps(payload))


@eval_cli.command("quality")
def eval_quality(
    distorted: Optional[Path] = typer.Option(
        None, help="folder of distorted images, label 0 (default: real-dev euvp/distorted)"
    ),
    good: Optional[Path] = typer.Option(
        None, help="folder of good-quality images, label 1 (default: real-dev euvp/reference)"
    ),
    model: str = typer.Option("e-light", help="learned quality model scored next to UIQM and UICM"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of the score distributions side by side"),
    json_path: Optional[Path] = typer.Option(None, "--json", help="also write the full result here"),
) -> None:
    """AUC and Youden-J threshold of E-Light, UIQM and UICM for distorted vs good images."""
    from app.metrics.quality_eval import default_dirs, default_scorers, distribution_plot, evaluate_scorers

    d0, g0 = default_dirs()
    _require_data([distorted or d0, good or g0], "--distorted DIR --good DIR")
    try:
        rep = evaluate_scorers(default_scorers(_registry(), model), distorted or d0, good or g0)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    for r in rep.scores:
        typer.echo(
            f"{r.name:10s} "
            + (f"AUC {r.auc:.3f}  threshold {r.threshold:.4f}  J {r.youden_j:.3f}" if r.status == "ok" else r.status),
            err=True,
        )
    if plot:
        distribution_plot(rep, plot)
    if json_path:
        json_path.write_text(rep.model_dump_json(indent=2))
    typer.echo(
        json.dumps(
            {
                "n_distorted": rep.n_distorted,
                "n_good": rep.n_good,
                "scores": [r.model_dump(exclude={"distorted", "good"}) for r in rep.scores],
            }
        )
    )


def main() -> None:
    _mount_plugins(_invoked(sys.argv[1:]))
    try:
        cli()
    except KeyboardInterrupt:  # pragma: no cover
        sys.exit(130)


if __name__ == "__main__":
    main()
