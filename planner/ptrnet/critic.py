"""Critics: the baseline LSTM critic and the enhanced critic of section 2.3.

Both estimate the expected tour length of an instance (the REINFORCE baseline
of Eq. 13-14) with parameters separate from the actor's.

* ``BaselineCritic``: embedding, its own LSTM encoder, the mean of the hidden
  states joined with the final one ("aggregating the hidden representations",
  section 1.3.4), then ``Linear -> ReLU -> Linear``.
* ``EnhancedCritic`` (Eq. 26-33): batch normalisation of the raw coordinates;
  ``Linear -> ReLU -> Linear -> LayerNorm`` with dropout (Eq. 26); an LSTM
  encoder (Eq. 27); a 1x1 conv1d reference projection (Eq. 28), a query
  projection of the final hidden state (Eq. 29), ``tanh`` compatibility and a
  softmax with a learned vector (Eq. 30-31), the context (Eq. 32), and
  ``MLP(LayerNorm(c + h_final))`` (Eq. 33). Dropout 0.1 (the paper gives no rate).
"""

from __future__ import annotations

import torch
from torch import nn


class BaselineCritic(nn.Module):
    def __init__(self, hidden: int = 128) -> None:
        super().__init__()
        self.embed = nn.Linear(3, hidden)
        self.encoder = nn.LSTM(hidden, hidden, batch_first=True)
        self.head = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1))

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        enc, (h_n, _) = self.encoder(self.embed(points))
        return self.head(torch.cat([enc.mean(dim=1), h_n[0]], dim=-1))[:, 0]


class EnhancedCritic(nn.Module):
    def __init__(self, hidden: int = 128, dropout: float = 0.1) -> None:
        super().__init__()
        self.norm_in = nn.BatchNorm1d(3)
        self.fc1 = nn.Linear(3, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.norm_embed = nn.LayerNorm(hidden)
        self.dropout = nn.Dropout(dropout)
        self.encoder = nn.LSTM(hidden, hidden, batch_first=True)
        self.ref = nn.Conv1d(hidden, hidden, kernel_size=1)
        self.query = nn.Linear(hidden, hidden)
        self.v = nn.Parameter(torch.empty(hidden))
        nn.init.uniform_(self.v, -(hidden**-0.5), hidden**-0.5)
        self.norm_out = nn.LayerNorm(hidden)
        self.head = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1))

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        b, n, _ = points.shape
        x = self.norm_in(points.reshape(b * n, 3)).reshape(b, n, 3)
        e = self.dropout(self.norm_embed(self.fc2(torch.relu(self.fc1(x)))))  # Eq. 26
        h, (h_n, _) = self.encoder(e)  # Eq. 27
        final = h_n[0]
        u_ref = self.ref(h.transpose(1, 2))  # Eq. 28: (B, d, N)
        u_q = self.query(final)[:, :, None]  # Eq. 29
        u = torch.tanh(u_ref + u_q)  # Eq. 30
        alpha = torch.softmax(torch.einsum("d,bdn->bn", self.v, u), dim=-1)  # Eq. 31
        context = torch.einsum("bn,bnd->bd", alpha, h)  # Eq. 32
        return self.head(self.norm_out(context + final))[:, 0]  # Eq. 33
