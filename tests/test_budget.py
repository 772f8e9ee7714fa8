"""Planning budgets: work past an hour or 8 GiB is refused before it starts, defaults never are."""

from __future__ import annotations

import numpy as np
import pytest

from safpick import planner
from safpick.planner import budget
from safpick.planner.base import SMALLEST_SEARCHED
from safpick.planner.registry import planner_class
from safpick.planner.types import PickInstance
from safpick.sim.field import MAX_STOP_POINTS


@pytest.mark.parametrize("name", planner.available())
def test_defaults_fit_the_budget_on_the_largest_stop(name):
    solver = planner.get(name)
    for nodes in (SMALLEST_SEARCHED, 41, MAX_STOP_POINTS + 1):
        work = solver.work(nodes)
        assert 0 <= work.seconds <= budget.TIME_BUDGET_S and 0 <= work.bytes <= budget.MEMORY_BUDGET_BYTES


@pytest.mark.parametrize(
    ("name", "params", "fragment"),
    [
        ("lkh", {"runs": 10**5}, "would run for at least"),
        ("aco", {"evaluations": 10**7}, "would run for at least"),
        ("pso", {"evaluations": 10**7, "swarm_size": 10**6}, "would hold about"),
        ("ortools", {"solution_limit": 10**7}, "would run for at least"),
        ("nsga2", {"population": 20000, "evaluations": 10**7}, "would run for at least"),
    ],
)
def test_oversized_work_is_refused_before_solving(name, params, fragment, monkeypatch):
    solver = planner_class(name)(**params)
    instance = PickInstance(np.random.default_rng(0).random((400, 3)), home=np.zeros(3))
    monkeypatch.setattr(type(solver), "solve_cycle", _must_not_run)
    with pytest.raises(budget.WorkTooLarge, match=fragment) as caught:
        solver.solve(instance, seed=0)
    assert f"planner '{name}'" in str(caught.value) and "401 nodes" in str(caught.value)


def _must_not_run(*args, **kwargs):
    raise AssertionError("the planner ran although its work is over budget")


def test_the_check_is_the_stops_not_only_the_parameters():
    # The same parameters fit a small stop and are refused on a large one.
    solver = planner_class("lkh")(runs=50000)
    assert solver.work(21).seconds < budget.TIME_BUDGET_S
    large = PickInstance(np.random.default_rng(0).random((200, 3)), home=np.zeros(3))
    with pytest.raises(budget.WorkTooLarge, match="on 201 nodes"):
        solver.solve(large, seed=0)


def test_nsga2_population_is_bounded_by_the_memory_budget():
    from safpick.planner.nsga import MAX_POPULATION

    assert 18.0 * MAX_POPULATION**2 <= budget.MEMORY_BUDGET_BYTES < 18.0 * (MAX_POPULATION + 1) ** 2
    with pytest.raises(ValueError, match=f"population must lie in 4..{MAX_POPULATION}"):
        planner_class("nsga2")(population=MAX_POPULATION + 1, evaluations=10**6)


def test_sampling_runs_in_batches_and_keeps_the_best_of_all(monkeypatch):
    """Samples go through the network SAMPLE_BATCH at a time (memory bounded), every one is
    considered, and up to one batch the draws are those of a single batch."""
    from safpick.planner.learned import planner as infer  # where every learned planner reads it

    instance = PickInstance(np.random.default_rng(2).random((12, 3)), home=np.zeros(3))
    whole = planner.get("ptrnet", decode="sample", samples=6)
    sizes = []
    forward = type(whole.actor).forward

    def counted(actor, points, **kwargs):
        sizes.append(len(points))
        return forward(actor, points, **kwargs)

    monkeypatch.setattr(type(whole.actor), "forward", counted)
    one = whole.solve(instance, seed=4)
    monkeypatch.setattr(infer, "SAMPLE_BATCH", 4)
    batched = planner.get("ptrnet", decode="sample", samples=6).solve(instance, seed=4)
    assert sizes == [6, 4, 2] and batched.evaluations == one.evaluations == 6
    # The two batches draw other tours than one batch does; the best of them is still a sample's.
    monkeypatch.setattr(infer, "SAMPLE_BATCH", 6)
    assert planner.get("ptrnet", decode="sample", samples=6).solve(instance, seed=4).cost == one.cost


def test_over_budget_is_the_users_mistake_not_a_planner_failure(capsys, tmp_path):
    from safpick.sim.cli import main

    assert main(["plan", "paper-43", "--planner", "ortools", "--param", "solution_limit=10000000"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("safpick: error: planner 'ortools': solution_limit = 10000000 on 43 nodes")
    assert "failed" not in err and "\n" not in err
    # A trial refuses it before any run, on its scenario's largest stop, and writes nothing.
    out = tmp_path / "t"
    assert main(["trial", "--planners", "lkh[runs=2000000]", "--n-seeds", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "(the largest stop of scenario 'field-yuhong1', first row)" in err and not out.exists()
