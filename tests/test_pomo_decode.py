"""The lean greedy decoder against rl4co's own: the same tours, node for node, on the shipped weights."""

from __future__ import annotations

import pytest
import torch

from safpick.planner.pomo.decode import greedy_tours
from safpick.planner.pomo.infer import cached_policy
from safpick.planner.pomo.model import instances, make_env
from safpick.planner.pomo.params import SHIPPED_CUBE40, SHIPPED_FIELD


def rl4co_greedy(policy, points: torch.Tensor, starts: torch.Tensor) -> torch.Tensor:
    """rl4co's multi-start greedy tours, rows start-major (s * B + b)."""
    env, keep = make_env(), None
    if len(starts) == 1:  # rl4co decodes one start as no multi-start: ask for it twice
        keep, starts = points.shape[0], starts.repeat(2)
    first = starts.repeat_interleave(points.shape[0])
    with torch.no_grad():
        out = policy(
            env.reset(instances(points)),
            env,
            phase="test",
            decode_type="multistart_greedy",
            return_actions=True,
            num_starts=len(starts),
            select_start_nodes_fn=lambda td, env, num_starts: first,
        )
    return out["actions"][:keep]


@pytest.mark.parametrize("weights", [SHIPPED_CUBE40, SHIPPED_FIELD], ids=["cube40", "field"])
def test_the_lean_decoder_gives_rl4cos_tours_node_for_node(weights):
    policy, _ = cached_policy(str(weights))
    generator = torch.Generator().manual_seed(7)
    for n in (2, 9, 40):
        points = torch.rand(5, n, 3, generator=generator)
        for starts in (torch.tensor([0]), torch.tensor([n - 1]), torch.tensor([0, n - 1]), torch.arange(n)):
            expected = rl4co_greedy(policy, points, starts)
            got = greedy_tours(policy, points, starts)
            assert got.dtype == torch.int64 and torch.equal(got, expected), (n, starts)


def test_every_row_is_a_tour_from_its_own_start():
    policy, _ = cached_policy(str(SHIPPED_CUBE40))
    points = torch.rand(3, 12, 3, generator=torch.Generator().manual_seed(1))
    starts = torch.tensor([4, 0, 11])
    tours = greedy_tours(policy, points, starts)
    assert tours.shape == (9, 12)
    assert torch.equal(tours[:, 0], starts.repeat_interleave(3))
    assert all(sorted(row.tolist()) == list(range(12)) for row in tours)
