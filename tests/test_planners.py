"""Every registered planner: valid permutations, honest costs, determinism; exact = brute force."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from safpick import planner
from safpick.planner.local_search import local_search, or_opt, two_opt, two_opt_deltas
from safpick.planner.types import PickInstance, cycle_cost

DATA = Path(__file__).parent / "data"


def random_instance(n: int, seed: int, **kwargs) -> PickInstance:
    rng = np.random.default_rng(seed)
    return PickInstance(rng.random((n, 3)), **kwargs)


def asymmetric_instance(n: int, seed: int, home: bool = False, closed: bool = True) -> PickInstance:
    rng = np.random.default_rng(seed)
    points = rng.random((n, 3))
    size = n + int(home)
    nodes = np.vstack([[0.5, 0.5, 2.0], points]) if home else points
    base = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    # Travelling up costs more than down, as for an arm lifting against gravity.
    climb = np.maximum(nodes[None, :, 2] - nodes[:, None, 2], 0.0)
    matrix = base + 0.5 * climb + 0.05 * rng.random((size, size))
    np.fill_diagonal(matrix, 0.0)
    return PickInstance(
        points, home=nodes[0] if home else None, closed=closed, objective="matrix", cost_matrix=matrix
    )


@pytest.mark.parametrize("name", planner.available())
@pytest.mark.parametrize("n", [1, 2, 3, 8, 25, 50])
def test_planner_returns_honest_deterministic_permutations(name, n):
    instance = random_instance(n, seed=100 + n)
    first = planner.get(name).solve(instance, seed=3)
    assert sorted(first.tour.tolist()) == list(range(n))
    assert first.cost == pytest.approx(instance.cost(first.tour), rel=1e-12, abs=1e-12)
    again = planner.get(name).solve(instance, seed=3)
    assert again.tour == first.tour
    assert first.planner == name and first.planning_time_s >= 0


@pytest.mark.parametrize("name", planner.available())
def test_planner_handles_home_open_paths_and_asymmetric_costs(name):
    for instance in (
        random_instance(12, seed=1, home=[0.5, 0.5, 1.5], closed=True),
        random_instance(12, seed=2, home=[0.5, 0.5, 1.5], closed=False),
        random_instance(12, seed=3, closed=False),
        asymmetric_instance(12, seed=4, home=True, closed=True),
    ):
        result = planner.get(name).solve(instance, seed=0)
        assert sorted(result.tour.tolist()) == list(range(12))
        assert result.cost == pytest.approx(instance.cost(result.tour), rel=1e-12)


def brute_force(instance: PickInstance) -> float:
    """Independent of the cycle reduction: enumerate point orders with the instance's own rules."""
    best = np.inf
    for order in itertools.permutations(range(instance.n)):
        best = min(best, instance.cost(np.array(order)))
    return best


def test_instance_cost_follows_its_definition():
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]], dtype=float)
    home = np.array([0, 0, 1.0])
    order = np.array([0, 1, 2])
    assert PickInstance(points).cost(order) == pytest.approx(1 + 1 + np.sqrt(2))
    assert PickInstance(points, objective="squared").cost(order) == pytest.approx(1 + 1 + 2)
    # home -> 0 -> 1 -> 2 -> home, and the open version stops at 2.
    closed = PickInstance(points, home=home).cost(order)
    assert closed == pytest.approx(1 + 1 + 1 + np.sqrt(3))
    assert PickInstance(points, home=home, closed=False).cost(order) == pytest.approx(3)
    # Open, no home: a path with free ends.
    assert PickInstance(points, closed=False).cost(order) == pytest.approx(2)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("n", [4, 6, 8])
@pytest.mark.parametrize("kind", ["euclidean", "squared", "asymmetric", "open-home", "open-free"])
def test_exact_equals_brute_force(kind, n, seed):
    if kind == "asymmetric":
        instance = asymmetric_instance(n, seed)
    elif kind == "open-home":
        instance = random_instance(n, seed, home=[0.5, 0.5, 1.2], closed=False)
    elif kind == "open-free":
        instance = random_instance(n, seed, closed=False)
    else:
        instance = random_instance(n, seed, objective=kind)
    result = planner.get("exact").solve(instance)
    assert result.optimal
    assert result.cost == pytest.approx(brute_force(instance), rel=1e-9)
    assert result.lower_bound <= result.cost * (1 + 1e-9)


@pytest.mark.parametrize("scale", [1e-9, 1e-5, 1.0, 1e6])
def test_exact_is_right_at_any_cost_scale(scale):
    # HiGHS's absolute gap would stop early on tiny costs without normalisation.
    for seed in range(3):
        points = np.random.default_rng(seed).random((8, 3)) * scale
        for instance in (PickInstance(points), PickInstance(points, closed=False)):
            result = planner.get("exact").solve(instance)
            truth = brute_force(instance)
            assert result.optimal
            assert result.cost == pytest.approx(truth, rel=1e-9)
            assert result.lower_bound <= truth * (1 + 1e-9)


@pytest.mark.parametrize("name", ["lkh", "ortools"])
def test_integer_solvers_survive_one_huge_cost(name):
    # A single big-M entry must not round every ordinary cost away.
    worse = []
    for seed in range(5):
        rng = np.random.default_rng(seed)
        points = rng.random((15, 3))
        matrix = np.linalg.norm(points[:, None] - points[None], axis=-1)
        matrix[3, 7] = matrix[7, 3] = 1e6
        instance = PickInstance(points, objective="matrix", cost_matrix=matrix)
        best = planner.get("exact").solve(instance).cost
        worse.append(planner.get(name).solve(instance, seed=0).cost / best - 1)
    assert max(worse) < 1e-6


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("aco", {"global_best_every": 0}, "global_best_every must be >= 1"),
        ("aco", {"alpha": float("nan")}, "alpha must be finite"),
        ("pso", {"inertia": float("nan")}, "inertia must be finite"),
        ("pso", {"max_speed": float("inf")}, "max_speed must be finite"),
        ("ortools", {"first_solution": "FOO"}, "unknown first_solution 'FOO'"),
        ("exact", {"time_limit": -1.0}, "time_limit must be positive"),
    ],
)
def test_bad_planner_parameters_are_refused_when_built(name, params, message):
    with pytest.raises(ValueError, match=message):
        planner.get(name, **params)


@pytest.mark.parametrize("n", ["25", "31", "43"])
def test_exact_agrees_with_lkh_on_the_paper_instances(n):
    points = np.array(json.loads((DATA / "paper_instances.json").read_text())["instances"][n])
    instance = PickInstance(points)
    exact = planner.get("exact").solve(instance)
    lkh = planner.get("lkh").solve(instance, seed=0)
    assert exact.optimal
    assert lkh.cost == pytest.approx(exact.cost, rel=1e-9)
    # The optimum is below what the paper reports for its own model (Table 7/8).
    reported = {"25": 5.826, "31": 6.356, "43": 10.784}[n]
    assert exact.cost < reported


@pytest.mark.parametrize("asymmetric", [False, True])
def test_two_opt_deltas_are_exact(asymmetric):
    instance = asymmetric_instance(15, 5) if asymmetric else random_instance(15, 5)
    matrix = instance.cycle_matrix
    cycle = np.random.default_rng(0).permutation(15)
    cycle = np.roll(cycle, -int(np.flatnonzero(cycle == 0)[0]))
    delta = two_opt_deltas(matrix, cycle)
    base = cycle_cost(matrix, cycle)
    for i, j in zip(*np.nonzero(np.isfinite(delta)), strict=True):
        moved = cycle.copy()
        moved[i + 1 : j + 1] = moved[i + 1 : j + 1][::-1]
        assert cycle_cost(matrix, moved) - base == pytest.approx(delta[i, j], abs=1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_local_search_never_makes_a_tour_worse(seed):
    rng = np.random.default_rng(seed)
    instance = asymmetric_instance(30, seed) if seed % 2 else random_instance(30, seed)
    matrix = instance.cycle_matrix
    start = np.concatenate([[0], rng.permutation(np.arange(1, 30))])
    before = cycle_cost(matrix, start)
    for step in (two_opt, or_opt, local_search):
        improved, moves = step(matrix, start)
        assert sorted(improved.tolist()) == list(range(30)) and improved[0] == 0
        assert cycle_cost(matrix, improved) <= before + 1e-12
        if moves:
            assert cycle_cost(matrix, improved) < before
    # A local optimum stays put.
    optimum, _ = local_search(matrix, start)
    again, moves = local_search(matrix, optimum)
    assert moves == 0 and np.array_equal(again, optimum)


@pytest.mark.parametrize("name", ["pso", "aco", "nsga2"])
def test_polish_flag_never_hurts_and_is_off_by_default(name):
    instance = random_instance(25, seed=9)
    plain = planner.get(name, evaluations=2000).solve(instance, seed=1)
    polished = planner.get(name, evaluations=2000, polish=True).solve(instance, seed=1)
    assert plain.params["polish"] is False
    assert polished.cost <= plain.cost + 1e-12


def test_nsga_reports_a_pareto_front():
    instance = random_instance(20, seed=4)
    result = planner.get("nsga2", evaluations=3000).solve(instance, seed=0)
    front = result.extra["front"]
    assert front[0]["cost"] == pytest.approx(result.cost)
    costs = [f["cost"] for f in front]
    longest = [f["longest_move"] for f in front]
    assert costs == sorted(costs)
    # Along a 2-objective front sorted by cost, the longest move falls.
    assert all(b <= a + 1e-12 for a, b in itertools.pairwise(longest))
    for f in front:
        assert instance.cost(np.array(f["tour"])) == pytest.approx(f["cost"])
        assert instance.longest_move(np.array(f["tour"])) == pytest.approx(f["longest_move"])


class Recorder:
    def __init__(self) -> None:
        self.best: list[float] = []

    def on_progress(self, iteration: int, evaluations: int, best_cost: float) -> None:
        self.best.append(best_cost)


@pytest.mark.parametrize("name", ["pso", "aco", "nsga2", "exact"])
def test_progress_callback_sees_a_falling_best(name):
    recorder = Recorder()
    result = planner.get(name).solve(random_instance(15, seed=2), seed=0, callback=recorder)
    assert len(recorder.best) >= 2
    if name != "nsga2":  # NSGA-II reports its population's best, which is elitist too
        assert all(b <= a + 1e-12 for a, b in zip(recorder.best, recorder.best[1:], strict=False))
    assert recorder.best[-1] == pytest.approx(result.cost)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"points": np.zeros((0, 3))}, "empty"),
        ({"points": [[0, 0, 0], [np.nan, 0, 0]]}, "NaN or inf at rows \\[1\\]"),
        ({"points": np.zeros((3, 2))}, "shape \\(N, 3\\)"),
        ({"points": [[0, 0, 0], [1, 0, 0]], "home": [1, 0, 0]}, "home coincides with point 1"),
        ({"points": [[0, 0, 0], [1, 0, 0]], "objective": "manhattan"}, "objective must be one of"),
        ({"points": [[0, 0, 0], [1, 0, 0]], "objective": "matrix"}, "cost_matrix is required"),
        (
            {"points": [[0, 0, 0], [1, 0, 0]], "objective": "matrix", "cost_matrix": np.zeros((2, 3))},
            "must be square of size 2",
        ),
        (
            {"points": [[0, 0, 0], [1, 0, 0]], "objective": "matrix", "cost_matrix": [[0, -1], [1, 0]]},
            "non-negative, got -1.0 at \\[0, 1\\]",
        ),
        (
            {"points": [[0, 0, 0], [1, 0, 0]], "objective": "matrix", "cost_matrix": [[0, np.inf], [1, 0]]},
            "NaN or inf",
        ),
    ],
)
def test_bad_instances_are_refused_clearly(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PickInstance(**kwargs)


def test_unknown_planner_and_parameter_list_what_is_known():
    with pytest.raises(ValueError, match=r"unknown planner 'tabu' \(known: .*lkh"):
        planner.get("tabu")
    with pytest.raises(ValueError, match=r"no parameter 'iterations' \(known: .*evaluations"):
        planner.get("aco", iterations=3)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        planner.get("lkh").solve(random_instance(5, 0), seed=-1)


def _clustered_instance(n: int, seed: int) -> PickInstance:
    """Heads in tight clusters, as on a plant: the first relaxation breaks into subtours."""
    rng = np.random.default_rng(seed)
    centres = rng.random((max(2, n // 8), 3))
    points = centres[rng.integers(0, len(centres), n)] + 0.02 * rng.standard_normal((n, 3))
    return PickInstance(points)


@pytest.mark.parametrize("asymmetric", [False, True])
def test_exact_stopped_early_returns_no_worse_than_lkh_and_a_valid_bound(asymmetric):
    instance = asymmetric_instance(30, 3) if asymmetric else _clustered_instance(40, 3)
    optimum = planner.get("exact").solve(instance)
    assert optimum.optimal
    lkh = planner.get("lkh").solve(instance, seed=5)
    stopped = planner.get("exact", max_rounds=1).solve(instance, seed=5)  # a budget of one cut round
    assert not stopped.optimal and stopped.extra["stopped"] == "max_rounds"
    assert stopped.cost <= lkh.cost + 1e-12
    assert stopped.lower_bound is not None
    assert stopped.lower_bound <= optimum.cost * (1 + 1e-9)
    assert stopped.lower_bound <= stopped.cost
    # A limit that strikes before any cut round: LKH's tour, and the degree relaxation's bound.
    timed_out = planner.get("exact", time_limit=1e-6).solve(instance, seed=5)
    assert not timed_out.optimal and timed_out.extra["stopped"] == "time_limit"
    assert timed_out.cost <= lkh.cost + 1e-12
    assert timed_out.lower_bound is not None and 0 < timed_out.lower_bound <= stopped.lower_bound + 1e-9


def test_lkh_budget_caps_trials_on_large_instances_only_and_stays_deterministic():
    from safpick.planner.lkh import TRIAL_BUDGET, trials_per_run

    assert trials_per_run(TRIAL_BUDGET, None) is None  # LKH's own default: a trial per node
    assert trials_per_run(TRIAL_BUDGET + 1, None) == TRIAL_BUDGET
    assert trials_per_run(5000, 7) == 7  # an explicit count is the user's
    instance = _clustered_instance(TRIAL_BUDGET + 60, 11)
    first = planner.get("lkh").solve(instance, seed=3)
    again = planner.get("lkh").solve(instance, seed=3)
    np.testing.assert_array_equal(first.tour.order, again.tour.order)
    assert first.cost == again.cost
    # The budget is a count, not a clock: the same as asking for it explicitly, trial for trial.
    explicit = planner.get("lkh", max_trials=TRIAL_BUDGET).solve(instance, seed=3)
    np.testing.assert_array_equal(first.tour.order, explicit.tour.order)


@pytest.mark.parametrize("nodes", [4, 5, 6, 7, 8])
def test_nsga2_enumerates_a_space_its_budget_covers_and_its_front_is_exact(nodes):
    """Up to 8 cycle nodes (7! = 5040 tours <= the default 20 000 evaluations) every tour is tried:
    the best is the proven optimum and the front holds exactly the non-dominated tours. On 6 nodes
    pymoo's search once retried for minutes to fill 100 distinct members out of 120."""
    import itertools
    import math

    instance = random_instance(nodes, seed=nodes)
    result = planner.get("nsga2").solve(instance, seed=0)
    assert result.evaluations == math.factorial(len(instance.cycle_matrix) - 1)
    assert result.cost == pytest.approx(planner.get("exact").solve(instance).cost, rel=1e-12)
    matrix = instance.cycle_matrix
    every = []
    for rest in itertools.permutations(range(1, len(matrix))):
        cycle = (0, *rest)
        edges = [matrix[a, b] for a, b in zip(cycle, (*cycle[1:], 0), strict=True)]
        every.append((sum(edges), max(edges)))
    front = [(f["cost"], f["longest_move"]) for f in result.extra["front"]]
    tol = 1e-12  # the test sums each tour in another order than the planner
    for cost, longest in front:  # nothing beats a front member in one objective and ties the other
        assert not any(
            (c < cost - tol and m <= longest + tol) or (c <= cost + tol and m < longest - tol)
            for c, m in every
        )
    assert all(any(cost <= c + tol and longest <= m + tol for cost, longest in front) for c, m in every)
