"""The paper's Table 5 attentions (GAT, EMSA, SeA) in DEMA's place (issue 18, item 1)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from safpick import planner
from safpick.planner.learned.training import validation_set
from safpick.planner.ptrnet import model as ptr_model
from safpick.planner.ptrnet.model import ActorConfig, PointerActor
from safpick.planner.ptrnet.train import (
    ATTENTION_VARIANTS,
    TrainConfig,
    greedy_length,
    load_model,
    new_state,
    resume_state,
    save,
    train_step,
)

TINY = {"hidden": 32, "heads": 4, "batch": 64, "n": 10, "validation_size": 64}


@pytest.mark.parametrize("variant", ATTENTION_VARIANTS)
def test_a_few_steps_lower_the_validation_length(variant):
    # At 1e-3 these variants need hundreds of steps to move at this size (GAT barely learns at
    # all: its attention is static); 1e-2 shows learning in 60 (seeds 0-2 all lower it).
    state = new_state(TrainConfig(variant=variant, seed=0, lr=1e-2, **TINY))
    validation = validation_set(64, 10)
    before = greedy_length(state.actor, validation)
    for _ in range(60):
        train_step(state)
    assert greedy_length(state.actor, validation) < before


@pytest.mark.parametrize("variant", ATTENTION_VARIANTS)
def test_a_variant_reloads_identically_from_its_checkpoint(variant, tmp_path):
    state = new_state(TrainConfig(variant=variant, **TINY))
    for _ in range(2):
        train_step(state)
    save(state, tmp_path / "latest.pt")
    resumed, loaded = resume_state(tmp_path / "latest.pt"), load_model(tmp_path / "latest.pt")
    points = torch.rand(6, 12, 3, generator=torch.Generator().manual_seed(0))
    for actor in (state.actor, resumed.actor, loaded.actor):
        actor.eval()
    with torch.no_grad():
        tours = [
            a(points, decode="greedy", return_logits=True) for a in (state.actor, resumed.actor, loaded.actor)
        ]
    for tour, _logp, logits in tours[1:]:
        assert torch.equal(tour, tours[0][0]) and torch.equal(logits, tours[0][2])
    # Both continue the same way: the optimiser and the generators came back too.
    after = [train_step(s)["reward"] for s in (state, resumed)]
    assert after[0] == after[1]


def test_a_checkpoint_of_one_variant_is_refused_by_another(tmp_path):
    # The model's own loader: torch refuses the other variant's weights, load_model says so in one
    # line. (The ptrnet planner takes any variant's checkpoint by design: it builds the variant the
    # file names; ac-rl-ptrnet, which names the full model, refuses the others: the test after
    # next.) The CLI's resume is the next test.
    gat = new_state(TrainConfig(variant="gat", **TINY))
    save(gat, tmp_path / "gat.pt")
    sea = PointerActor(TrainConfig(variant="sea", **TINY).actor_config())
    payload = torch.load(tmp_path / "gat.pt", weights_only=True)
    with pytest.raises(RuntimeError):  # torch's own refusal, which load_model turns into one line
        sea.load_state_dict(payload["actor"])
    payload["train_config"]["variant"] = "sea"  # a file that claims to be another variant
    torch.save(payload, tmp_path / "claims-sea.pt")
    with pytest.raises(ValueError, match=r"claims-sea\.pt: weights do not match the model configuration"):
        load_model(tmp_path / "claims-sea.pt")


def test_ac_rl_ptrnet_refuses_another_variants_checkpoint_and_ptrnet_loads_it(tmp_path):
    save(new_state(TrainConfig(variant="gat", **TINY)), tmp_path / "gat.pt")
    with pytest.raises(ValueError, match=r"gat\.pt: a 'gat' pointer network, not the full AC-RL-PtrNet"):
        planner.get("ac-rl-ptrnet", checkpoint=str(tmp_path / "gat.pt"))
    points = np.random.default_rng(3).random((7, 3))
    tour = planner.get("ptrnet", checkpoint=str(tmp_path / "gat.pt")).solve(planner.PickInstance(points))
    assert sorted(tour.tour.order) == list(range(7))
    save(new_state(TrainConfig(variant="full", **TINY)), tmp_path / "full.pt")
    full = planner.get("ac-rl-ptrnet", checkpoint=str(tmp_path / "full.pt")).solve(
        planner.PickInstance(points)
    )
    assert sorted(full.tour.order) == list(range(7))


def _actor_and_keys(attention: str, batch: int, nodes: int, seed: int) -> tuple[PointerActor, dict]:
    """A fresh actor of ``attention`` and what it computes once for a seeded random instance."""
    torch.manual_seed(seed)  # the actor's initial weights, so a failure reproduces
    actor = PointerActor(ActorConfig(hidden=32, heads=4, attention=attention)).eval()
    points = torch.rand(batch, nodes, 3, generator=torch.Generator().manual_seed(seed))
    enc, _, _ = actor.encode(points)
    return actor, actor._variant_keys(enc, actor.w_ref(enc), points)


def test_gat_orders_the_candidates_of_a_head_the_same_for_every_query():
    # GAT's static attention (Brody et al. 2022): the query only shifts a head's scores.
    actor, keys = _actor_and_keys("gat", batch=2, nodes=15, seed=2)
    visited = torch.zeros(2, 15, dtype=torch.bool)
    with torch.no_grad():
        orders = [
            actor._variant_scores(
                keys, torch.randn(2, 32, generator=torch.Generator().manual_seed(s)), visited
            ).argsort(dim=-1)
            for s in range(5)
        ]
    # LeakyReLU is monotone, so ties aside every query ranks a head's candidates alike.
    assert all(torch.equal(order, orders[0]) for order in orders[1:])


def test_sea_keeps_the_gates_best_half_of_the_unvisited_nodes():
    actor, keys = _actor_and_keys("sea", batch=3, nodes=11, seed=4)
    visited = torch.zeros(3, 11, dtype=torch.bool)
    visited[0, :4] = True  # 7 left: 4 kept
    visited[1, :10] = True  # 1 left: it is kept
    with torch.no_grad():
        score = actor._variant_scores(
            keys, torch.randn(3, 32, generator=torch.Generator().manual_seed(0)), visited
        )
    kept = torch.isfinite(score)
    assert not (kept & visited[:, None, :]).any()
    assert kept[0].sum(-1).tolist() == [4] * 4 and kept[1].sum(-1).tolist() == [1] * 4
    assert kept[2].sum(-1).tolist() == [6] * 4


def test_emsa_heads_see_neighbourhoods_of_their_scale():
    features = torch.arange(12.0).view(1, 4, 3)
    neighbours = torch.tensor([[[0, 1], [1, 2], [2, 3], [3, 0]]])
    mean = ptr_model.neighbourhood_mean(features, neighbours)
    assert torch.equal(mean[0, 0], (features[0, 0] + features[0, 1]) / 2)
    actor = PointerActor(ActorConfig(hidden=32, heads=4, attention="emsa")).eval()
    points = torch.rand(1, 20, 3, generator=torch.Generator().manual_seed(5))
    enc, _, _ = actor.encode(points)
    ref, context = actor.w_ref(enc), actor.w_context(enc)
    keys = actor._variant_keys(enc, ref, points)["keys"]
    own = actor._split(ref)
    assert torch.allclose(keys[:, 0], own[:, 0] + actor._split(context)[:, 0])  # scale 1: the node alone
    nearest4 = torch.cdist(points, points).argsort(dim=-1)[..., :4]
    wide = actor._split(ptr_model.neighbourhood_mean(context, nearest4))
    assert torch.allclose(keys[:, 1], own[:, 1] + wide[:, 1])


def test_resuming_a_run_as_another_variant_is_one_line_before_any_work(tmp_path, capsys):
    from safpick.sim.cli import main

    save(new_state(TrainConfig(variant="gat", **TINY)), tmp_path / "latest.pt")
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(["train", "--variant", "sea", "--resume", "--out", str(tmp_path), "--steps", "5"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--variant sea: " in err[0] and "variant = 'gat'" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before
