"""A POMO training run in memory: the policy and its optimiser, one training step, and the
multi-start greedy validation."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import torch
from rl4co.models import POMO
from rl4co.utils.ops import unbatchify

from safpick.planner.learned.training import (
    resolve_device,
)
from safpick.planner.pomo.config import PomoTrainConfig
from safpick.planner.pomo.model import every_node_first, instances, make_env, make_policy
from safpick.planner.pomo.stops import TrainingStops, rollout_costs


@dataclass
class PomoState:
    config: PomoTrainConfig
    model: POMO
    """rl4co's POMO module: the policy, the environment and the shared baseline's loss."""
    optimizer: torch.optim.Optimizer
    generator: torch.Generator
    """The training instances' generator (CPU: the same batches on any device); the rollouts sample
    from torch's global generator on the model's device."""
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))
    stops: TrainingStops | None = None
    """The field stops a ``distribution = 'field'`` run draws from."""
    init: dict | None = None
    """A warm-started run's origin (:func:`warm_start`): the weights' file name and step."""
    step: int = 0
    best_validation: float = math.inf
    history: list[dict] = field(default_factory=list)

    @property
    def policy(self) -> torch.nn.Module:
        return self.model.policy


def new_state(config: PomoTrainConfig, device: str = "cpu", stops: TrainingStops | None = None) -> PomoState:
    dev = resolve_device(device)
    torch.manual_seed(config.seed)  # the weights' initialisation, then the rollouts' sampling
    env = make_env()
    with warnings.catch_warnings():  # Lightning's advice on saving hyperparameters: no Lightning here
        warnings.simplefilter("ignore")
        model = POMO(env, make_policy(config.policy_config()))
    model.policy.to(dev)
    optimizer = torch.optim.Adam(model.policy.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    generator = torch.Generator().manual_seed(config.seed)
    if (config.distribution == "field") != (stops is not None):
        raise ValueError(
            f"distribution {config.distribution!r} with{'out' if stops is None else ''} field stops"
        )
    return PomoState(config, model, optimizer, generator, dev, stops)


def train_step(state: PomoState) -> dict[str, float]:
    c = state.config
    state.policy.train()
    if state.stops is None:
        points, matrices = torch.rand(c.batch, c.n, 3, generator=state.generator), None
    else:
        points, matrices = state.stops.draw(c.batch, state.generator)
    n = points.shape[1]
    batch = instances(points.to(state.device))
    td = state.model.env.reset(batch)
    env = state.model.env
    out = state.policy(td, env, phase="train", num_starts=n, select_start_nodes_fn=every_node_first)
    if c.objective == "time":  # the stop's own time matrix prices each rollout
        out["reward"] = -rollout_costs(matrices.to(state.device), out["actions"])
    reward = unbatchify(out["reward"], n)  # (batch, starts)
    log_likelihood = unbatchify(out["log_likelihood"], n)
    state.model.calculate_loss(td, batch, out, reward, log_likelihood)
    state.optimizer.zero_grad()
    out["loss"].backward()
    state.optimizer.step()
    state.step += 1
    return {"reward": float(reward.mean()), "best_of_starts": float(reward.max(dim=1).values.mean())}


@torch.no_grad()
def multistart_cost(
    policy: torch.nn.Module, points: torch.Tensor, matrices: torch.Tensor | None = None
) -> torch.Tensor:
    """Each instance's cheapest greedy tour from every first node (B,): its length over ``points``
    (B, n, 3), or its cost over ``matrices`` (B, n, n) when given."""
    policy.eval()
    env = make_env()
    n = points.shape[1]
    device = next(policy.parameters()).device
    if n == 1:
        return torch.zeros(len(points))
    out = policy(
        env.reset(instances(points.to(device))),
        env,
        phase="test",
        num_starts=n,
        return_actions=True,
        select_start_nodes_fn=every_node_first,
    )
    reward = out["reward"] if matrices is None else -rollout_costs(matrices.to(device), out["actions"])
    return -unbatchify(reward, n).max(dim=1).values.cpu()


def multistart_length(policy: torch.nn.Module, points: torch.Tensor) -> float:
    """Mean over instances of the shortest greedy tour from every first node."""
    return float(multistart_cost(policy, points).mean())


@dataclass
class ValidationStops:
    """Held-out field stops by node count: points (k, n, 3) and, for the time objective, matrices."""

    points: dict[int, torch.Tensor]
    matrices: dict[int, torch.Tensor] | None

    def mean_cost(self, policy: torch.nn.Module) -> float:
        costs = [
            multistart_cost(policy, p, None if self.matrices is None else self.matrices[n])
            for n, p in self.points.items()
        ]
        return float(torch.cat(costs).mean())


def parameter_count(policy: torch.nn.Module) -> int:
    return sum(p.numel() for p in policy.parameters())
