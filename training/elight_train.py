"""`seascope train-elight`: train the E-Light discriminator entangled with FUnIE-GAN (CPU, resumable).

Dissertation Ch. 8 'How to Enable On-demand Image Enhancement?': G (FUnIE-GAN generator) and its
primary discriminator D play the usual game (L_GAN, here LSGAN + 0.7·L1 + 0.3·content as in
``training.cli``); E-Light is trained **only** by ``L_BCE(E(img), D(img, cond))`` (D detached), so
it never feeds gradients into G or D. One step:

1. ``fake = G(x)``;
2. D step: LSGAN with real ``(y, x)`` → 1 and fakes ``(G(x), x)`` → 0 **and ``(x, x)`` → 0** — our
   addition: the un-enhanced input is the output of the identity "enhancer"; with a pre-trained G
   the generated images alone are too close to the references for D (and hence E) to learn what
   a distorted frame looks like, which is exactly what the quality gate must recognise;
3. G step (adversarial weight 0.05 as the project's FUnIE-GAN recipe);
4. E step: BCE of E's patch logits on ``[y, G(x), x]`` against D's clipped patch outputs.

Data (never EUVP — that is the evaluation set): the project's FUnIE-GAN ``mix`` items
(``training.data.training_items``): UFO-120 lrd → hr pairs, USR-248 hr degraded on the fly by
``random_degrade``, synthetic enhance pairs from the data engine (+ their random degradations).
G starts from the shipped FUnIE-GAN training weights when ``--init-g`` exists (else from scratch).
Patches 128×128, batch 8; E scores whole frames resized to 128×128 at inference.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path
from typing import Optional

import typer

DEFAULT_INIT_G = Path("/tmp/runs/funie-gan/final.pt")


def train_elight(
    steps: int = typer.Option(3000, help="optimisation steps (the budget usually stops earlier)"),
    batch: int = typer.Option(8),
    patch: int = typer.Option(128),
    lr: float = typer.Option(2e-4, help="Adam lr for G, D and E (β 0.5, 0.99)"),
    width: float = typer.Option(0.25, help="generator width (must match --init-g)"),
    d_width: float = typer.Option(0.5, help="primary discriminator width"),
    e_width: float = typer.Option(1.0, help="E-Light width"),
    adv_weight: float = typer.Option(0.05),
    init_g: Optional[Path] = typer.Option(DEFAULT_INIT_G, help="FUnIE-GAN generator weights (final.pt / ckpt.pt)"),
    out: Path = typer.Option(Path("runs/e-light"), help="run directory"),
    cache: Path = typer.Option(Path("runs/.cache"), help="synthetic-frame cache folder"),
    seed: int = typer.Option(0),
    max_minutes: float = typer.Option(18.0, help="wall-clock budget (0 = none)"),
    resume: bool = typer.Option(False),
    threads: int = typer.Option(1),
    ckpt_every: int = typer.Option(50),
) -> None:
    """Train E-Light alongside FUnIE-GAN (G, D) with the entangled BCE loss."""
    import torch

    from . import losses as L
    from .data import Sampler, training_items
    from .models.common import count_params, init_normal
    from .models.discriminators import FunieDiscriminator
    from .models.e_light import ELight, entangled_bce
    from .models.funie_gan import FunieGenerator
    from .plot import line_plot
    from .schedule import half_cosine, run_fraction, set_lr

    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    out.mkdir(parents=True, exist_ok=True)
    G, D, E = FunieGenerator(width), FunieDiscriminator(width=d_width), ELight(e_width)
    for m in (G, D, E):
        init_normal(m)
    g_init = None
    if init_g is not None and Path(init_g).is_file():
        sd = torch.load(init_g, map_location="cpu", weights_only=False)
        G.load_state_dict(sd.get("model", sd))
        g_init = str(init_g)
    opts = {k: torch.optim.Adam(m.parameters(), lr=lr, betas=(0.5, 0.99)) for k, m in (("g", G), ("d", D), ("e", E))}
    items, desc = training_items("funie-gan", "mix", cache, seed)
    sampler = Sampler(items, seed)
    content = L.make_content(None)
    cfg = {"steps": steps, "batch": batch, "patch": patch, "lr": lr, "width": width, "d_width": d_width,
           "e_width": e_width, "adv_weight": adv_weight, "init_g": g_init, "seed": seed, "threads": threads,
           "max_minutes": max_minutes, "data_desc": desc, "e_parameters": count_params(E),
           "loss_e": "BCE(E patch logits, clip(D(img, x), 0, 1)) on [reference, G(x), x]",
           "torch": torch.__version__}
    ckpt_path, start, prior = out / "ckpt.pt", 0, 0.0
    if resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, map_location="cpu", weights_only=False)
        for k, m in (("g", G), ("d", D), ("e", E)):
            m.load_state_dict(ck[k])
            opts[k].load_state_dict(ck["opt_" + k])
        start, prior = int(ck["step"]), float(ck["train_seconds"])
        sampler.rng.bit_generator.state = ck["np_rng"]
        torch.set_rng_state(ck["torch_rng"])
        typer.echo(f"resumed at step {start}", err=True)
    else:
        (out / "log.csv").unlink(missing_ok=True)
    (out / "config.json").write_text(json.dumps(cfg, indent=2, default=str))
    t0 = time.time()

    def elapsed() -> float:
        return time.time() - t0 + prior

    def save(step: int) -> None:
        tmp = ckpt_path.with_suffix(".tmp")
        state = {k: m.state_dict() for k, m in (("g", G), ("d", D), ("e", E))}
        state.update({"opt_" + k: o.state_dict() for k, o in opts.items()})
        state.update(step=step, train_seconds=elapsed(), np_rng=sampler.rng.bit_generator.state,
                     torch_rng=torch.get_rng_state(), config=cfg)
        torch.save(state, tmp)
        tmp.replace(ckpt_path)

    fields = ["step", "time_s", "lr", "d", "g_total", "g_adv", "e_bce", "e_real", "e_fake", "e_input",
              "d_real", "d_fake", "d_input"]
    log_f = open(out / "log.csv", "a", newline="")
    log_w = csv.DictWriter(log_f, fieldnames=fields)
    if log_f.tell() == 0:
        log_w.writeheader()
    for m in (G, D, E):
        m.train()
    step = start
    while step < steps:
        frac = run_fraction(step, steps, elapsed(), max_minutes)
        if frac is None:
            typer.echo(f"time budget reached at step {step}", err=True)
            break
        lr_now = half_cosine(lr, frac)
        set_lr(opts.values(), lr_now)
        x, y = (torch.from_numpy(a) for a in sampler.enhance_batch(batch, patch))
        n = x.shape[0]
        fake = G(x)
        # D: real (y | x) → 1; generated (G(x) | x) and identity (x | x) → 0
        d_all = D(torch.cat([y, fake.detach(), x]), torch.cat([x, x, x]))
        d_real, d_fake = d_all[:n], d_all[n:]
        ld = L.lsgan_d(d_real, d_fake)
        opts["d"].zero_grad(set_to_none=True)
        ld.backward()
        opts["d"].step()
        # G: the usual FUnIE-GAN objective against the updated D
        terms = L.funie_paired_g(fake, y, D(fake, x), content, lambda_adv=adv_weight)
        opts["g"].zero_grad(set_to_none=True)
        terms["total"].backward()
        opts["g"].step()
        # E-Light: entangled BCE against D's judgement of the same images (outside the min-max game)
        imgs = torch.cat([y, fake.detach(), x])
        with torch.no_grad():
            d_t = D(imgs, torch.cat([x, x, x]))
        e_logits = E(imgs)
        le = entangled_bce(e_logits, d_t)
        opts["e"].zero_grad(set_to_none=True)
        le.backward()
        opts["e"].step()
        step += 1
        with torch.no_grad():
            es = torch.sigmoid(e_logits).mean(dim=(1, 2, 3))
            dc = d_t.clamp(0, 1).mean(dim=(1, 2, 3))
        row = {"step": step, "time_s": round(elapsed(), 1), "lr": f"{lr_now:.3g}", "d": round(float(ld.detach()), 5),
               "g_total": round(float(terms["total"].detach()), 5), "g_adv": round(float(terms["adv"]), 5),
               "e_bce": round(float(le.detach()), 5),
               **{f"e_{k}": round(float(es[i * n:(i + 1) * n].mean()), 4) for i, k in enumerate(("real", "fake", "input"))},
               **{f"d_{k}": round(float(dc[i * n:(i + 1) * n].mean()), 4) for i, k in enumerate(("real", "fake", "input"))}}
        log_w.writerow(row)
        if step % 10 == 0:
            log_f.flush()
            typer.echo(f"step {step} D {row['d']:.3f} E {row['e_bce']:.3f} E(real/fake/input) "
                       f"{row['e_real']:.2f}/{row['e_fake']:.2f}/{row['e_input']:.2f} {elapsed():.0f}s", err=True)
        if step % ckpt_every == 0:
            save(step)
    log_f.close()
    save(step)
    cfg.update(steps_done=step, train_seconds_total=round(elapsed(), 1))
    torch.save({"model": E.state_dict(), "config": cfg, "step": step}, out / "final.pt")
    torch.save({"model": G.state_dict(), "config": {**cfg, "what": "generator trained alongside"}, "step": step},
               out / "generator.pt")
    with open(out / "log.csv") as f:
        rows = list(csv.DictReader(f))
    if rows:
        st = [float(r["step"]) for r in rows]
        series = {k: (st, [float(r[k]) for r in rows]) for k in ("e_bce", "d", "e_real", "e_fake", "e_input")}
        line_plot(out / "loss.png", series, title="E-Light: entangled BCE, D loss, E scores (smoothed)", smooth=25)
    typer.echo(json.dumps(cfg, default=str))


# -- export ----------------------------------------------------------------------------------------

DEVIATIONS = [
    "layers are ours (the dissertation publishes none): 4 stride-2 4x4 convs (16-32-64-128) + 4x4 logit conv, "
    "patch output averaged; {params} parameters ({kb} kB fp32) vs the published 2.1 MB module",
    "primary D also learns the un-enhanced input (x | x) as fake, so E-Light's soft labels cover distorted frames",
    "generator FUnIE-GAN width x{width} started from the project's FUnIE-GAN training weights ({init}); "
    "{steps} steps of batch {batch} on 128x128 patches within a {minutes}-minute CPU budget",
    "scores frames resized to 128x128 (the training patch size), not 256x256",
]


def ship(weights: Path, models_dir: Path | None = None) -> Path:
    """Export E-Light (final.pt) to ``app/models/e-light/model.onnx`` (opset 17, any input size,
    resized to 128² inside the graph) and write its ``card.json``; returns the folder."""
    import hashlib

    import numpy as np
    import onnxruntime as ort
    import torch

    from .models.common import count_params
    from .models.e_light import NET_SIZE, ELight, ELightExport

    ck = torch.load(weights, map_location="cpu", weights_only=False)
    cfg = ck["config"]
    net = ELight(float(cfg.get("e_width", 1.0)))
    net.load_state_dict(ck["model"])
    wrapper = ELightExport(net).eval()  # export restores the wrapper's mode: it must be eval
    folder = (models_dir or Path(__file__).resolve().parents[1] / "app" / "models") / "e-light"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "model.onnx"
    with torch.no_grad():
        torch.onnx.export(wrapper, (torch.zeros(1, 3, 240, 320),), str(path), input_names=["input"],
                          output_names=["quality"], opset_version=17, dynamo=False, do_constant_folding=True,
                          dynamic_axes={"input": {2: "height", 3: "width"}})
    x = np.random.default_rng(0).uniform(-1, 1, (1, 3, 300, 400)).astype(np.float32)
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    o = sess.run(None, {"input": x})[0]
    with torch.no_grad():
        r = wrapper(torch.from_numpy(x)).numpy()
    t0 = time.time()
    for _ in range(10):
        sess.run(None, {"input": x})
    ms = (time.time() - t0) / 10 * 1000
    params = count_params(net)
    card = {
        "id": "e-light", "name": "E-Light quality discriminator", "task": "quality", "kind": "onnx",
        "version": "0.1.0",
        "architecture": "E-Light (Ch. 8): shallow unconditional PatchGAN-style critic entangled with FUnIE-GAN's "
                        "discriminator through BCE; 4 stride-2 4x4 conv + LeakyReLU(0.2) (+BN) + 4x4 logit conv; "
                        f"score = mean patch sigmoid on the frame resized to {NET_SIZE}x{NET_SIZE} inside the graph",
        "parameters": params,
        "inputs": [{"name": "image", "value_range": [-1, 1], "resize": "none"}],
        "outputs": [{"name": "quality", "kind": "scalar", "dtype": "float", "value_range": [0, 1], "onnx_output": 0,
                     "description": "image-quality score in [0, 1] (1 = good); the dissertation gates enhancement "
                                    "at 0.40-0.55"}],
        "selection_size": [320, 240],
        "weights": {"file": "model.onnx", "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                    "bytes": path.stat().st_size, "precision": "fp32"},
        "training": {**{k: v for k, v in cfg.items()}, "weights": str(weights)},
        "metrics": {},
        "onnx": {"opset": 17, "input": "input (1, 3, H, W) float32 RGB in [-1, 1], any size",
                 "max_abs_diff_vs_torch": float(np.abs(o - r).max()), "ms_per_frame_cpu_1_thread": round(ms, 2)},
        "deviations": [d.format(params=params, kb=round(params * 4 / 1024), width=cfg.get("width"),
                                init=cfg.get("init_g"), steps=cfg.get("steps_done"), batch=cfg.get("batch"),
                                minutes=cfg.get("max_minutes")) for d in DEVIATIONS],
        "license": "MIT",
        "references": ["Islam 2021 dissertation, Ch. 8 'How to Enable On-demand Image Enhancement?'",
                       "Islam, Xia, Sattar: Fast underwater image enhancement for improved visual perception, "
                       "RA-L 2020 (FUnIE-GAN)"],
        "dissertation": "Chapter 8, 'How to Enable On-demand Image Enhancement?' (E-Light)",
        "notes": "Metrics: `seascope eval quality` (real-dev EUVP distorted vs reference).",
    }
    old = folder / "card.json"
    if old.exists():
        card["metrics"] = json.loads(old.read_text()).get("metrics", {})
    old.write_text(json.dumps(card, indent=2, default=str))
    return folder


def record_metrics(result: dict, models_dir: Path | None = None) -> None:
    """Store the `eval quality` summary under ``metrics`` of the E-Light card."""
    p = (models_dir or Path(__file__).resolve().parents[1] / "app" / "models") / "e-light" / "card.json"
    card = json.loads(p.read_text())
    card["metrics"] = result
    p.write_text(json.dumps(card, indent=2, default=str))
