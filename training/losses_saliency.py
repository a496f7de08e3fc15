"""SVAM-Net objectives (Islam 2021, Ch. 7 "Learning Objectives and Training"; architectures.md §6.4).

* L_BCE (Eq. svam_net_eq_bce) on a sigmoid *logit* (numerically stable form);
* L_WCE: logit-space weighted cross-entropy, positive weight 1.12 (the authors' code [K]);
* L_BLE (Eqs. svam_net_eq_lap1/ble): WCE between the edge maps ΔŶ = |tanh(K_Laplace ∗ Ŷ)| and
  ΔY = |tanh(K_Laplace ∗ Y)|, K_Laplace = [−1 −1 −1; −1 8 −1; −1 −1 −1] with zero "same" padding;
  ΔŶ is clipped to [1e−7, 1−1e−7] and turned back into a logit (as [K] does). The dissertation
  writes |·|, the code ReLU(·): `edge="abs"` (default, the text) or `"relu"` (the code).
* L_E2E = λ_aux·BCE(Y_aux) + λ_bu·[λ_w·WCE + λ_b·BLE](Y_bu) + λ_td·[λ_w·WCE + λ_b·BLE](Y_td)
  + λ_tdr·BCE(Y_tdr), with λ_w, λ_b, λ_aux, λ_bu, λ_td, λ_tdr = 0.7, 0.3, 0.5, 1, 2, 4.
* L_PT = BCE(Y_td) for the backbone pre-training step.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

LAMBDA_W, LAMBDA_B = 0.7, 0.3
LAMBDA_AUX, LAMBDA_BU, LAMBDA_TD, LAMBDA_TDR = 0.5, 1.0, 2.0, 4.0
POS_WEIGHT = 1.12
CLIP = 1e-7


def bce(logit: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """E[−y log σ(s) − (1−y) log(1−σ(s))] over all pixels."""
    return F.binary_cross_entropy_with_logits(logit, y)


def wce(logit: torch.Tensor, y: torch.Tensor, pos_weight: float = POS_WEIGHT) -> torch.Tensor:
    """E[−w·y log σ(s) − (1−y) log(1−σ(s))], w = `pos_weight` (tf weighted_cross_entropy_with_logits)."""
    w = torch.tensor(pos_weight, dtype=logit.dtype, device=logit.device)
    return F.binary_cross_entropy_with_logits(logit, y, pos_weight=w)


def laplace_kernel(dtype=torch.float32) -> torch.Tensor:
    k = -torch.ones(3, 3, dtype=dtype)
    k[1, 1] = 8.0
    return k.view(1, 1, 3, 3)


def edge_map(p: torch.Tensor, edge: str = "abs") -> torch.Tensor:
    """Δp = |tanh(K_Laplace ∗ p)| (or ReLU(tanh(·)) with edge="relu"); p (N,1,H,W) in [0, 1]."""
    t = torch.tanh(F.conv2d(p, laplace_kernel(p.dtype).to(p.device), padding=1))
    if edge == "abs":
        return t.abs()
    if edge == "relu":
        return F.relu(t)
    raise ValueError(f"edge must be 'abs' or 'relu', got {edge!r}")


def ble(logit: torch.Tensor, y: torch.Tensor, edge: str = "abs") -> torch.Tensor:
    """Boundary localisation error L_WCE(ΔŶ, ΔY) with Ŷ = σ(logit)."""
    e_pred = edge_map(torch.sigmoid(logit), edge).clamp(CLIP, 1.0 - CLIP)
    return wce(torch.log(e_pred / (1.0 - e_pred)), edge_map(y, edge))


def wce_ble(logit: torch.Tensor, y: torch.Tensor, edge: str = "abs") -> dict[str, torch.Tensor]:
    w, b = wce(logit, y), ble(logit, y, edge)
    return {"wce": w, "ble": b, "total": LAMBDA_W * w + LAMBDA_B * b}


def e2e_loss(logits: dict[str, torch.Tensor], y: torch.Tensor, edge: str = "abs") -> dict[str, torch.Tensor]:
    """L_E2E over the four heads (`logits` from `SvamNet.forward`); returns every term and "total"."""
    aux = bce(logits["aux"], y)
    bu = wce_ble(logits["bu"], y, edge)
    td = wce_ble(logits["td"], y, edge)
    tdr = bce(logits["tdr"], y)
    total = LAMBDA_AUX * aux + LAMBDA_BU * bu["total"] + LAMBDA_TD * td["total"] + LAMBDA_TDR * tdr
    return {
        "total": total,
        "aux_bce": aux,
        "bu_wce": bu["wce"],
        "bu_ble": bu["ble"],
        "td_wce": td["wce"],
        "td_ble": td["ble"],
        "tdr_bce": tdr,
    }


def pretrain_loss(td_logit: torch.Tensor, y: torch.Tensor) -> dict[str, torch.Tensor]:
    """L_PT = L_BCE(Y_td, Y)."""
    t = bce(td_logit, y)
    return {"total": t, "td_bce": t}
