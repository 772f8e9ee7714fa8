"""Multistart decoding and the cube's symmetries (issue 18, item 2)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from safpick import planner
from safpick.planner import PickInstance
from safpick.planner.learned.planner import start_nodes
from safpick.planner.learned.symmetry import CUBE_SYMMETRIES, symmetric_copies
from safpick.planner.normalise import unit_cube
from safpick.planner.ptrnet.model import tour_lengths
from safpick.planner.types import cycle_cost


def test_the_48_copies_are_distinct_isometries_inside_the_cube():
    points = torch.rand(30, 3, generator=torch.Generator().manual_seed(0))
    copies = symmetric_copies(points, 48)
    assert len(CUBE_SYMMETRIES) == 48 and torch.equal(copies[0], points)
    assert copies.min() >= 0 and copies.max() <= 1
    assert len({tuple(copy[0].tolist()) for copy in copies}) == 48  # a generic point goes 48 ways
    tour = torch.randperm(30, generator=torch.Generator().manual_seed(1))
    lengths = tour_lengths(copies, tour.expand(48, -1))
    assert torch.allclose(lengths, lengths[0].expand(48), rtol=0, atol=1e-5)


@pytest.mark.parametrize("name", ["ptrnet", "ac-rl-ptrnet", "pomo-cube40", "pomo-field", "pomo-field-time"])
def test_symmetries_outside_one_to_48_are_refused_naming_the_planner(name):
    with pytest.raises(ValueError, match=rf"^{re.escape(name)}: symmetries must lie in 1\.\.48"):
        planner.get(name, decode="multistart", symmetries=49)


@pytest.mark.parametrize(
    "decode, setting, reader",
    [
        ("greedy", {"symmetries": 48}, "multistart"),
        ("sample", {"starts": 4}, "multistart"),
        ("multistart", {"samples": 16}, "sample"),
    ],
)
@pytest.mark.parametrize("name", ["ptrnet", "pomo-cube40"])
def test_a_setting_the_decode_does_not_read_is_refused(name, decode, setting, reader):
    ((key, value),) = setting.items()
    reason = (
        f"{name}: {key} = {value} does nothing with decode = '{decode}'; it is read by decode = '{reader}'"
    )
    with pytest.raises(ValueError, match=f"^{re.escape(reason)}$"):
        planner.get(name, decode=decode, **setting)
    assert getattr(planner.get(name, decode=reader, **setting).params, key) == value  # read there


@pytest.mark.parametrize("name", ["ptrnet", "ac-rl-ptrnet"])
def test_multistart_returns_the_best_of_its_starts(name):
    instance = PickInstance(np.random.default_rng(3).random((11, 3)), home=np.zeros(3))
    solver = planner.get(name, decode="multistart", starts=5, symmetries=3)
    result = solver.solve(instance, seed=0)
    coords = torch.from_numpy(unit_cube(np.vstack([instance.home, instance.points]))).float()
    matrix = instance.cycle_matrix
    alone = []
    for copy in symmetric_copies(coords, 3):
        for start in start_nodes(12, 5):
            with torch.no_grad():
                tour = solver.actor(copy[None], decode="greedy", first=start[None])[0][0]
            assert int(tour[0]) == int(start)
            cycle = solver._to_cycles(tour.numpy()[None], instance, matrix, instance.point_offset)[0]
            alone.append(cycle_cost(matrix, cycle))
    assert result.evaluations == 15 and result.cost == pytest.approx(min(alone), rel=1e-12)


def test_multistart_from_every_node_is_never_worse_than_greedy():
    # Every start includes greedy's own first node, and from there greedy's own tour.
    for seed in range(3):
        instance = PickInstance(np.random.default_rng(seed).random((15, 3)), home=np.zeros(3))
        greedy = planner.get("ac-rl-ptrnet").solve(instance, seed=0)
        multi = planner.get("ac-rl-ptrnet", decode="multistart", symmetries=1).solve(instance, seed=0)
        assert multi.cost <= greedy.cost + 1e-12 and multi.evaluations == 16


def test_start_nodes_spread_evenly_and_distinct():
    assert start_nodes(10, None).tolist() == list(range(10))
    assert start_nodes(10, 40).tolist() == list(range(10))
    assert start_nodes(10, 4).tolist() == [0, 3, 6, 9]
    assert len(set(start_nodes(1000, 999).tolist())) == 999


@pytest.mark.parametrize("name", ["ac-rl-ptrnet", "pomo-cube40"])
def test_polishing_the_best_few_samples_is_polishing_each_and_keeping_the_best(name):
    from safpick.planner.local_search import local_search

    instance = PickInstance(np.random.default_rng(7).random((30, 3)), home=np.zeros(3))
    matrix = instance.cycle_matrix
    sampler = planner.get(name, decode="sample", samples=32)
    coords = torch.from_numpy(unit_cube(np.vstack([instance.home, instance.points]))).float()
    tours = torch.cat(list(sampler._candidate_batches(coords, np.random.default_rng(0)))).numpy()
    cycles = sampler._to_cycles(tours, instance, matrix, instance.point_offset)
    costs = {}
    for cycle in cycles:  # distinct cycles, the cheapest first (the earliest on a tie)
        costs.setdefault(tuple(cycle.tolist()), cycle_cost(matrix, cycle))
    ranked = sorted(costs, key=costs.get)
    polished = [cycle_cost(matrix, local_search(matrix, np.array(c))[0]) for c in ranked]
    assert min(polished[:8]) < polished[0]  # an instance where polishing more than the best pays
    # The sampler's rng is the one solve seeds: the same 32 tours.
    plain = sampler.solve(instance, seed=0)
    assert plain.cost == pytest.approx(costs[ranked[0]], rel=1e-12)
    for top in (1, 4, 8):
        result = planner.get(name, decode="sample", samples=32, polish=True, polish_top=top).solve(
            instance, seed=0
        )
        assert result.cost == pytest.approx(min(polished[:top]), rel=1e-12)
        assert result.evaluations == 32
    # More than the proposals hold: every distinct one is polished.
    every = planner.get(name, decode="sample", samples=32, polish=True, polish_top=1000).solve(
        instance, seed=0
    )
    assert every.cost == pytest.approx(min(polished), rel=1e-12) and every.extra["polished_tours"] == len(
        ranked
    )


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"polish": True, "polish_top": 0}, "polish_top must be >= 1, got 0"),
        ({"decode": "sample", "polish_top": 8}, "polish_top = 8 polishes nothing without polish = true"),
        (
            {"polish": True, "polish_top": 2},
            "polish_top = 2 needs several proposed tours; greedy proposes one",
        ),
    ],
)
def test_polish_top_that_would_do_nothing_is_refused(params, message):
    with pytest.raises(ValueError, match=message):
        planner.get("ac-rl-ptrnet", **params)


def test_multistart_proposes_repeated_tours_and_each_is_polished_once():
    from safpick.planner.learned.planner import cheapest_distinct

    instance = PickInstance(np.random.default_rng(5).random((12, 3)), home=np.zeros(3))
    solver = planner.get("ptrnet", decode="multistart", symmetries=8)
    coords = torch.from_numpy(unit_cube(np.vstack([instance.home, instance.points]))).float()
    matrix = instance.cycle_matrix
    batches = [
        solver._to_cycles(t.numpy(), instance, matrix, instance.point_offset)
        for t in solver._candidate_batches(coords, np.random.default_rng(0))
    ]
    proposed = np.vstack(batches)
    distinct = {tuple(c.tolist()) for c in proposed}
    assert len(distinct) < len(proposed)  # greedy tours from different starts and copies coincide
    ranked, count = cheapest_distinct(batches, matrix, keep=len(proposed))
    assert count == len(proposed) and {tuple(c.tolist()) for c in ranked} == distinct
    costs = [cycle_cost(matrix, c) for c in ranked]
    assert costs == sorted(costs)
    result = planner.get("ptrnet", decode="multistart", symmetries=8, polish=True, polish_top=500).solve(
        instance, seed=0
    )
    assert result.extra["polished_tours"] == len(distinct)
