"""The actor of AC-RL-PtrNet: an LSTM pointer network with Bahdanau or DEMA attention.

Structure (seed paper, section 1.3.1 and 2.1):

* coordinate embedding ``Linear(3 -> d)``;
* LSTM encoder over the points in input order (Eq. 2); its final state starts
  the decoder (``d_0 = h_N``);
* an LSTMCell decoder fed the embedding of the node chosen last (Eq. 5; a
  learned start token before the first choice);
* a pointer over the unvisited nodes (Eq. 3-4, visited logits set to -inf).

``attention = "bahdanau"`` is the baseline, ``u_i = v^T tanh(W1 h_i + W2 d_t)``.

``attention = "dema"`` is section 2.1, with these readings of what the paper
leaves open, each chosen so that with one head, no distance term and beta = 1
the pointer's scores and distribution are exactly the baseline's (a test
checks it; the DEMA decoder still takes the context output as a second input,
so the two networks differ beyond the attention):

* heads: the additive score is split into ``heads`` subspaces, each with its own
  ``v_h``; head h scores ``v_h^T tanh(W1_h h_i + W2_h d_t + psi_h(d_ci))``;
* distance encoding (Eq. 17): ``psi(d) = W_d d + b_d`` of the Euclidean distance
  from the current node to candidate i, added to the query inside the tanh
  ("fused with the query vectors"); before the first choice there is no
  current node, the distances are zero and only ``b_d`` is added;
* adaptive EMA (Eq. 18-19): per head, ``w_t = beta_t a_t + (1 - beta_t) w_{t-1}``
  over the still-unvisited nodes (renormalised), where ``w_{t-1}`` is the
  previous step's smoothed weights (a recursive EMA);
  ``beta_t = 1 / (1 + gamma rho_t)`` and ``rho_t`` is the share of unvisited
  nodes within ``density_radius`` of the current node (0 = sparse, 1 = all
  near), so ``beta`` stays in (1 / (1 + gamma), 1]; ``gamma`` is learnable
  (softplus of a parameter, initialised at 1) so training sets how much history
  dense regions keep;
* the pointer distribution is the mean of the heads' smoothed weights;
* context and output (Eq. 20-21): ``c_t = sum_i w_ti V h_i``, with ``w_t`` the
  head-averaged smoothed weights (the pointer distribution) over the full
  value projection, rather than per-head weights over per-head slices, through
  ``Linear -> ReLU -> Linear``; the output joins the chosen node's embedding as
  the decoder's next input, which is how the attention's output reaches the next
  decision.

``distance_encoding = False`` gives the paper's NoDist-DEMA.

The paper's Table 5 compares three more attention mechanisms in DEMA's place: graph attention
(GAT), efficient multi-scale attention (EMSA) and seer attention (SeA). It describes none of them
and cites no source for them, so each is built here after the paper that introduced it, in DEMA's
frame so that only the attention differs: ``heads`` subspaces scored from the decoder state
against the encoder outputs, the pointer the mean of the heads' distributions over the unvisited
nodes, and the same context ``c_t`` through ``Linear -> ReLU -> Linear`` into the next decoder
input; none has DEMA's EMA or distance encoding.

* ``attention = "gat"``, Velickovic et al. 2018 (ICLR), "Graph Attention Networks": the decoder
  state is one more node attending to the encoder's nodes, one shared projection ``W`` for both,
  ``e_hi = LeakyReLU_0.2(a_h^T [W_h d_t || W_h h_i])`` per head. GAT's score is a sum of a query
  term and a key term under a monotone function, so within a head the order of the candidates
  never depends on the query (Brody et al. 2022, "How attentive are graph attention networks?"):
  only the mean over heads can change which node wins. GAT aggregates ``W h_j``; here the context
  is the frame's common value projection, as for every variant, so that only the scoring differs.
* ``attention = "emsa"``, after Ouyang et al. 2023 (ICASSP), "Efficient Multi-Scale Attention
  Module with Cross-Spatial Learning": channels are split into groups that look at different
  receptive fields, a point-wise branch fused with a wider one. On a point set the receptive
  field of node i at scale s is its s nearest nodes (itself included), so head h's key for node
  i is its own projection plus the mean of a second projection over that neighbourhood,
  ``k_hi = (W1 h_i)_h + mean_{j in N_s(i)} (W_c h_j)_h``, with scales (1, 4, 8, 16) cycled over
  the heads and each neighbourhood mean computed once per instance; scores are scaled dot
  products ``q_h . k_hi / sqrt(d_head)``. (Keys of the neighbourhood mean alone make the coarse
  heads' distributions nearly flat, and a mean of heads with them barely learns.) Only the
  multi-scale grouping is modelled: the module's cross-spatial learning (each branch's pooled,
  softmaxed output multiplied into the other's, then a sigmoid reweighting of the features) has
  no counterpart here.
* ``attention = "sea"``, after Gao et al. 2024, "SeerAttention: Learning Intrinsic Sparse
  Attention in Your LLMs": a learned gate scores pooled blocks of keys and attention is computed
  only over the blocks it keeps. The nodes have no order to cut into blocks, so node i's block is
  its 8 nearest nodes; per head the gate ``g_hi = q^g_h . mean_block(i) K^g_h / sqrt(d_head)``
  keeps the best-gated half of the unvisited nodes (at least one), and the kept nodes' scores are
  ``q_h . k_hi / sqrt(d_head) + log sigmoid(g_hi)`` (the gate trains through that term; the paper
  distils its gate from the dense attention, which a policy trained by reward does not have).
  SeerAttention keeps whole blocks; here the gate scores node i by its block's pooled keys but
  keeps node i alone (blocks overlap on a point set), a node-level top-k with smoothed gate keys.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

ATTENTIONS = ("bahdanau", "dema", "gat", "emsa", "sea")
CONTEXT_ATTENTIONS = ("dema", "gat", "emsa", "sea")
"""The attentions whose context output joins the decoder's next input (all but the baseline's)."""
EMSA_SCALES = (1, 4, 8, 16)
"""EMSA's neighbourhood sizes, cycled over the heads."""
SEA_BLOCK = 8
"""SeA's block: each node's nearest nodes, itself included, whose keys the gate pools."""
SEA_KEEP = 0.5
"""SeA's share of the unvisited nodes the gate keeps."""


@dataclass(frozen=True)
class ActorConfig:
    hidden: int = 128
    attention: str = "bahdanau"
    heads: int = 8
    distance_encoding: bool = True
    density_radius: float = 0.2
    """Radius (unit-cube units) for the local density rho_t of DEMA's beta."""
    gamma_init: float = 1.0
    fixed_beta: float | None = None
    """Overrides beta_t (tests use 1.0 to switch the EMA off)."""

    def __post_init__(self) -> None:
        if self.attention not in ATTENTIONS:
            raise ValueError(f"attention must be one of {ATTENTIONS}, got {self.attention!r}")
        if self.hidden < 1 or self.heads < 1 or self.hidden % self.heads:
            raise ValueError(f"hidden ({self.hidden}) must be a positive multiple of heads ({self.heads})")

    def to_dict(self) -> dict:
        return asdict(self)


class PointerActor(nn.Module):
    def __init__(self, config: ActorConfig) -> None:
        super().__init__()
        self.config = config
        h = config.hidden
        self.embed = nn.Linear(3, h)
        self.encoder = nn.LSTM(h, h, batch_first=True)
        dema = config.attention == "dema"
        contextual = config.attention in CONTEXT_ATTENTIONS
        self.decoder = nn.LSTMCell(2 * h if contextual else h, h)
        self.start = nn.Parameter(torch.zeros(2 * h if contextual else h))
        nn.init.uniform_(self.start, -0.1, 0.1)
        heads = config.heads if contextual else 1
        self.heads = heads
        self.w_ref = nn.Linear(h, h, bias=False)  # W1 (GAT's shared W; the keys' projection)
        self.w_query = nn.Linear(h, h, bias=False)  # W2 (the query's projection)
        if config.attention in ("bahdanau", "dema"):
            self.v = nn.Parameter(torch.empty(heads, h // heads))
            nn.init.uniform_(self.v, -(h**-0.5), h**-0.5)
        if contextual:
            self.value = nn.Linear(h, h, bias=False)
            self.out1 = nn.Linear(h, h)
            self.out2 = nn.Linear(h, h)
        if config.attention == "gat":
            self.a_query = nn.Parameter(torch.empty(heads, h // heads))
            self.a_key = nn.Parameter(torch.empty(heads, h // heads))
            for a in (self.a_query, self.a_key):
                nn.init.uniform_(a, -((h // heads) ** -0.5), (h // heads) ** -0.5)
        if config.attention == "emsa":
            self.w_context = nn.Linear(h, h, bias=False)
        if config.attention == "sea":
            self.gate_key = nn.Linear(h, h, bias=False)
            self.gate_query = nn.Linear(h, h, bias=False)
        if dema:
            if config.distance_encoding:
                self.psi = nn.Linear(1, h)  # Eq. 17, one d_head slice per head
            self.gamma_raw = nn.Parameter(
                torch.tensor(float(torch.log(torch.expm1(torch.tensor(config.gamma_init)))))
            )

    @property
    def gamma(self) -> torch.Tensor:
        return nn.functional.softplus(self.gamma_raw)

    def encode(
        self, points: torch.Tensor
    ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor], torch.Tensor]:
        emb = self.embed(points)
        enc, (h_n, c_n) = self.encoder(emb)
        return enc, (h_n[0], c_n[0]), emb

    def head_projection(self) -> torch.Tensor:
        """Each head's ``v_h`` as one (h x heads) block-diagonal matrix: a plain matmul is about 40%
        faster here than the equivalent einsum's batched products. Built once per forward pass."""
        return torch.block_diag(*self.v.unsqueeze(-1).unbind(0))

    def scores(
        self,
        ref: torch.Tensor,
        query: torch.Tensor,
        distance: torch.Tensor | None,
        v_block: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Per-head additive scores (B, heads, N) from projected references (B, N, h);
        ``v_block`` is :meth:`head_projection`, passed in by a decoding loop that reuses it."""
        b, n, h = ref.shape
        if distance is not None and self.config.attention == "dema" and self.config.distance_encoding:
            # psi(d) = W_d d + b_d (Eq. 17), folded into the query and one fused multiply-add.
            inner = ref + (query + self.psi.bias)[:, None, :]
            inner = torch.addcmul(inner, distance[..., None], self.psi.weight[:, 0])
        else:
            inner = ref + query[:, None, :]
        if v_block is None:
            v_block = self.head_projection()
        return (torch.tanh(inner).reshape(b * n, h) @ v_block).view(b, n, self.heads).transpose(1, 2)

    def forward(
        self,
        points: torch.Tensor,
        decode: str = "sample",
        generator: torch.Generator | None = None,
        return_logits: bool = False,
        first: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor] | tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Tours (B, N) and their summed log-probabilities (B,) for points (B, N, 3).

        ``decode`` is ``"sample"`` (multinomial, for training and sampling
        inference) or ``"greedy"``. With ``return_logits`` also the per-step
        log-probabilities (B, N, N). ``first`` (B,) forces each tour's first node
        (multi-start decoding); the rest is decoded as ``decode`` says.
        """
        b, n, _ = points.shape
        enc, (hx, cx), emb = self.encode(points)
        ref = self.w_ref(enc)
        dema = self.config.attention == "dema"
        contextual = self.config.attention in CONTEXT_ATTENTIONS
        values = self.value(enc) if contextual else None
        keys = self._variant_keys(enc, ref, points) if contextual and not dema else None
        visited = torch.zeros(b, n, dtype=torch.bool, device=points.device)
        decoder_in = self.start.expand(b, -1)
        smoothed = None
        current = None
        tours, logps, all_logp = [], [], []
        rows = torch.arange(b, device=points.device)
        pair = torch.cdist(points, points) if dema else None
        v_block = self.head_projection() if keys is None else None
        for step in range(n):
            hx, cx = self.decoder(decoder_in, (hx, cx))
            distance = (
                pair[rows, current]
                if (dema and current is not None)
                else (torch.zeros(b, n, device=points.device) if dema else None)
            )
            if keys is not None:  # GAT, EMSA, SeA: the mean of the heads' distributions
                score = self._variant_scores(keys, hx, visited)
                score = score.masked_fill(visited[:, None, :], float("-inf"))
                probs = torch.softmax(score, dim=-1).mean(dim=1)
                logp = torch.log(probs.clamp_min(1e-30)).masked_fill(visited, float("-inf"))
            elif dema:
                score = self.scores(ref, self.w_query(hx), distance, v_block)
                score = score.masked_fill(visited[:, None, :], float("-inf"))
                beta = self._beta(distance, visited, current)
                smoothed = ema_weights(torch.softmax(score, dim=-1), smoothed, visited, beta)
                probs = smoothed.mean(dim=1)
                logp = torch.log(probs.clamp_min(1e-30)).masked_fill(visited, float("-inf"))
            else:
                score = self.scores(ref, self.w_query(hx), distance, v_block)
                logp = torch.log_softmax(score[:, 0].masked_fill(visited, float("-inf")), dim=-1)
            if step == 0 and first is not None:
                choice = first
            elif decode == "greedy":
                choice = logp.argmax(dim=-1)
            else:
                choice = torch.multinomial(logp.exp(), 1, generator=generator)[:, 0]
            tours.append(choice)
            logps.append(logp[rows, choice])
            if return_logits:
                all_logp.append(logp)
            visited = visited.clone()
            visited[rows, choice] = True
            chosen = emb[rows, choice]
            if contextual:
                context = torch.einsum("bn,bnh->bh", probs, values)
                out = self.out2(torch.relu(self.out1(context)))
                decoder_in = torch.cat([chosen, out], dim=-1)
            else:
                decoder_in = chosen
            current = choice
        tour = torch.stack(tours, dim=1)
        total = torch.stack(logps, dim=1).sum(dim=1)
        if return_logits:
            return tour, total, torch.stack(all_logp, dim=1)
        return tour, total

    def _split(self, x: torch.Tensor) -> torch.Tensor:
        """(B, ..., h) as (B, heads, ..., h / heads)."""
        *lead, h = x.shape
        return x.view(*lead, self.heads, h // self.heads).movedim(-2, 1)

    def _variant_keys(self, enc: torch.Tensor, ref: torch.Tensor, points: torch.Tensor) -> dict:
        """What GAT, EMSA or SeA computes once per instance from the encoder outputs (B, N, h)."""
        attention, n = self.config.attention, points.shape[1]
        if attention == "gat":  # a_key^T W h_i per head: (B, heads, N)
            return {"key_term": (self._split(ref) * self.a_key[None, :, None, :]).sum(-1)}
        near = torch.cdist(points, points).argsort(
            dim=-1, stable=True
        )  # (B, N, N): nearest first, ties by index
        if attention == "emsa":
            scales = [min(EMSA_SCALES[h % len(EMSA_SCALES)], n) for h in range(self.heads)]
            context = self.w_context(enc)
            means = {s: neighbourhood_mean(context, near[..., :s]) for s in set(scales)}
            per_head = [self._split(means[s])[:, h] for h, s in enumerate(scales)]  # (B, N, d_head) each
            return {"keys": self._split(ref) + torch.stack(per_head, dim=1)}
        block = near[..., : min(SEA_BLOCK, n)]
        return {
            "keys": self._split(ref),
            "gate_keys": self._split(neighbourhood_mean(self.gate_key(enc), block)),
        }

    def _variant_scores(self, keys: dict, hx: torch.Tensor, visited: torch.Tensor) -> torch.Tensor:
        """Per-head scores (B, heads, N) of GAT, EMSA or SeA for the decoder state ``hx`` (B, h)."""
        attention = self.config.attention
        if attention == "gat":  # the decoder state through GAT's shared W, then a_query
            query_term = (self._split(self.w_ref(hx)) * self.a_query).sum(-1)  # (B, heads)
            return nn.functional.leaky_relu(query_term[..., None] + keys["key_term"], 0.2)
        query = self._split(self.w_query(hx))  # (B, heads, d_head)
        scale = query.shape[-1] ** -0.5
        score = torch.einsum("bhd,bhnd->bhn", query, keys["keys"]) * scale
        if attention == "emsa":
            return score
        gate = torch.einsum("bhd,bhnd->bhn", self._split(self.gate_query(hx)), keys["gate_keys"]) * scale
        gate = gate.masked_fill(visited[:, None, :], float("-inf"))
        left = (~visited).sum(-1)  # (B,)
        keep = torch.clamp((left.float() * SEA_KEEP).ceil().long(), min=1)
        # Each node's rank by gate within its head (ties by index: nodes with one block tie).
        rank = gate.argsort(dim=-1, descending=True, stable=True).argsort(dim=-1)
        kept = rank < keep[:, None, None]
        return (score + nn.functional.logsigmoid(gate)).masked_fill(~kept, float("-inf"))

    def _beta(
        self, distance: torch.Tensor, visited: torch.Tensor, current: torch.Tensor | None
    ) -> torch.Tensor:
        b = distance.shape[0]
        if self.config.fixed_beta is not None:
            return torch.full((b,), self.config.fixed_beta, device=distance.device)
        if current is None:
            return torch.ones(b, device=distance.device)
        unvisited = ~visited
        near = (distance <= self.config.density_radius) & unvisited
        rho = near.sum(-1).float() / unvisited.sum(-1).clamp_min(1).float()
        return 1.0 / (1.0 + self.gamma * rho)


def neighbourhood_mean(features: torch.Tensor, neighbours: torch.Tensor) -> torch.Tensor:
    """Each node's mean feature over its ``neighbours`` (B, N, s) indices: (B, N, h)."""
    b, n, s = neighbours.shape
    gathered = torch.gather(features, 1, neighbours.reshape(b, n * s, 1).expand(-1, -1, features.shape[-1]))
    return gathered.view(b, n, s, -1).mean(dim=2)


def ema_weights(
    attn: torch.Tensor, previous: torch.Tensor | None, visited: torch.Tensor, beta: torch.Tensor
) -> torch.Tensor:
    """Eq. 18: ``beta attn + (1 - beta) previous``, the previous weights renormalised on unvisited nodes.

    ``attn`` and ``previous`` are (B, heads, N), ``visited`` (B, N), ``beta`` (B,).
    """
    if previous is None:
        return attn
    prev = previous.masked_fill(visited[:, None, :], 0.0)
    prev = prev / prev.sum(-1, keepdim=True).clamp_min(1e-12)
    return beta[:, None, None] * attn + (1 - beta[:, None, None]) * prev


def tour_lengths(points: torch.Tensor, tours: torch.Tensor, squared: bool = False) -> torch.Tensor:
    """Closed-tour lengths (B,) of tours (B, N) over points (B, N, 3)."""
    ordered = torch.gather(points, 1, tours[..., None].expand(-1, -1, 3))
    step = ordered - torch.roll(ordered, -1, dims=1)
    sq = (step**2).sum(-1)
    return sq.sum(-1) if squared else sq.sqrt().sum(-1)
