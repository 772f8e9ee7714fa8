"""Sequencing with the attention model trained POMO-style: multi-start x symmetries, greedy, sampling.

The instance is mapped into the unit cube as for every learned planner (planner.learned.planner), the
home being one more node; ``multistart`` (the default, POMO's inference) decodes greedily from
``starts`` first nodes (every node by default) on each of ``symmetries`` symmetric copies (of
the cube's 48 for a model trained on unit-cube points, of the 8 upright ones for a model trained
on field stops), and the cheapest tour under the instance's own objective is kept; ``greedy`` is
one such tour, from node 0 (the home); ``sample`` draws ``samples`` tours, tour i from node
i mod M. The network never picks its own first node: POMO trains every rollout from a given one,
so the attention model's first-step placeholder is never trained. ``polish`` adds 2-opt and
Or-opt over the instance's cost matrix.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import torch

from safpick.planner.learned import planner as learned
from safpick.planner.learned.file_cache import cached_by_file
from safpick.planner.learned.planner import NeuralTourPlanner, start_nodes
from safpick.planner.learned.symmetry import UPRIGHT_SYMMETRIES, symmetric_copies
from safpick.planner.pomo.checkpoint import load_policy
from safpick.planner.pomo.decode import greedy_tours
from safpick.planner.pomo.model import instances, make_env
from safpick.planner.pomo.params import (
    POMO_CUBE40_ABOUT,
    POMO_FIELD_ABOUT,
    POMO_FIELD_TIME_ABOUT,
    PomoFieldParams,
    PomoFieldTimeParams,
    PomoParams,
)


class CachedPolicy(NamedTuple):
    policy: torch.nn.Module
    """The checkpoint's policy, in eval mode."""
    symmetry_group: tuple[int, ...] | None
    """The symmetries it was trained under: all 48 for unit-cube points (None), the 8 upright ones
    for field stops (their vertical is not a symmetry)."""


@cached_by_file
def cached_policy(path: str) -> CachedPolicy:
    """The policy of a checkpoint and its symmetry group; cached per file and modification time."""
    loaded = load_policy(path)
    return CachedPolicy(loaded.policy, UPRIGHT_SYMMETRIES if loaded.config.distribution == "field" else None)


class PomoPlanner(NeuralTourPlanner):
    __doc__ = POMO_CUBE40_ABOUT
    name = "pomo-cube40"
    Params = PomoParams

    def __init__(self, **params) -> None:
        super().__init__(**params)
        self.policy, self.symmetry_group = cached_policy(self.params.checkpoint)
        if self.symmetry_group is not None and self.params.symmetries > len(self.symmetry_group):
            raise ValueError(
                f"{self.name}: symmetries must lie in 1..{len(self.symmetry_group)} for a model trained on "
                f"field stops (the upright symmetries), got {self.params.symmetries}"
            )

    def _candidate_batches(self, points: torch.Tensor, rng: np.random.Generator) -> Iterator[torch.Tensor]:
        """Tours (B, M) for unit-cube ``points`` (M, 3), about SAMPLE_BATCH rollouts at a time."""
        p, env, n = self.params, make_env(), len(points)
        if n == 1:  # nothing to decide; rl4co's decoders need a choice to make
            yield torch.zeros((1, 1), dtype=torch.int64)
            return
        with torch.no_grad(), torch.random.fork_rng():
            torch.manual_seed(int(rng.integers(0, 2**62)))  # rl4co samples from torch's generator
            if p.decode == "greedy":  # one tour from node 0 (the home): see PomoParams.decode
                yield greedy_tours(self.policy, points[None], torch.zeros(1, dtype=torch.int64))
            elif p.decode == "sample":
                for lo in range(0, p.samples, learned.SAMPLE_BATCH):
                    first = torch.arange(lo, min(lo + learned.SAMPLE_BATCH, p.samples)) % n
                    yield self._sample(env, points, first)
            else:
                starts = start_nodes(n, p.starts)
                copies = symmetric_copies(points, p.symmetries, self.symmetry_group)
                per_pass = max(1, learned.SAMPLE_BATCH // len(starts))
                for lo in range(0, len(copies), per_pass):
                    yield greedy_tours(self.policy, copies[lo : lo + per_pass], starts)

    def _sample(self, env, points: torch.Tensor, first: torch.Tensor) -> torch.Tensor:
        """Tours of ``points`` (M, 3) sampled by rl4co's decoder, tour i from first node ``first[i]``."""
        keep = len(first)
        if keep == 1:  # rl4co decodes one start as no multi-start: ask for it twice
            first = first.repeat(2)
        out = self.policy(
            env.reset(instances(points[None])),
            env,
            phase="test",
            decode_type="multistart_sampling",
            num_starts=len(first),
            select_start_nodes_fn=lambda td, env, num_starts: first,
            calc_reward=False,
            return_actions=True,
        )
        return out["actions"][:keep]


class PomoFieldPlanner(PomoPlanner):
    __doc__ = POMO_FIELD_ABOUT
    name = "pomo-field"
    Params = PomoFieldParams


class PomoFieldTimePlanner(PomoPlanner):
    __doc__ = POMO_FIELD_TIME_ABOUT
    name = "pomo-field-time"
    Params = PomoFieldTimeParams
