"""`seascope train-elight`: train the E-Light quality critic (CPU, resumable, checkpoints under runs/).

Two objectives (``--objective``):

**rank** (default, issue #18): E-Light alone learns to *rank real frames*: RankNet (Burges et al.
2005) ``softplus(z_worse − z_better)`` on the logit of the served score (mean patch sigmoid) over
every RUIE pair of different visibility grade in a batch (A > B > C > D > E) and every EUVP
``underwater_dark`` pair (reference > distorted, same crop), + ``anchor`` × BCE of the score (A and
reference → 1, E and distorted → 0) so the gate threshold stays on a usable scale. Held out, never
trained on: RUIE ``md5(stem) % 5 == 0`` (≈ 20 %), EUVP ``md5(stem) % 10 == 0`` (the lead's split).
Validation every ``--val-every`` steps: AUC of grade A over grade E (the acceptance metric), keeping
``best.pt``; ``final.pt`` = the best weights (step 0 = the starting weights counts, so a run only
ships an improvement). Starts from the shipped ``model.onnx`` (conv+BN folded by the export: read
back exactly, BN set to identity). Deviation from the dissertation: no entanglement with a GAN's
discriminator — the gate's question is "is this real frame good?", which the graded data answers
directly. ``python -m training.elight_train measure`` scores the held-out split and picks the
on-demand-enhance threshold there (Youden J, good = RUIE A+B + EUVP reference, bad = RUIE D+E +
EUVP distorted).

**entangled** — dissertation Ch. 8 'How to Enable On-demand Image Enhancement?': G (FUnIE-GAN generator) and its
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
import os
import time
from pathlib import Path
from typing import Optional

import typer

DEFAULT_INIT_G = Path("/tmp/runs/funie-gan/final.pt")
#: ../shared/data/train (beside the real-dev root, which SEASCOPE_REAL_DEV moves)
TRAIN_DATA = (
    Path(
        os.environ.get("SEASCOPE_REAL_DEV", Path(__file__).resolve().parents[2] / "shared" / "data" / "real-dev")
    ).parent
    / "train"
)
GRADES = "ABCDE"  #: RUIE UIQS visibility grades, best first


DEFAULT_INIT_E = Path(__file__).resolve().parents[1] / "app" / "models" / "e-light" / "model.onnx"


def train_elight(
    objective: str = typer.Option(
        "rank",
        help="rank: E-Light alone on RUIE grades + EUVP pairs (issue #18); "
        "entangled: the dissertation's BCE against FUnIE-GAN's D",
    ),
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
    max_minutes: float = typer.Option(30.0, help="wall-clock budget (0 = none)"),
    resume: bool = typer.Option(False),
    threads: int = typer.Option(1),
    ckpt_every: int = typer.Option(50),
    per_grade: int = typer.Option(6, help="rank: RUIE frames per grade per batch"),
    pairs: int = typer.Option(8, help="rank: EUVP (distorted, reference) pairs per batch"),
    anchor: float = typer.Option(0.1, help="rank: weight of the BCE anchor (A, reference → 1; E, distorted → 0)"),
    init_e: Optional[Path] = typer.Option(
        DEFAULT_INIT_E, help="rank: start from these E-Light weights (model.onnx / final.pt; missing = from scratch)"
    ),
    data_root: Path = typer.Option(TRAIN_DATA, help="rank: folder with ruie/uiqs/{A..E} and euvp_dark/"),
    val_every: int = typer.Option(100, help="rank: held-out validation every N steps (0 = only at the end)"),
) -> None:
    """Train E-Light: ranking on real graded frames (default) or entangled with FUnIE-GAN (G, D) by BCE."""
    if objective == "rank":
        res = train_rank(
            steps,
            per_grade,
            pairs,
            lr,
            e_width,
            anchor,
            init_e,
            out,
            data_root,
            seed,
            max_minutes,
            resume,
            threads,
            ckpt_every,
            val_every,
        )
        typer.echo(
            json.dumps(
                {
                    "config": res["config"],
                    "best_step": (res["best"] or {}).get("step"),
                    "val": (res["best"] or {}).get("metrics"),
                },
                default=str,
            )
        )
        return
    if objective != "entangled":
        raise typer.BadParameter(f"objective must be rank or entangled, not {objective!r}")
    import torch

    from . import losses as L
    from .data import Sampler, training_items
    from .models.common import count_params, init_normal
    from .models.discriminators import FunieDiscriminator
    from .models.e_light import ELight, entangled_bce
    from .models.funie_gan import FunieGenerator
    from .plot import line_plot
    from .runlog import budget_fraction, open_csv_log
    from .schedule import half_cosine, set_lr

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
    cfg = {
        "steps": steps,
        "batch": batch,
        "patch": patch,
        "lr": lr,
        "width": width,
        "d_width": d_width,
        "e_width": e_width,
        "adv_weight": adv_weight,
        "init_g": g_init,
        "seed": seed,
        "threads": threads,
        "max_minutes": max_minutes,
        "data_desc": desc,
        "e_parameters": count_params(E),
        "loss_e": "BCE(E patch logits, clip(D(img, x), 0, 1)) on [reference, G(x), x]",
        "torch": torch.__version__,
    }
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
        state.update(
            step=step,
            train_seconds=elapsed(),
            np_rng=sampler.rng.bit_generator.state,
            torch_rng=torch.get_rng_state(),
            config=cfg,
        )
        torch.save(state, tmp)
        tmp.replace(ckpt_path)

    fields = [
        "step",
        "time_s",
        "lr",
        "d",
        "g_total",
        "g_adv",
        "e_bce",
        "e_real",
        "e_fake",
        "e_input",
        "d_real",
        "d_fake",
        "d_input",
    ]
    log_f, log_w = open_csv_log(out / "log.csv", fields)
    for m in (G, D, E):
        m.train()
    step = start
    while step < steps:
        frac = budget_fraction(step, steps, elapsed(), max_minutes)
        if frac is None:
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
        row = {
            "step": step,
            "time_s": round(elapsed(), 1),
            "lr": f"{lr_now:.3g}",
            "d": round(float(ld.detach()), 5),
            "g_total": round(float(terms["total"].detach()), 5),
            "g_adv": round(float(terms["adv"]), 5),
            "e_bce": round(float(le.detach()), 5),
            **{
                f"e_{k}": round(float(es[i * n : (i + 1) * n].mean()), 4)
                for i, k in enumerate(("real", "fake", "input"))
            },
            **{
                f"d_{k}": round(float(dc[i * n : (i + 1) * n].mean()), 4)
                for i, k in enumerate(("real", "fake", "input"))
            },
        }
        log_w.writerow(row)
        if step % 10 == 0:
            log_f.flush()
            typer.echo(
                f"step {step} D {row['d']:.3f} E {row['e_bce']:.3f} E(real/fake/input) "
                f"{row['e_real']:.2f}/{row['e_fake']:.2f}/{row['e_input']:.2f} {elapsed():.0f}s",
                err=True,
            )
        if step % ckpt_every == 0:
            save(step)
    log_f.close()
    save(step)
    cfg.update(steps_done=step, train_seconds_total=round(elapsed(), 1))
    torch.save({"model": E.state_dict(), "config": cfg, "step": step}, out / "final.pt")
    torch.save(
        {"model": G.state_dict(), "config": {**cfg, "what": "generator trained alongside"}, "step": step},
        out / "generator.pt",
    )
    with open(out / "log.csv") as f:
        rows = list(csv.DictReader(f))
    if rows:
        st = [float(r["step"]) for r in rows]
        series = {k: (st, [float(r[k]) for r in rows]) for k in ("e_bce", "d", "e_real", "e_fake", "e_input")}
        line_plot(out / "loss.png", series, title="E-Light: entangled BCE, D loss, E scores (smoothed)", smooth=25)
    typer.echo(json.dumps(cfg, default=str))


# -- ranking objective: RUIE grades A > … > E and EUVP distorted < reference ----------------------------


def ruie_heldout(stem: str) -> bool:
    """RUIE hold-out rule: ``int(md5(stem), 16) % 5 == 0`` → held out (≈ 20 %, never trained on)."""
    from .suim_real import held_out

    return held_out(stem, 5)


def euvp_heldout(stem: str) -> bool:
    """The EUVP split of :mod:`training.euvp_real`: ``md5(stem) % 10 == 0`` → validation."""
    from .euvp_real import is_validation

    return is_validation(stem)


def rank_files(root: Path = TRAIN_DATA, heldout: bool = False) -> dict:
    """``{"ruie": {grade: [paths]}, "euvp": [(distorted, reference)]}`` of one split (train or held-out):
    RUIE ``ruie/uiqs/{A..E}`` by :func:`ruie_heldout`, EUVP ``euvp_dark/{distorted,reference}`` by
    :func:`euvp_heldout`. Missing folders give empty lists."""
    from .data import list_images

    root = Path(root)
    ruie = {
        g: [p for p in list_images(root / "ruie" / "uiqs" / g) if ruie_heldout(p.stem) == heldout]
        if (root / "ruie" / "uiqs" / g).is_dir()
        else []
        for g in GRADES
    }
    ed = root / "euvp_dark"
    euvp = [
        (p, ed / "reference" / p.name)
        for p in (list_images(ed / "distorted") if (ed / "distorted").is_dir() else [])
        if (ed / "reference" / p.name).exists() and euvp_heldout(p.stem) == heldout
    ]
    return {"ruie": ruie, "euvp": euvp}


def _to_tensor(img):
    import numpy as np
    import torch

    return torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1))).float().div_(127.5).sub_(1.0)


def net_input(img):
    """A frame (H, W, 3) uint8 → (1, 3, 128, 128) in [-1, 1], exactly as the exported graph sees it
    (:class:`training.models.e_light.ELightExport`: bilinear, align_corners=False, no antialias)."""
    import torch.nn.functional as F

    from .models.e_light import NET_SIZE

    return F.interpolate(_to_tensor(img)[None], size=(NET_SIZE, NET_SIZE), mode="bilinear", align_corners=False)


def score_logit(e_logits):
    """Logit of the image score (mean patch sigmoid, the exported `quality`): monotone in the score,
    so ranking on it ranks the served output."""
    import torch

    s = torch.sigmoid(e_logits).mean(dim=(1, 2, 3)).clamp(1e-6, 1 - 1e-6)
    return torch.log(s) - torch.log1p(-s)


def rank_loss(z, grade, pair_better=None, pair_worse=None):
    """RankNet (Burges et al. 2005) on score logits `z` (N,): mean ``softplus(-(z_i - z_j))`` over all
    pairs with ``grade_i < grade_j`` (A = 0 best; -1 = no grade), plus the explicit pairs
    ``(pair_better[k], pair_worse[k])`` (EUVP reference > its distorted counterpart)."""
    import torch
    import torch.nn.functional as F

    g = torch.as_tensor(grade)
    has = g >= 0
    terms = []
    if int(has.sum()) > 1:
        zi, gi = z[has], g[has]
        better = gi[:, None] < gi[None, :]
        if bool(better.any()):
            terms.append(F.softplus(-(zi[:, None] - zi[None, :]))[better])
    if pair_better is not None and len(pair_better):
        terms.append(F.softplus(-(z[pair_better] - z[pair_worse])))
    return torch.cat(terms).mean() if terms else z.sum() * 0.0


def elight_from_onnx(path: Path, width: float = 1.0):
    """ELight with the weights of a shipped ``model.onnx``: the export folds each conv + BN pair into
    one conv, so those convs get the folded weights and their BN is set to the identity (exact in
    eval mode; training restarts the BN statistics)."""
    import onnx
    import torch
    from onnx import numpy_helper

    from .models.e_light import ELight

    net = ELight(width)
    m = onnx.load(str(path))
    inits = {i.name: numpy_helper.to_array(i) for i in m.graph.initializer}
    convs = [n for n in m.graph.node if n.op_type == "Conv"]
    mods = list(net.model)
    tconvs = [i for i, mod in enumerate(mods) if isinstance(mod, torch.nn.Conv2d)]
    if len(convs) != len(tconvs):
        raise ValueError(f"{path}: {len(convs)} convs, E-Light(width={width}) has {len(tconvs)}")
    with torch.no_grad():
        for node, i in zip(convs, tconvs):
            w, b = inits[node.input[1]], inits[node.input[2]]
            if tuple(mods[i].weight.shape) != w.shape:
                raise ValueError(
                    f"{path}: conv {i} is {w.shape}, E-Light(width={width}) has {tuple(mods[i].weight.shape)}"
                )
            mods[i].weight.copy_(torch.from_numpy(w.copy()))
            mods[i].bias.copy_(torch.from_numpy(b.copy()))
            bn = mods[i + 1] if i + 1 < len(mods) and isinstance(mods[i + 1], torch.nn.BatchNorm2d) else None
            if bn is not None:
                bn.weight.fill_(1.0)
                bn.bias.zero_()
                bn.running_mean.zero_()
                bn.running_var.fill_(1.0 - bn.eps)
    return net


def load_elight(path: Path, width: float = 1.0):
    """ELight from a training file (``final.pt`` / ``best.pt``: "model"; ``ckpt.pt``: "e") or an ONNX export."""
    import torch

    from .models.e_light import ELight

    path = Path(path)
    if path.suffix == ".onnx":
        return elight_from_onnx(path, width)
    ck = torch.load(path, map_location="cpu", weights_only=False)
    cfg = ck.get("config", {}) if isinstance(ck, dict) else {}
    net = ELight(float(cfg.get("e_width", width)))
    net.load_state_dict(ck["model"] if "model" in ck else ck["e"])
    return net


def rank_metrics(scores: dict) -> dict:
    """Held-out metrics from ``{"A".."E": [scores], "euvp_distorted": [...], "euvp_reference": [...]}``:
    AUC of A over E (issue #18's acceptance), AUC of each adjacent grade pair and of {A, B} over {D, E},
    EUVP pair accuracy (reference > its distorted counterpart) and AUC, and the gate threshold (Youden J,
    "good" if score ≥ t) of good = {A, B, EUVP reference} vs bad = {D, E, EUVP distorted}."""
    import numpy as np

    from app.metrics.quality_eval import auc, youden_threshold

    def _auc(good, bad):
        return float(auc(list(good) + list(bad), [1] * len(good) + [0] * len(bad))) if len(good) and len(bad) else None

    out: dict = {"n": {k: len(v) for k, v in scores.items()}}
    out["auc_a_over_e"] = _auc(scores.get("A", []), scores.get("E", []))
    out["auc_adjacent"] = {f"{a}>{b}": _auc(scores.get(a, []), scores.get(b, [])) for a, b in zip(GRADES, GRADES[1:])}
    out["auc_ab_over_de"] = _auc(scores.get("A", []) + scores.get("B", []), scores.get("D", []) + scores.get("E", []))
    out["mean_by_grade"] = {g: float(np.mean(scores[g])) for g in GRADES if scores.get(g)}
    d, r = scores.get("euvp_distorted", []), scores.get("euvp_reference", [])
    if d and r:
        out["euvp_pair_accuracy"] = float(np.mean(np.asarray(r) > np.asarray(d)))
        out["euvp_auc"] = _auc(r, d)
    good = scores.get("A", []) + scores.get("B", []) + r
    bad = scores.get("D", []) + scores.get("E", []) + d
    if good and bad:
        t = youden_threshold(good + bad, [1] * len(good) + [0] * len(bad))
        out["gate"] = {
            "threshold": t["threshold"],
            "youden_j": t["j"],
            "tpr": t["tpr"],
            "fpr": t["fpr"],
            "auc": _auc(good, bad),
            "good": "RUIE A+B and EUVP reference (held-out)",
            "bad": "RUIE D+E and EUVP distorted (held-out)",
        }
    return out


def load_heldout(root: Path = TRAIN_DATA, limit: int = 0) -> dict:
    """The held-out frames in memory: ``{"A".."E", "euvp_distorted", "euvp_reference": [images]}``."""
    from .data import read_rgb

    f = rank_files(root, heldout=True)
    out = {g: [read_rgb(p) for p in (f["ruie"][g][:limit] if limit else f["ruie"][g])] for g in GRADES}
    pairs = f["euvp"][:limit] if limit else f["euvp"]
    out["euvp_distorted"] = [read_rgb(d) for d, _ in pairs]
    out["euvp_reference"] = [read_rgb(r) for _, r in pairs]
    return out


def score_heldout(scorer, root: Path = TRAIN_DATA, limit: int = 0, frames: dict | None = None) -> dict:
    """`scorer(img) → float` on every held-out image (`frames` from :func:`load_heldout`, else read
    from `root`) → the input of :func:`rank_metrics`."""
    frames = frames if frames is not None else load_heldout(root, limit)
    return {k: [float(scorer(img)) for img in v] for k, v in frames.items()}


def torch_scorer(net):
    """`img → quality` of an ELight in eval mode, on the same input as the ONNX export."""
    import torch

    net.eval()

    def fn(img):
        with torch.no_grad():
            return float(net.score(net_input(img))[0])

    return fn


class RankData:
    """The train split in memory (uint8 frames) and batches for the ranking objective: `per_grade`
    RUIE frames of each grade and `pairs` EUVP (distorted, reference) pairs. Augmentation: random
    crop of 70-100 % of each side + horizontal flip, then the exported graph's resize to 128²."""

    def __init__(self, root: Path = TRAIN_DATA, seed: int = 0, limit: int = 0) -> None:
        import numpy as np

        from .data import read_rgb

        f = rank_files(root, heldout=False)
        self.ruie = {g: [read_rgb(p) for p in (f["ruie"][g][:limit] if limit else f["ruie"][g])] for g in GRADES}
        pairs = f["euvp"][:limit] if limit else f["euvp"]
        self.euvp = [(read_rgb(d), read_rgb(r)) for d, r in pairs]
        self.rng = np.random.default_rng(seed)
        if not any(self.ruie.values()) and not self.euvp:
            raise ValueError(f"no RUIE / EUVP training images under {root}")

    def describe(self) -> dict:
        return {"ruie_train": {g: len(v) for g, v in self.ruie.items()}, "euvp_train_pairs": len(self.euvp)}

    def _crop(self, img, box):
        h, w = img.shape[:2]
        y, x, ch, cw, flip = box
        c = img[int(y * h) : int(y * h) + max(8, int(ch * h)), int(x * w) : int(x * w) + max(8, int(cw * w))]
        return c[:, ::-1] if flip else c

    def _box(self):
        ch, cw = self.rng.uniform(0.7, 1.0, 2)
        return self.rng.uniform(0, 1 - ch), self.rng.uniform(0, 1 - cw), ch, cw, bool(self.rng.random() < 0.5)

    def batch(self, per_grade: int, pairs: int):
        """(x (N, 3, 128, 128), grade (N,) with -1 for EUVP frames, better idx, worse idx)."""
        import numpy as np
        import torch

        imgs, grade = [], []
        for gi, g in enumerate(GRADES):
            for k in self.rng.integers(0, len(self.ruie[g]), per_grade) if self.ruie[g] else []:
                imgs.append(self._crop(self.ruie[g][k], self._box()))
                grade.append(gi)
        better, worse = [], []
        for k in self.rng.integers(0, len(self.euvp), pairs) if self.euvp else []:
            box = self._box()  # the same crop on both images of a pair
            d, r = self.euvp[k]
            worse.append(len(imgs))
            imgs.append(self._crop(d, box))
            better.append(len(imgs))
            imgs.append(self._crop(r, box))
            grade += [-1, -1]
        x = torch.cat([net_input(np.ascontiguousarray(i)) for i in imgs]) if imgs else None
        return x, torch.tensor(grade), torch.tensor(better, dtype=torch.long), torch.tensor(worse, dtype=torch.long)


def train_rank(
    steps: int,
    per_grade: int,
    pairs: int,
    lr: float,
    e_width: float,
    anchor: float,
    init_e: Optional[Path],
    out: Path,
    data_root: Path,
    seed: int,
    max_minutes: float,
    resume: bool,
    threads: int,
    ckpt_every: int,
    val_every: int,
    val_limit: int = 0,
) -> dict:
    """Train E-Light alone on the ranking objective (module docstring, "ranking objective"); keeps
    ``best.pt`` (highest held-out AUC A>E, ties → gate AUC), writes ``final.pt`` = best weights in the
    format :func:`ship` reads, and ``val.json`` with the held-out metrics and the gate threshold."""
    import torch
    import torch.nn.functional as F

    from .models.common import count_params, init_normal
    from .models.e_light import ELight
    from .plot import line_plot
    from .runlog import budget_fraction, open_csv_log
    from .schedule import half_cosine, set_lr

    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    out.mkdir(parents=True, exist_ok=True)
    e_init = None
    if init_e is not None and Path(init_e).is_file():
        E = load_elight(init_e, e_width)
        e_init = str(init_e)
    else:
        E = ELight(e_width)
        init_normal(E)
    opt = torch.optim.Adam(E.parameters(), lr=lr, betas=(0.9, 0.99))
    data = RankData(data_root, seed)
    cfg = {
        "objective": "rank",
        "steps": steps,
        "per_grade": per_grade,
        "pairs": pairs,
        "lr": lr,
        "e_width": e_width,
        "anchor": anchor,
        "init_e": e_init,
        "seed": seed,
        "threads": threads,
        "max_minutes": max_minutes,
        "data_desc": {
            "data": "real",
            **data.describe(),
            "split": "RUIE md5(stem) % 5 == 0 and EUVP md5(stem) % 10 == 0 held out (never trained on)",
        },
        "e_parameters": count_params(E),
        "loss_e": "RankNet softplus(z_worse - z_better) on score logits over RUIE grade pairs (A>...>E) and "
        f"EUVP reference > distorted, + {anchor} x BCE(score; A, reference -> 1; E, distorted -> 0)",
        "torch": torch.__version__,
    }
    ckpt_path, start, prior, best = out / "ckpt.pt", 0, 0.0, None
    if resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, map_location="cpu", weights_only=False)
        E.load_state_dict(ck["e"])
        opt.load_state_dict(ck["opt_e"])
        start, prior, best = int(ck["step"]), float(ck["train_seconds"]), ck.get("best")
        data.rng.bit_generator.state = ck["np_rng"]
        torch.set_rng_state(ck["torch_rng"])
        typer.echo(f"resumed at step {start}", err=True)
    else:
        for f in ("log.csv", "val.csv"):
            (out / f).unlink(missing_ok=True)
    (out / "config.json").write_text(json.dumps(cfg, indent=2, default=str))
    val_scores, val_frames = None, load_heldout(data_root, val_limit)
    t0 = time.time()

    def elapsed() -> float:
        return time.time() - t0 + prior

    def save(step: int) -> None:
        tmp = ckpt_path.with_suffix(".tmp")
        torch.save(
            {
                "e": E.state_dict(),
                "opt_e": opt.state_dict(),
                "step": step,
                "train_seconds": elapsed(),
                "np_rng": data.rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(),
                "best": best,
                "config": cfg,
            },
            tmp,
        )
        tmp.replace(ckpt_path)

    def validate(step: int) -> dict:
        nonlocal best, val_scores
        val_scores = score_heldout(torch_scorer(E), frames=val_frames)
        m = rank_metrics(val_scores)
        E.train()
        key = (m["auc_a_over_e"] or 0.0, (m.get("gate") or {}).get("auc") or 0.0)
        row = {
            "step": step,
            "time_s": round(elapsed(), 1),
            "auc_a_over_e": m["auc_a_over_e"],
            "auc_ab_over_de": m["auc_ab_over_de"],
            "gate_auc": (m.get("gate") or {}).get("auc"),
            "euvp_pair_accuracy": m.get("euvp_pair_accuracy"),
            "threshold": (m.get("gate") or {}).get("threshold"),
        }
        new = not (out / "val.csv").exists()
        with open(out / "val.csv", "a", newline="") as vf:
            w = csv.DictWriter(vf, fieldnames=list(row))
            if new:
                w.writeheader()
            w.writerow(row)
        if best is None or tuple(key) > tuple(best["key"]):
            best = {"key": list(key), "step": step, "metrics": m}
            torch.save({"model": E.state_dict(), "config": cfg, "step": step, "val": m}, out / "best.pt")

        def f3(v):
            return "n/a" if v is None else f"{v:.3f}"

        typer.echo(
            f"[val {step}] AUC A>E {f3(m['auc_a_over_e'])} AB>DE {f3(m['auc_ab_over_de'])} "
            f"EUVP pairs {f3(m.get('euvp_pair_accuracy'))} gate t={f3(row['threshold'])} "
            f"(best step {best['step']})",
            err=True,
        )
        return m

    fields = ["step", "time_s", "lr", "loss", "rank", "anchor"]
    log_f, log_w = open_csv_log(out / "log.csv", fields)
    if start == 0 and val_every > 0:
        validate(0)  # the starting point is a candidate too: training only ships an improvement
    E.train()
    step = start
    while step < steps:
        frac = budget_fraction(step, steps, elapsed(), max_minutes)
        if frac is None:
            break
        lr_now = half_cosine(lr, frac)
        set_lr([opt], lr_now)
        x, grade, better, worse = data.batch(per_grade, pairs)
        logits = E(x)
        z = score_logit(logits)
        lr_term = rank_loss(z, grade, better, worse)
        tgt = torch.full_like(z, -1.0)
        tgt[grade == 0], tgt[grade == len(GRADES) - 1] = 1.0, 0.0
        tgt[better], tgt[worse] = 1.0, 0.0
        s = torch.sigmoid(logits).mean(dim=(1, 2, 3)).clamp(1e-6, 1 - 1e-6)
        keep = tgt >= 0
        an = F.binary_cross_entropy(s[keep], tgt[keep]) if bool(keep.any()) else z.sum() * 0.0
        loss = lr_term + anchor * an
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        log_w.writerow(
            {
                "step": step,
                "time_s": round(elapsed(), 1),
                "lr": f"{lr_now:.3g}",
                "loss": round(float(loss.detach()), 5),
                "rank": round(float(lr_term.detach()), 5),
                "anchor": round(float(an.detach()), 5),
            }
        )
        if step % 10 == 0:
            log_f.flush()
            typer.echo(
                f"step {step} loss {float(loss.detach()):.4f} rank {float(lr_term.detach()):.4f} {elapsed():.0f}s",
                err=True,
            )
        if val_every > 0 and step % val_every == 0:
            validate(step)
        if step % ckpt_every == 0:
            save(step)
    log_f.close()
    if (val_every <= 0 or step % val_every != 0) and (best is None or best["step"] != step):
        validate(step)  # the last steps since the previous validation
    save(step)
    cfg.update(steps_done=step, train_seconds_total=round(elapsed(), 1))
    if (out / "best.pt").exists():
        ck = torch.load(out / "best.pt", map_location="cpu", weights_only=False)
        torch.save(
            {"model": ck["model"], "config": {**cfg, "best_step": ck["step"]}, "step": ck["step"]}, out / "final.pt"
        )
    else:
        torch.save({"model": E.state_dict(), "config": cfg, "step": step}, out / "final.pt")
    res = {"config": cfg, "best": best}
    (out / "val.json").write_text(json.dumps(res, indent=2, default=str))
    with open(out / "log.csv") as f:
        rows = list(csv.DictReader(f))
    if rows:
        st = [float(r["step"]) for r in rows]
        line_plot(
            out / "loss.png",
            {k: (st, [float(r[k]) for r in rows]) for k in ("loss", "rank", "anchor")},
            title="E-Light ranking: RankNet + anchor BCE (smoothed)",
            smooth=25,
        )
    return res


def measure_elight(
    weights: Path = typer.Argument(
        DEFAULT_INIT_E, help="model.onnx (served through onnxruntime) or a training file (final.pt / best.pt)"
    ),
    data_root: Path = typer.Option(TRAIN_DATA, help="folder with ruie/uiqs/{A..E} and euvp_dark/"),
    json_path: Optional[Path] = typer.Option(None, "--json", help="write the metrics (+ per-image scores) here"),
    write_card: bool = typer.Option(
        False, help="store the metrics in app/models/e-light/card.json (metrics.ruie_heldout)"
    ),
    set_threshold: bool = typer.Option(
        False,
        help="also make the held-out gate threshold the card's operating "
        "threshold (what on-demand-enhance reads; use with the shipped model)",
    ),
    limit: int = typer.Option(0, help="at most this many held-out images per grade (0 = all)"),
) -> None:
    """Held-out ranking metrics of E-Light (AUC A>E, …) and the on-demand-enhance threshold picked
    on the held-out split (Youden J of RUIE A+B / EUVP reference vs RUIE D+E / EUVP distorted)."""
    if weights.suffix == ".onnx":
        import numpy as np
        import onnxruntime as ort

        so = ort.SessionOptions()
        so.intra_op_num_threads = 1
        sess = ort.InferenceSession(str(weights), so, providers=["CPUExecutionProvider"])
        name = sess.get_inputs()[0].name

        def scorer(img):  # the card's contract: RGB in [-1, 1], any size (resized inside the graph)
            x = (img.astype(np.float32) / 127.5 - 1.0).transpose(2, 0, 1)[None]
            return float(sess.run(None, {name: x})[0].ravel()[0])
    else:
        scorer = torch_scorer(load_elight(weights))
    scores = score_heldout(scorer, data_root, limit)
    m = rank_metrics(scores)
    if json_path:
        json_path.write_text(json.dumps({"weights": str(weights), **m, "scores": scores}, indent=2))
    if write_card or set_threshold:
        record_heldout(m, str(weights), threshold=set_threshold)
    typer.echo(json.dumps(m, indent=2))


def record_heldout(m: dict, weights: str, models_dir: Path | None = None, threshold: bool = True) -> None:
    """Store held-out ranking metrics under ``metrics.ruie_heldout`` of the E-Light card and (when
    `threshold`) the gate threshold as its ``operating_threshold`` (the key on-demand-enhance reads)."""
    p = (models_dir or Path(__file__).resolve().parents[1] / "app" / "models") / "e-light" / "card.json"
    card = json.loads(p.read_text())
    repo = Path(__file__).resolve().parents[1]
    w = Path(weights).resolve()
    weights = str(w.relative_to(repo)) if w.is_relative_to(repo) else str(weights)

    def rnd(v):
        return round(v, 4) if isinstance(v, float) else {k: rnd(x) for k, x in v.items()} if isinstance(v, dict) else v

    card.setdefault("metrics", {})["ruie_heldout"] = {
        "weights": weights,
        "protocol": "held-out RUIE uiqs (md5(stem) % 5 == 0, ~40 per grade) and EUVP underwater_dark "
        "pairs (md5(stem) % 10 == 0); AUC = P(score(better) > score(worse)); `python -m training.elight_train measure`",
        **rnd(m),
    }
    if threshold and m.get("gate"):
        card["operating_threshold"] = {
            "youden_j": round(float(m["gate"]["threshold"]), 4),
            "dissertation_range": [0.4, 0.55],
            "note": (
                "Youden-J threshold picked on the held-out validation split (RUIE A+B and EUVP reference = good, "
                "RUIE D+E and EUVP distorted = bad; RUIE md5 % 5 == 0, EUVP md5 % 10 == 0), not on real-dev "
                "EUVP; the key keeps the name the on-demand-enhance gate reads"
            ),
        }
    p.write_text(json.dumps(card, indent=2, default=str))


# -- export ----------------------------------------------------------------------------------------

DEVIATIONS = [
    "layers are ours (the dissertation publishes none): 4 stride-2 4x4 convs (16-32-64-128) + 4x4 logit conv, "
    "patch output averaged; {params} parameters ({kb} kB fp32) vs the published 2.1 MB module",
    "primary D also learns the un-enhanced input (x | x) as fake, so E-Light's soft labels cover distorted frames",
    "generator FUnIE-GAN width x{width} started from the project's FUnIE-GAN training weights ({init}); "
    "{steps} steps of batch {batch} on 128x128 patches within a {minutes}-minute CPU budget",
    "scores frames resized to 128x128 (the training patch size), not 256x256",
]

#: deviations of the ranking objective (`--objective rank`, issue #18)
RANK_DEVIATIONS = [
    "layers are ours (the dissertation publishes none): 4 stride-2 4x4 convs (16-32-64-128) + 4x4 logit conv, "
    "patch output averaged; {params} parameters ({kb} kB fp32) vs the published 2.1 MB module",
    "trained alone by pairwise ranking (RankNet on the score logit) on real graded frames, not entangled with "
    "FUnIE-GAN's discriminator by BCE: RUIE visibility grades A > B > C > D > E and EUVP reference > distorted, "
    "+ {anchor} x BCE anchor (A / reference -> 1, E / distorted -> 0); the entangled D's judgement of G's "
    "outputs is not what the on-demand gate needs (is this real frame good?), the grades are",
    "started from {init}; best of {steps} steps (held-out AUC A>E) within a {minutes}-minute CPU budget",
    "scores frames resized to 128x128 inside the graph, not 256x256",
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
        torch.onnx.export(
            wrapper,
            (torch.zeros(1, 3, 240, 320),),
            str(path),
            input_names=["input"],
            output_names=["quality"],
            opset_version=17,
            dynamo=False,
            do_constant_folding=True,
            dynamic_axes={"input": {2: "height", 3: "width"}},
        )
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
    rank = cfg.get("objective") == "rank"
    arch = (
        "pairwise-ranking quality critic (Ch. 8 E-Light geometry) trained on RUIE grades and EUVP pairs"
        if rank
        else "E-Light (Ch. 8): shallow unconditional PatchGAN-style critic entangled with FUnIE-GAN's "
        "discriminator through BCE"
    )
    card = {
        "id": "e-light",
        "name": "E-Light quality discriminator",
        "task": "quality",
        "kind": "onnx",
        "version": "0.2.0" if rank else "0.1.0",
        "architecture": f"{arch}; 4 stride-2 4x4 conv + LeakyReLU(0.2) (+BN) + 4x4 logit conv; "
        f"score = mean patch sigmoid on the frame resized to {NET_SIZE}x{NET_SIZE} inside the graph",
        "parameters": params,
        "inputs": [{"name": "image", "value_range": [-1, 1], "resize": "none"}],
        "outputs": [
            {
                "name": "quality",
                "kind": "scalar",
                "dtype": "float",
                "value_range": [0, 1],
                "onnx_output": 0,
                "description": "image-quality score in [0, 1] (1 = good); the dissertation gates enhancement "
                "at 0.40-0.55",
            }
        ],
        "selection_size": [320, 240],
        "weights": {
            "file": "model.onnx",
            "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "bytes": path.stat().st_size,
            "precision": "fp32",
        },
        "training": {**{k: v for k, v in cfg.items()}, "weights": str(weights)},
        "metrics": {},
        "onnx": {
            "opset": 17,
            "input": "input (1, 3, H, W) float32 RGB in [-1, 1], any size",
            "max_abs_diff_vs_torch": float(np.abs(o - r).max()),
            "ms_per_frame_cpu_1_thread": round(ms, 2),
        },
        "deviations": [
            d.format(
                params=params,
                kb=round(params * 4 / 1024),
                width=cfg.get("width"),
                init=cfg.get("init_g") if not rank else (cfg.get("init_e") or "scratch"),
                steps=cfg.get("steps_done"),
                batch=cfg.get("batch"),
                anchor=cfg.get("anchor"),
                minutes=cfg.get("max_minutes"),
            )
            for d in (RANK_DEVIATIONS if rank else DEVIATIONS)
        ],
        "license": "MIT",
        "references": [
            "Islam 2021 dissertation, Ch. 8 'How to Enable On-demand Image Enhancement?'",
            "Islam, Xia, Sattar: Fast underwater image enhancement for improved visual perception, "
            "RA-L 2020 (FUnIE-GAN)",
        ],
        "dissertation": "Chapter 8, 'How to Enable On-demand Image Enhancement?' (E-Light)",
        "notes": "Metrics: `seascope eval quality` (real-dev EUVP distorted vs reference); held-out RUIE/EUVP "
        "ranking and the gate threshold: `python -m training.elight_train measure --write-card`.",
    }
    old = folder / "card.json"
    if old.exists():
        prev = json.loads(old.read_text())
        card["metrics"] = prev.get("metrics", {})
        if prev.get("operating_threshold"):
            card["operating_threshold"] = prev["operating_threshold"]  # re-measure with `measure --write-card`
    old.write_text(json.dumps(card, indent=2, default=str))
    return folder


def record_metrics(result: dict, models_dir: Path | None = None) -> None:
    """Store the `eval quality` summary under ``metrics`` of the E-Light card."""
    p = (models_dir or Path(__file__).resolve().parents[1] / "app" / "models") / "e-light" / "card.json"
    card = json.loads(p.read_text())
    card["metrics"] = result
    p.write_text(json.dumps(card, indent=2, default=str))


def _main() -> None:
    app = typer.Typer(add_completion=False, no_args_is_help=True)
    app.command("train")(train_elight)
    app.command("measure")(measure_elight)

    @app.command("ship")
    def _ship(weights: Path = typer.Argument(..., help="final.pt of a run")) -> None:
        """Export final.pt to app/models/e-light (model.onnx + card.json; metrics and threshold kept)."""
        typer.echo(str(ship(weights)))

    app()


if __name__ == "__main__":
    _main()
