"""The attention model trained POMO-style, on rl4co: the 3D TSP environment and the policy.

The policy is rl4co's :class:`AttentionModelPolicy` (Kool et al. 2019: a transformer encoder over the
nodes, a pointer decoder attending from the first and the current node), with POMO's settings
(Kwon et al. 2020: six encoder layers, instance normalisation, no graph context) and one change for
this problem: the node embedding reads three coordinates instead of two. The environment is
rl4co's TSP environment, whose tour length is already dimension-free, over unit-cube points.

Instances come from the caller (``planner.pomo.state`` draws them from its own seeded
generator); the only random draw here is the policy's initial weights, from torch's global
generator, which ``planner.pomo.state.new_state`` seeds from the run's seed first.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from rl4co.envs import TSPEnv
from rl4co.models.zoo.am import AttentionModelPolicy
from tensordict import TensorDict
from torch import nn


@dataclass(frozen=True)
class PolicyConfig:
    embed_dim: int = 128
    encoder_layers: int = 6
    heads: int = 8
    feedforward: int = 512

    def __post_init__(self) -> None:
        for key in ("embed_dim", "encoder_layers", "heads", "feedforward"):
            value = getattr(self, key)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{key} must be a positive integer, got {value!r}")
        if self.embed_dim % self.heads:
            raise ValueError(f"embed_dim ({self.embed_dim}) must be a multiple of heads ({self.heads})")

    def to_dict(self) -> dict:
        return asdict(self)


class PointEmbedding(nn.Module):
    """The nodes' initial embedding: ``Linear(3 -> d)`` of the unit-cube coordinates (rl4co's TSP
    embedding is the same over two)."""

    def __init__(self, embed_dim: int) -> None:
        super().__init__()
        self.init_embed = nn.Linear(3, embed_dim)

    def forward(self, td: TensorDict) -> torch.Tensor:
        return self.init_embed(td["locs"])


def make_env() -> TSPEnv:
    """rl4co's TSP environment; its instances are always passed in (``reset(td)``). Its generator's
    size (20) is never used: multi-start decoding takes its first nodes from :func:`every_node_first`
    (rl4co's own choice, ``arange(starts) % 20``, would start an instance of 40 twice from each of
    its first 20 nodes and never from the rest)."""
    return TSPEnv()


def every_node_first(td: TensorDict, env: TSPEnv, num_starts: int) -> torch.Tensor:
    """POMO's first nodes: node s for start s of every instance, in rl4co's start-major layout
    (rollout ``s * B + b`` is instance b from node s)."""
    return torch.arange(num_starts, device=td.device).repeat_interleave(td.shape[0])


def make_policy(config: PolicyConfig) -> AttentionModelPolicy:
    return AttentionModelPolicy(
        env_name="tsp",
        init_embedding=PointEmbedding(config.embed_dim),
        embed_dim=config.embed_dim,
        num_encoder_layers=config.encoder_layers,
        num_heads=config.heads,
        feedforward_hidden=config.feedforward,
        normalization="instance",
        use_graph_context=False,
        train_decode_type="multistart_sampling",
        val_decode_type="multistart_greedy",
        test_decode_type="multistart_greedy",
    )


def instances(points: torch.Tensor) -> TensorDict:
    """A batch of unit-cube instances (B, N, 3) as rl4co's environment takes them."""
    return TensorDict({"locs": points}, batch_size=[points.shape[0]])
