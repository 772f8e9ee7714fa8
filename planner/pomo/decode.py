"""Greedy decoding of the attention model straight on its weights, without rl4co's environment loop.

rl4co decodes through a TensorDict environment that it steps, copies and re-masks at every node;
on a CPU at n = 40 that bookkeeping costs about a millisecond a step, more than the network.
The computation is the same as rl4co's ``AttentionModelDecoder`` with the TSP context (Kool et
al. 2019): the encoder runs once, its embeddings are projected once to the glimpse keys, values
and logit keys, and each step only forms the query from the first and the current node, attends
over the unvisited nodes, and takes the best logit after rl4co's tanh clipping. Two products are
regrouped, which changes no value beyond rounding: the query's linear map of [first; current]
is the sum of its two halves' maps, each applied once to every node, and the output projection
is folded into the logit keys, so a step is one attention and one product. The tours are
rl4co's, node for node, on every instance tested (tests/test_pomo_decode.py, on the shipped
weights); the products are batched differently, so a near-tie could in principle round apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from torch.nn import functional as F

from safpick.planner.pomo.model import instances

if TYPE_CHECKING:  # an annotation only: rl4co loads with the policy
    from rl4co.models.zoo.am import AttentionModelPolicy


@dataclass(frozen=True)
class _Keys:
    """What every step attends over, computed once per batch: the glimpse keys and values split
    into heads (B, h, N, k), and the logit keys folded through the decoder's output projection
    (B, N, d), with that projection's bias as a per-node offset (B, N) when it has one."""

    glimpse_key: torch.Tensor
    glimpse_val: torch.Tensor
    logit_key: torch.Tensor
    logit_offset: torch.Tensor | None
    clip: float

    @classmethod
    def of(cls, decoder, nodes: torch.Tensor, clip: float) -> _Keys:
        key, val, logit_key = decoder.project_node_embeddings(nodes).chunk(3, dim=-1)
        heads = decoder.pointer.num_heads
        out = decoder.pointer.project_out  # glimpse = out(attended); logits = glimpse . logit_key
        scale = 1.0 / math.sqrt(nodes.shape[-1])
        folded = (logit_key @ out.weight) * scale  # so a step's logits are one product: attended . folded
        offset = None if out.bias is None else (logit_key @ out.bias) * scale
        return cls(_split_heads(key, heads), _split_heads(val, heads), folded, offset, clip)

    def logits(self, query: torch.Tensor, allowed: torch.Tensor) -> torch.Tensor:
        """rl4co's logits (B, S, N) for queries (B, S, d) over the ``allowed`` nodes (B, S, N):
        tanh-clipped (when the policy clips), the others -inf."""
        b, s, d = query.shape
        heads = self.glimpse_key.shape[1]
        q = query.view(b, s, heads, d // heads).transpose(1, 2)  # (B, h, S, k)
        attended = F.scaled_dot_product_attention(
            q, self.glimpse_key, self.glimpse_val, attn_mask=allowed[:, None]
        )
        logits = torch.bmm(attended.transpose(1, 2).reshape(b, s, d), self.logit_key.transpose(1, 2))
        if self.logit_offset is not None:
            logits = logits + self.logit_offset[:, None, :]
        # rl4co clips before masking; tanh saturates, so argmax over raw logits could break ties otherwise
        if self.clip > 0:
            logits = torch.tanh(logits) * self.clip
        return logits.masked_fill(~allowed, float("-inf"))

    def choose(self, query: torch.Tensor, allowed: torch.Tensor) -> torch.Tensor:
        """The best next node (B, S) for queries (B, S, d) over the ``allowed`` nodes (B, S, N)."""
        return self.logits(query, allowed).argmax(dim=-1)


def check_supported(policy: AttentionModelPolicy) -> None:
    """Refuse, in one line, a policy this decoder would decode differently from rl4co: it computes
    the TSP's static context (first and current node), no graph context, no dynamic embedding,
    the pointer's masked inner attention, as ``planner.pomo.model.make_policy`` builds them."""
    decoder = policy.decoder
    unsupported = [
        what
        for what, ok in (
            ("the graph context", not decoder.use_graph_context),
            ("a dynamic embedding", not decoder.is_dynamic_embedding),
            ("an unmasked inner attention", decoder.pointer.mask_inner),
            ("a context other than the TSP's", type(decoder.context_embedding).__name__ == "TSPContext"),
            ("a pointer other than PointerAttention", type(decoder.pointer).__name__ == "PointerAttention"),
        )
        if not ok
    ]
    if unsupported:
        raise ValueError(f"the lean decoder does not compute {', '.join(unsupported)}: decode with rl4co")


def greedy_tours(policy: AttentionModelPolicy, points: torch.Tensor, starts: torch.Tensor) -> torch.Tensor:
    """Greedy tours of ``points`` (B, N, 3) in the unit cube from each first node in ``starts``
    (S,): the tour of copy b from ``starts[s]`` is row ``s * B + b`` (rl4co's start-major layout).
    Returns (S * B, N) node indices, int64. The first node is always given: POMO trains every
    rollout from a given first node, so the policy's first-step placeholder is never trained."""
    check_supported(policy)
    batch, n, _ = points.shape
    device = points.device
    decoder, context = policy.decoder, policy.decoder.context_embedding.project_context
    with torch.no_grad():
        nodes, _ = policy.encoder(instances(points))  # (B, N, d)
        keys = _Keys.of(decoder, nodes, float(policy.tanh_clipping))
        # The step's query is context([first; current]): one product per node, made once.
        d = nodes.shape[-1]
        as_first, as_current = nodes @ context.weight[:, :d].T, nodes @ context.weight[:, d:].T
        if context.bias is not None:
            as_first = as_first + context.bias
        first_nodes = starts.to(device=device, dtype=torch.int64)[None, :].expand(batch, -1)  # (B, S)
        rows = torch.arange(batch, device=device)[:, None]
        columns = torch.arange(first_nodes.shape[1], device=device)[None, :]
        unvisited = torch.ones(batch, first_nodes.shape[1], n, dtype=torch.bool, device=device)
        unvisited[rows, columns, first_nodes] = False
        from_first, current, tour = as_first[rows, first_nodes], first_nodes, [first_nodes]
        for _ in range(n - 1):
            current = keys.choose(from_first + as_current[rows, current], unvisited)
            unvisited[rows, columns, current] = False
            tour.append(current)
        tours = torch.stack(tour, dim=-1)  # (B, S, N)
    return tours.transpose(0, 1).reshape(-1, n)


def _split_heads(x: torch.Tensor, heads: int) -> torch.Tensor:
    """(B, N, h * k) -> (B, h, N, k), rl4co's ``... g (h s) -> ... h g s``."""
    b, n, d = x.shape
    return x.view(b, n, heads, d // heads).transpose(1, 2)
