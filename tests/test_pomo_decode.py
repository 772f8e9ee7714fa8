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


def _random_policy(seed: int, **settings) -> torch.nn.Module:
    """A small attention model with perturbed weights: no trained structure to hide an error."""
    from rl4co.models.zoo.am import AttentionModelPolicy

    from safpick.planner.pomo.model import PointEmbedding

    torch.manual_seed(seed)
    policy = AttentionModelPolicy(
        env_name="tsp",
        init_embedding=PointEmbedding(32),
        embed_dim=32,
        num_encoder_layers=2,
        num_heads=4,
        feedforward_hidden=64,
        **{"normalization": "instance", "use_graph_context": False, **settings},
    )
    with torch.no_grad():
        for parameter in policy.parameters():
            parameter.add_(torch.randn_like(parameter) * 0.5)
    return policy.eval()


def test_every_bias_and_no_clipping_decode_as_rl4co_does():
    # The shipped weights have no biases in the decoder and clip at 10: these branches run here.
    biased = _random_policy(0, linear_bias_decoder=True, out_bias_pointer_attn=True)
    context = biased.decoder.context_embedding
    with torch.no_grad():
        wide = torch.nn.Linear(context.project_context.in_features, context.project_context.out_features)
        wide.weight.copy_(context.project_context.weight)
        context.project_context = wide  # rl4co builds it without a bias; a bias must still fold right
    generator = torch.Generator().manual_seed(3)
    for policy in (biased, _random_policy(1, tanh_clipping=0.0)):
        for n in (5, 17, 30):
            points = torch.rand(6, n, 3, generator=generator)
            for starts in (torch.tensor([0]), torch.arange(n)):
                assert torch.equal(greedy_tours(policy, points, starts), rl4co_greedy(policy, points, starts))


def test_a_steps_logits_are_rl4cos_to_rounding():
    # Argmax ignores a wrong positive scale; the clipped logits themselves do not.
    from rl4co.utils.ops import unbatchify

    from safpick.planner.pomo.decode import _Keys

    policy, _ = cached_policy(str(SHIPPED_CUBE40))
    points = torch.rand(3, 12, 3, generator=torch.Generator().manual_seed(2))
    env, starts = make_env(), torch.tensor([0, 5])
    first = starts.repeat_interleave(3)
    with torch.no_grad():
        td = env.reset(instances(points))
        nodes, _ = policy.encoder(td)
        td = env.step(td.repeat(len(starts)).set("action", first))["next"]  # (S * B): start-major
        cached = policy.decoder._precompute_cache(nodes)
        expected, _ = policy.decoder(td, cached, num_starts=len(starts))  # (S * B, N), before clipping
        expected = unbatchify(torch.tanh(expected) * policy.tanh_clipping, len(starts))  # (B, S, N)
        context = policy.decoder.context_embedding
        query = context(nodes, unbatchify(td, len(starts)))  # (B, S, d)
        allowed = unbatchify(td["action_mask"], len(starts))
        got = _Keys.of(policy.decoder, nodes, float(policy.tanh_clipping)).logits(query, allowed)
    assert torch.allclose(got[allowed], expected[allowed], atol=1e-5)
    assert torch.isinf(got[~allowed]).all()


def test_a_policy_the_lean_decoder_does_not_compute_is_refused():
    from safpick.planner.pomo.decode import check_supported

    with pytest.raises(ValueError, match="does not compute the graph context: decode with rl4co"):
        check_supported(_random_policy(2, use_graph_context=True))
