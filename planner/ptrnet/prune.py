"""Structured pruning of LSTM input and output gates, and L1 pruning of dense layers (section 2.2).

PyTorch orders an LSTM's gate rows as input, forget, cell, output, so the
input gate is rows ``[0, h)`` and the output gate rows ``[3h, 4h)``, as in the
paper's ``g_in = {1..h}``, ``g_out = {3h+1..4h}``. For each of ``W_ih`` and
``W_hh`` and each of those two gates: ``k = ceil(alpha |W_g|)`` (Eq. 22),
``tau`` = the k-th smallest magnitude (Eq. 23), mask ``|w| > tau`` (Eq. 24),
everything outside the gate untouched (Eq. 25). The forget and cell gates are
never pruned (the paper's reason: the forget gate is fragile).

Dense layers of the actor (the attention projections and DEMA's output MLP)
get magnitude (L1) pruning at ``dense_ratio``, 10% by default: the paper gives
no ratio for them, and 10% keeps their share of the sparsity below the gates'.

When: the masks are computed once, when the model is built, and applied
again after every optimiser step (:meth:`Pruner.apply`), so pruned weights stay
exactly zero through the whole training. The paper does not say when it
prunes; it reports pruning as a saving of *training* time (Table 6: about 15%
for Group C) and Group A as converging early in training, which fits masks in
place from the start, not pruning after training. Magnitudes at
initialisation are uniform draws, so this choice amounts to a random
structured sparsity inside the chosen gates, fixed for the run: the network
learns around it.

Group A/B/C are the paper's Table 6 ratios; C (encoder 35%, decoder 25%) is
the default. :func:`parameter_report` counts the actor's and the critic's
parameters together (the paper does not say which it counts); only the
actor is pruned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

GROUPS = {"A": (0.35, 0.35), "B": (0.25, 0.25), "C": (0.35, 0.25)}


@dataclass(frozen=True)
class PruneConfig:
    encoder_ratio: float = 0.35
    decoder_ratio: float = 0.25
    dense_ratio: float = 0.10

    @classmethod
    def group(cls, name: str) -> PruneConfig:
        if name not in GROUPS:
            raise ValueError(f"pruning group must be one of {sorted(GROUPS)}, got {name!r}")
        enc, dec = GROUPS[name]
        return cls(enc, dec)


def _gate_mask(weight: torch.Tensor, rows: slice, ratio: float) -> torch.Tensor:
    mask = torch.ones_like(weight, dtype=torch.bool)
    block = weight[rows].abs().flatten()
    k = math.ceil(ratio * block.numel())
    if k > 0:
        tau = torch.topk(block, k, largest=False).values[-1]
        mask[rows] = weight[rows].abs() > tau
    return mask


def _magnitude_mask(weight: torch.Tensor, ratio: float) -> torch.Tensor:
    flat = weight.abs().flatten()
    k = math.ceil(ratio * flat.numel())
    if k == 0:
        return torch.ones_like(weight, dtype=torch.bool)
    tau = torch.topk(flat, k, largest=False).values[-1]
    return weight.abs() > tau


class Pruner:
    """Computes masks once and re-applies them after each optimiser step."""

    def __init__(self, actor: nn.Module, config: PruneConfig) -> None:
        self.masks: dict[str, torch.Tensor] = {}
        params = dict(actor.named_parameters())
        hidden = actor.config.hidden
        gates = (slice(0, hidden), slice(3 * hidden, 4 * hidden))
        for lstm, ratio in (("encoder", config.encoder_ratio), ("decoder", config.decoder_ratio)):
            for kind in ("weight_ih", "weight_hh"):
                name = f"{lstm}.{kind}_l0" if lstm == "encoder" else f"{lstm}.{kind}"
                weight = params[name].detach()
                mask = torch.ones_like(weight, dtype=torch.bool)
                for rows in gates:
                    mask &= _gate_mask(weight, rows, ratio)
                self.masks[name] = mask
        for name in ("w_ref.weight", "w_query.weight", "value.weight", "out1.weight", "out2.weight"):
            if name in params and config.dense_ratio > 0:
                self.masks[name] = _magnitude_mask(params[name].detach(), config.dense_ratio)
        self.actor = actor
        self.apply()

    @torch.no_grad()
    def apply(self) -> None:
        params = dict(self.actor.named_parameters())
        for name, mask in self.masks.items():
            params[name].mul_(mask.to(params[name].dtype))

    def pruned(self) -> int:
        return int(sum((~m).sum().item() for m in self.masks.values()))


def parameter_report(actor: nn.Module, critic: nn.Module, pruner: Pruner | None) -> dict[str, float]:
    """The paper's Table 6 columns: parameters before and after, and sparsity."""
    total = sum(p.numel() for p in actor.parameters()) + sum(p.numel() for p in critic.parameters())
    removed = pruner.pruned() if pruner is not None else 0
    return {"params_initial": total, "params_pruned": total - removed, "sparsity_pct": 100 * removed / total}
