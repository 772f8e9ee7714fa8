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
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

ATTENTIONS = ("bahdanau", "dema")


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
        self.decoder = nn.LSTMCell(2 * h if dema else h, h)
        self.start = nn.Parameter(torch.zeros(2 * h if dema else h))
        nn.init.uniform_(self.start, -0.1, 0.1)
        heads = config.heads if dema else 1
        self.heads = heads
        self.w_ref = nn.Linear(h, h, bias=False)  # W1
        self.w_query = nn.Linear(h, h, bias=False)  # W2
        self.v = nn.Parameter(torch.empty(heads, h // heads))
        nn.init.uniform_(self.v, -(h**-0.5), h**-0.5)
        if dema:
            if config.distance_encoding:
                self.psi = nn.Linear(1, h)  # Eq. 17, one d_head slice per head
            self.gamma_raw = nn.Parameter(
                torch.tensor(float(torch.log(torch.expm1(torch.tensor(config.gamma_init)))))
            )
            self.value = nn.Linear(h, h, bias=False)
            self.out1 = nn.Linear(h, h)
            self.out2 = nn.Linear(h, h)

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
        values = self.value(enc) if dema else None
        visited = torch.zeros(b, n, dtype=torch.bool, device=points.device)
        decoder_in = self.start.expand(b, -1)
        smoothed = None
        current = None
        tours, logps, all_logp = [], [], []
        rows = torch.arange(b, device=points.device)
        pair = torch.cdist(points, points) if dema else None
        v_block = self.head_projection()
        for step in range(n):
            hx, cx = self.decoder(decoder_in, (hx, cx))
            distance = (
                pair[rows, current]
                if (dema and current is not None)
                else (torch.zeros(b, n, device=points.device) if dema else None)
            )
            score = self.scores(ref, self.w_query(hx), distance, v_block)
            score = score.masked_fill(visited[:, None, :], float("-inf"))
            if dema:
                beta = self._beta(distance, visited, current)
                smoothed = ema_weights(torch.softmax(score, dim=-1), smoothed, visited, beta)
                probs = smoothed.mean(dim=1)
                logp = torch.log(probs.clamp_min(1e-30)).masked_fill(visited, float("-inf"))
            else:
                logp = torch.log_softmax(score[:, 0], dim=-1)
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
            if dema:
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
