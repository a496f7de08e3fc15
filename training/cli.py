"""`seascope train <model>`: CPU training with progress, validation, checkpoints and logs.

Mounted by the app CLI as ``seascope train``; :func:`train` is a typer command function.
Each run directory (``--out``) holds ``ckpt.pt`` (model + optimisers + step + RNG states, used
by ``--resume``), ``config.json``, ``log.csv`` (per-step loss terms), ``val.csv`` (PSNR/SSIM on
real-dev every ``--val-every`` steps), ``loss.png`` / ``val.png`` and ``final.pt`` (weights).
"""

from __future__ import annotations

import csv
import json
import random
import time
from pathlib import Path
from typing import Optional

import numpy as np
import typer

DEFAULT_STEPS = {"funie": 4000, "funie-up": 2000, "sesr": 3000, "srdrm": 2000}
DEFAULT_BATCH = {"funie": 8, "funie-up": 4, "sesr": 4, "srdrm": 8}
DEFAULT_PATCH = {"funie": 128, "funie-up": 128, "sesr": 64, "srdrm": 48}  # LR patch for SR/SESR
LR = {"funie": 3e-4, "funie-up": 3e-4, "sesr": 2e-4, "srdrm": 2e-4}


def cpu_has_bf16() -> bool:
    """True when the CPU computes bf16 natively (AVX512-BF16 or AMX); elsewhere autocast is slower."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def _seed_all(seed: int) -> None:
    import torch

    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def validation_set(
    family: str, scale: int, limit: int = 4, data: str = "mix"
) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray | None]]:
    """(name, input, reference, mask) from real-dev — the *evaluation* split of each family (used
    only to watch progress; checkpoints are not selected by it); with ``--data euvp-real`` the first
    `limit` pairs of the held-out EUVP validation split instead."""
    from .data import REAL_DEV, list_images, read_mask, read_rgb

    out = []
    if family in ("funie", "funie-up") and data.startswith("euvp-real"):  # the held-out real EUVP pairs
        from .euvp_real import read_pairs

        return [(n, x, y, None) for n, x, y in read_pairs("val", limit=limit)]
    if family == "srdrm" and data == "sr-real":  # the held-out real frames (training.sr_real)
        from .sr_real import validation_triples

        return validation_triples(scale, limit=limit)
    if family in ("funie", "funie-up"):
        for p in list_images(REAL_DEV / "euvp" / "distorted")[:limit]:
            out.append((p.name, read_rgb(p), read_rgb(REAL_DEV / "euvp" / "reference" / p.name), None))
    elif family == "sesr":
        for p in list_images(REAL_DEV / "ufo120" / "lrd")[:limit]:
            hr = read_rgb(REAL_DEV / "ufo120" / "hr" / p.name)
            lrd = read_rgb(p)
            h, w = hr.shape[0] // scale, hr.shape[1] // scale
            if lrd.shape[:2] != (h, w):
                from .data import resize

                lrd = resize(lrd, (w, h))
            mp = REAL_DEV / "ufo120" / "mask" / p.name
            out.append((p.name, lrd, hr, read_mask(mp, (w, h)) if mp.exists() else None))
    else:
        for p in list_images(REAL_DEV / "usr248" / f"lr_{scale}x")[:limit]:
            out.append((p.name, read_rgb(p), read_rgb(REAL_DEV / "usr248" / "hr" / p.name), None))
    return out


def ema_update(avg, net, decay: float) -> None:
    """avg ← decay·avg + (1 − decay)·net for parameters; buffers (BatchNorm statistics) copied."""
    import torch

    with torch.no_grad():
        for a, p in zip(avg.parameters(), net.parameters()):
            a.mul_(decay).add_(p.detach(), alpha=1.0 - decay)
        for a, b in zip(avg.buffers(), net.buffers()):
            a.copy_(b)


def pad_kernel(w, shape):
    """A conv kernel zero-padded (centred) to a larger odd kernel of the same channels, e.g. SRDRM's 5×5
    output conv → SRDRM-GAN's 9×9, which computes the same function; None when that does not apply."""
    import torch.nn.functional as F

    if w.dim() != 4 or len(shape) != 4 or tuple(w.shape[:2]) != tuple(shape[:2]):
        return None
    dh, dw = shape[2] - w.shape[2], shape[3] - w.shape[3]
    if dh < 0 or dw < 0 or dh % 2 or dw % 2 or (dh == dw == 0):
        return None
    return F.pad(w, (dw // 2, dw // 2, dh // 2, dh // 2))


def _validate(net, family: str, scale: int, vset, bf16: bool) -> dict:
    import torch

    from app.metrics.image_quality import paired_quality

    from .data import from_tensor_img, resize, to_tensor_img

    if not vset:
        return {}
    net.eval()
    ps, ss, base_p, base_s = [], [], [], []
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        for _name, x, ref, _m in vset:
            out = net(torch.from_numpy(to_tensor_img(x)))
            y = out[1] if isinstance(out, tuple) else out
            pred = from_tensor_img(y.float().numpy())
            size = (256, 256) if family in ("funie", "funie-up") else None
            if pred.shape != ref.shape:
                pred = resize(pred, (ref.shape[1], ref.shape[0]))
            q = paired_quality(pred, ref, size=size)
            base = x if family in ("funie", "funie-up") else resize(x, (ref.shape[1], ref.shape[0]))
            b = paired_quality(base, ref, size=size)
            ps.append(q["psnr"])
            ss.append(q["ssim"])
            base_p.append(b["psnr"])
            base_s.append(b["ssim"])
    net.train()
    return {
        "psnr": float(np.mean(ps)),
        "ssim": float(np.mean(ss)),
        "baseline_psnr": float(np.mean(base_p)),
        "baseline_ssim": float(np.mean(base_s)),
    }


def train(
    model: str = typer.Argument(
        ..., help="funie-gan | funie-gan-up | deep-sesr-2x|3x|4x[-2d] | srdrm-2x|4x|8x | srdrm-gan-2x|4x"
    ),
    steps: int = typer.Option(0, help="optimisation steps (0 = the model's default recipe)"),
    batch: int = typer.Option(0, help="batch size (0 = default)"),
    patch: int = typer.Option(0, help="training patch size; the LR patch for SR/SESR (0 = default)"),
    resume: bool = typer.Option(False, help="continue from OUT/ckpt.pt"),
    data: str = typer.Option(
        "mix",
        help="synth | mix (real-dev training split + synthetic) | euvp-real "
        "(FUnIE-GAN: the real EUVP pairs, training.euvp_real) | euvp-real-broad | "
        "euvp-real-scenes (+ SUIM frames degraded) | sr-real (SRDRM: "
        "SUIM + EUVP-reference HR frames, training.sr_real) | DIR",
    ),
    out: Path = typer.Option(Path("runs/train"), help="run directory (checkpoints, logs, plots)"),
    seed: int = typer.Option(0, help="random seed (data, init, augmentation)"),
    bf16: bool = typer.Option(True, help="bf16 autocast on CPU (loss kept in fp32)"),
    vgg_weights: Optional[Path] = typer.Option(
        None, help="torchvision VGG-19 state dict: enables the VGG content loss"
    ),
    val_every: int = typer.Option(250, help="validate on real-dev every N steps (0 = never)"),
    width: float = typer.Option(1.0, help="channel width multiplier (1.0 = the published architecture)"),
    lr: float = typer.Option(0.0, help="Adam learning rate (0 = default)"),
    init: Optional[Path] = typer.Option(
        None, help="initialise from these weights (final.pt/ckpt.pt, or a shipped model.onnx; matching keys)"
    ),
    adv_weight: float = typer.Option(-1.0, help="adversarial weight for GAN models (-1 = default)"),
    ckpt_every: int = typer.Option(200, help="checkpoint every N steps"),
    threads: int = typer.Option(2, help="torch intra-op threads"),
    content_weight: float = typer.Option(
        -1.0,
        help="SRDRM: weight of the content term (VGG-19 when --vgg-weights, else the "
        "(1-SSIM) + Sobel substitute); -1 = 0.1 for SRDRM-GAN, 0 for SRDRM",
    ),
    residual: bool = typer.Option(
        False,
        help="global-skip variant: FUnIE-GAN output = input + correction, SRDRM "
        "output = bicubic + detail; the net starts as that identity/bicubic",
    ),
    interp_init: bool = typer.Option(
        True, help="SRDRM: start from bilinear interpolation (see models.srdrm.interpolation_init)"
    ),
    ema: float = typer.Option(
        0.0,
        help="keep an exponential moving average of the weights with this decay "
        "(e.g. 0.995); validation and final.pt then use the average (0 = off)",
    ),
    identity_weight: float = typer.Option(
        0.4,
        help="FUnIE-GAN / Deep SESR mix: sampling weight of each clean real "
        "frame as an unchanged (identity) pair; 0.4 ≈ 9 % of samples",
    ),
    warmup: int = typer.Option(
        -1,
        help="linear LR warm-up over the first N steps of this session "
        "(-1 = 50 with --init or --resume, else 0): a full first Adam step "
        "knocks a fine-tuned model off its optimum",
    ),
    substitute: str = typer.Option(
        "ssim+grad",
        help="content substitute without VGG weights: ssim+grad ((1-SSIM) + Sobel-gradient L1) | ssim (1-SSIM only)",
    ),
    shallow: str = typer.Option(
        "mild",
        help="FUnIE-GAN / Deep SESR mix: how clean frames are degraded on the fly — "
        "mild (one transmission, the UFO-120 statistics) | revised (separate "
        "backscatter, green/blue hue) | shallow (either, equal odds)",
    ),
    max_minutes: float = typer.Option(
        0.0,
        help="wall-clock budget: stop (checkpointed) after this many minutes; "
        "the LR schedule then follows elapsed time (0 = no limit)",
    ),
) -> None:
    """Train a restoration model on CPU (resumable), logging losses and real-dev validation."""
    import torch
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from . import losses as L
    from .data import Sampler, training_items
    from .runlog import append_csv_row
    from .schedule import half_cosine, run_fraction, set_lr, warmup_factor
    from .zoo import build, spec

    torch.set_num_threads(threads)
    if bf16 and not cpu_has_bf16():
        typer.echo(
            "this CPU has no native bf16 (AVX512-BF16/AMX): bf16 autocast would be emulated and slow; training in fp32",
            err=True,
        )
        bf16 = False
    sp = spec(model)
    fam = sp.family
    steps = steps or DEFAULT_STEPS[fam]
    batch = batch or DEFAULT_BATCH[fam]
    patch = patch or DEFAULT_PATCH[fam]
    lr = lr or LR[fam]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / "ckpt.pt"
    _seed_all(seed)

    net = build(model, width, residual)
    from .models.common import init_normal

    if fam in ("funie", "funie-up"):
        init_normal(net)
    if residual and hasattr(net, "zero_output"):
        net.zero_output()  # start exactly at the skip path (identity / bicubic); --init overwrites what it holds
    if fam == "srdrm" and interp_init and not residual:
        from .models.srdrm import freeze_interpolation_path, interpolation_init

        if init is None:
            interpolation_init(net)  # start as bicubic-like interpolation, learn the residual detail
        freeze_interpolation_path(net)
    disc = None
    if fam == "funie":
        from .models.discriminators import FunieDiscriminator

        disc = FunieDiscriminator()
        init_normal(disc)
    elif fam == "srdrm" and sp.gan:
        from .models.discriminators import SrdrmDiscriminator

        disc = SrdrmDiscriminator(width=0.5, sigmoid=False)
    if init is not None:
        from_onnx = init.suffix.lower() == ".onnx"  # a shipped model (app/models/<id>/model.onnx)
        if from_onnx:
            from .onnx_weights import onnx_state_dict

            try:
                sd = onnx_state_dict(init)
            except ValueError as e:
                raise typer.BadParameter(str(e), param_hint="--init") from e
        else:
            sd = torch.load(init, map_location="cpu", weights_only=False)  # our own ckpt.pt files hold configs too
            sd = sd.get("model", sd)
        if fam == "funie-up":
            sd = net.generator_keys(sd)
        own = net.state_dict()
        ok = {k: v for k, v in sd.items() if k in own and own[k].shape == v.shape}
        ok.update(
            {
                k: pad_kernel(v, own[k].shape)
                for k, v in sd.items()
                if k in own and k not in ok and pad_kernel(v, own[k].shape) is not None
            }
        )
        net.load_state_dict(ok, strict=False)
        typer.echo(f"initialised {len(ok)}/{len(own)} tensors from {init}")
        missing = [k for k in own if k not in ok and not k.endswith("num_batches_tracked")]
        if from_onnx and missing:
            typer.echo(
                f"warning: {len(missing)} tensors are not in {init.name} (BatchNorm folded into convolutions "
                f"by the export, e.g. {missing[0]}); they start from their fresh initialisation",
                err=True,
            )
    if fam == "funie-up":
        g_params = list(net.g_f.parameters()) + list(net.g_r.parameters())
        d_params = list(net.d_x.parameters()) + list(net.d_y.parameters())
    else:
        g_params = list(net.parameters())
        d_params = list(disc.parameters()) if disc is not None else []
    opt_g = torch.optim.Adam(g_params, lr=lr, betas=(0.5, 0.99))
    opt_d = torch.optim.Adam(d_params, lr=lr, betas=(0.5, 0.99)) if d_params else None
    if adv_weight < 0:
        adv_weight = {"funie": 0.05, "funie-up": 1.0, "sesr": 0.0, "srdrm": 1e-3}[fam]
    if substitute not in L.SUBSTITUTES:
        raise typer.BadParameter(f"one of {sorted(L.SUBSTITUTES)}", param_hint="--substitute")
    content = L.make_content(vgg_weights, layer=31 if fam.startswith("funie") else 34, substitute=substitute)

    try:
        items, data_desc = training_items(model, data, out.parent / ".cache", seed, identity_weight, shallow)
    except ValueError as e:
        raise typer.BadParameter(str(e), param_hint="--shallow") from e
    if identity_weight != 0.4:
        data_desc["identity_weight"] = identity_weight
    if shallow != "mild":
        data_desc["shallow"] = shallow
    sampler = Sampler(items, seed)
    cfg = {
        "model": model,
        "steps": steps,
        "batch": batch,
        "patch": patch,
        "data": data,
        "data_desc": data_desc,
        "seed": seed,
        "bf16": bf16,
        "width": width,
        "lr": lr,
        "adv_weight": adv_weight,
        "content": (
            (
                "vgg19 relu3_1 (normalised trunk, relative L2, 128² crop)"
                if type(content).__name__ == "VGGTrunkContent"
                else "vgg19"
            )
            if vgg_weights
            else {"ssim+grad": "substitute: (1-SSIM) + Sobel-gradient L1", "ssim": "substitute: (1-SSIM)"}[substitute]
        ),
        "scale": sp.scale,
        "torch": torch.__version__,
        "threads": threads,
        "init": str(init) if init else None,
        "interp_init": bool(fam == "srdrm" and interp_init and not residual),
        "residual": residual,
        "content_weight": content_weight,
    }
    if warmup < 0:
        warmup = 50 if (init is not None or resume) else 0
    cfg["warmup"] = warmup
    if not 0.0 <= ema < 1.0:
        raise typer.BadParameter("a decay in [0, 1)", param_hint="--ema")
    cfg["ema"] = ema
    ema_net = None
    if ema > 0:
        import copy

        ema_net = copy.deepcopy(net).eval()
        for q in ema_net.parameters():
            q.requires_grad_(False)
    start = 0
    prior_s = 0.0
    if resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, map_location="cpu", weights_only=False)
        net.load_state_dict(ck["model"])
        if ema_net is not None:
            ema_net.load_state_dict(ck.get("ema") or ck["model"])
        opt_g.load_state_dict(ck["opt_g"])
        if disc is not None and ck.get("disc") is not None:
            disc.load_state_dict(ck["disc"])
        if opt_d is not None and ck.get("opt_d") is not None:
            opt_d.load_state_dict(ck["opt_d"])
        start = int(ck["step"])
        prior_s = float(ck.get("train_seconds", 0.0))
        torch.set_rng_state(ck["torch_rng"])
        sampler.rng.bit_generator.state = ck["np_rng"]
        typer.echo(f"resumed {model} at step {start}")
    elif not resume:
        for f in ("log.csv", "val.csv"):
            (out / f).unlink(missing_ok=True)
    (out / "config.json").write_text(json.dumps(cfg, indent=2, default=str))

    vset = validation_set(
        fam, sp.scale, limit=32 if data.startswith("euvp-real") or data == "sr-real" else 4, data=data
    )
    log_f = open(out / "log.csv", "a", newline="")
    log_w = None
    val_rows: list[dict] = []
    if (out / "val.csv").exists():
        with open(out / "val.csv") as f:
            val_rows = list(csv.DictReader(f))

    def save_ckpt(step: int) -> None:
        tmp = ckpt_path.with_suffix(".tmp")
        torch.save(
            {
                "model": net.state_dict(),
                "opt_g": opt_g.state_dict(),
                "ema": ema_net.state_dict() if ema_net is not None else None,
                "disc": disc.state_dict() if disc is not None else None,
                "opt_d": opt_d.state_dict() if opt_d is not None else None,
                "step": step,
                "train_seconds": time.time() - t0 + prior_s,
                "torch_rng": torch.get_rng_state(),
                "np_rng": sampler.rng.bit_generator.state,
                "config": cfg,
            },
            tmp,
        )
        tmp.replace(ckpt_path)

    def val(step: int) -> None:
        r = _validate(ema_net if ema_net is not None else net, fam, sp.scale, vset, bf16)
        if not r:
            return
        r = {"step": step, **r}
        val_rows.append(r)
        append_csv_row(out / "val.csv", r)
        typer.echo(
            f"[val {step}] PSNR {r['psnr']:.2f} (baseline {r['baseline_psnr']:.2f}) "
            f"SSIM {r['ssim']:.3f} (baseline {r['baseline_ssim']:.3f})",
            err=True,
        )

    net.train()
    t0 = time.time()
    ac = dict(device_type="cpu", dtype=torch.bfloat16, enabled=bf16)
    with Progress(
        TextColumn(f"[bold]{model}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    ) as prog:
        task = prog.add_task("train", total=steps, completed=start, info="")
        for step in range(start, steps):
            # cosine decay to 10 % over the last half of the run
            frac = run_fraction(step, steps, time.time() - t0 + prior_s, max_minutes)
            if frac is None:
                typer.echo(f"time budget of {max_minutes} min reached at step {step}", err=True)
                steps_done = step
                break
            lr_now = half_cosine(lr, frac) * warmup_factor(step - start, warmup)
            set_lr((opt_g, opt_d), lr_now)
            terms: dict = {}
            if fam == "funie":
                x, y = (torch.from_numpy(a) for a in sampler.enhance_batch(batch, patch))
                use_adv = adv_weight > 0 and frac >= 0.3
                with torch.autocast(**ac):
                    fake = net(x)
                if use_adv:
                    with torch.autocast(**ac):
                        d_real = disc(y, x)
                        d_fake = disc(fake.detach(), x)
                    ld = L.lsgan_d(d_real.float(), d_fake.float())
                    opt_d.zero_grad(set_to_none=True)
                    ld.backward()
                    opt_d.step()
                    with torch.autocast(**ac):
                        d_g = disc(fake, x)
                    terms = L.funie_paired_g(fake.float(), y, d_g.float(), content, lambda_adv=adv_weight)
                    terms["d"] = ld.detach()
                else:
                    terms = L.funie_paired_g(fake.float(), y, None, content)
                loss = terms["total"]
            elif fam == "funie-up":
                x, y = (torch.from_numpy(a) for a in sampler.enhance_batch(batch, patch))
                y = y[torch.randperm(y.shape[0])]  # unpaired: shuffle the good-quality side
                with torch.autocast(**ac):
                    terms, fy, fx = L.funie_unpaired_losses(x, y, net, lambda_cyc=0.1, lambda_adv=adv_weight)
                with torch.autocast(**ac):
                    ld = L.lsgan_d(net.d_y(y).float(), net.d_y(fy.detach()).float()) + L.lsgan_d(
                        net.d_x(x).float(), net.d_x(fx.detach()).float()
                    )
                loss = terms["total"].float()
                opt_g.zero_grad(set_to_none=True)
                loss.backward()
                opt_g.step()
                opt_d.zero_grad(set_to_none=True)
                ld.backward()
                opt_d.step()
                terms["d"] = ld.detach()
                loss = None
            elif fam == "sesr":
                xb, lrt, hrt, m, has = (torch.from_numpy(a) for a in sampler.sesr_batch(batch, patch, sp.scale))
                with torch.autocast(**ac):
                    o = net(xb)
                terms = L.deep_sesr_loss(o, lrt, hrt, m, has, content)
                loss = terms["total"]
            else:
                lrb, hrb = (torch.from_numpy(a) for a in sampler.sr_batch(batch, patch, sp.scale))
                with torch.autocast(**ac):
                    pred = net(lrb)
                cw = content_weight if content_weight >= 0 else (0.1 if sp.gan else 0.0)
                terms = L.srdrm_loss(pred.float(), hrb, content if cw > 0 else None, cw)
                if disc is not None and frac >= 0.3:
                    import torch.nn.functional as F

                    with torch.autocast(**ac):
                        dr, df = disc(hrb).float(), disc(pred.detach()).float()
                    ld = 0.5 * (
                        F.binary_cross_entropy_with_logits(dr, torch.ones_like(dr))
                        + F.binary_cross_entropy_with_logits(df, torch.zeros_like(df))
                    )
                    opt_d.zero_grad(set_to_none=True)
                    ld.backward()
                    opt_d.step()
                    with torch.autocast(**ac):
                        dg = disc(pred).float()
                    adv = F.binary_cross_entropy_with_logits(dg, torch.ones_like(dg))
                    terms["total"] = terms["total"] + adv_weight * adv
                    terms["adv"], terms["d"] = adv.detach(), ld.detach()
                loss = terms["total"]
            if loss is not None:
                if not torch.isfinite(loss):
                    raise RuntimeError(f"non-finite loss at step {step}: {terms}")
                opt_g.zero_grad(set_to_none=True)
                loss.backward()
                opt_g.step()
            if ema_net is not None:
                ema_update(ema_net, net, ema)
            row = {
                "step": step + 1,
                "time_s": round(time.time() - t0, 2),
                "lr": lr_now,
                **{k: round(float(v.detach() if hasattr(v, "detach") else v), 6) for k, v in terms.items()},
            }
            if log_w is None:
                extra = set(row) | {"adv", "d"}  # the adversarial terms start later in the run
                keys = [
                    "step",
                    "time_s",
                    "lr",
                    "total",
                    *sorted(k for k in extra if k not in ("step", "time_s", "lr", "total")),
                ]
                log_w = csv.DictWriter(log_f, fieldnames=keys, extrasaction="ignore", restval="")
                if log_f.tell() == 0:
                    log_w.writeheader()
            log_w.writerow(row)
            prog.update(task, advance=1, info=f"loss {row['total']:.4f}")
            done = step + 1
            if done % 25 == 0:
                log_f.flush()
            if done % ckpt_every == 0 or done == steps:
                save_ckpt(done)
                _plots(out)
            if val_every and (done % val_every == 0 or done == steps):
                val(done)
        else:
            steps_done = steps
    log_f.close()
    if steps_done != steps:
        save_ckpt(steps_done)
        val(steps_done)
    cfg["steps_done"] = steps_done
    cfg["train_seconds_total"] = round(time.time() - t0 + prior_s, 1)
    final = {"model": (ema_net or net).state_dict(), "config": cfg, "step": steps_done}
    if ema_net is not None:
        final["model_raw"] = net.state_dict()  # the last iterate; "model" is the moving average
    torch.save(final, out / "final.pt")
    _plots(out)
    summary = {
        "config": cfg,
        "steps": steps_done,
        "train_seconds_this_session": round(time.time() - t0, 1),
        "val": val_rows[-1] if val_rows else None,
    }
    (out / "log.json").write_text(json.dumps(summary, indent=2, default=str))
    typer.echo(json.dumps(summary, default=str))


def _plots(out: Path) -> None:
    from .plot import line_plot

    try:
        with open(out / "log.csv") as f:
            rows = list(csv.DictReader(f))
        if rows:
            keys = [k for k in rows[0] if k not in ("step", "time_s", "lr") and rows[0][k] != ""]
            series = {
                k: ([float(r["step"]) for r in rows if r.get(k)], [float(r[k]) for r in rows if r.get(k)])
                for k in keys[:6]
            }
            line_plot(out / "loss.png", series, title="training loss terms (smoothed)", log_y=True, smooth=25)
        if (out / "val.csv").exists():
            with open(out / "val.csv") as f:
                v = list(csv.DictReader(f))
            if v:
                st = [float(r["step"]) for r in v]
                line_plot(
                    out / "val.png",
                    {
                        "PSNR": (st, [float(r["psnr"]) for r in v]),
                        "baseline PSNR": (st, [float(r["baseline_psnr"]) for r in v]),
                    },
                    title="real-dev validation PSNR (dB)",
                )
    except (OSError, ValueError, KeyError):
        pass


def main() -> None:  # python -m training.cli MODEL ...
    typer.run(train)


if __name__ == "__main__":
    main()
