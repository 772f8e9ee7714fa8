"""NSGA-II on permutations (Deb et al. 2002), with pymoo.

Objectives, both minimised:

1. the tour cost under the instance's objective (length, squared length or time);
2. the **longest single move** of the tour: in a picking cell the longest
   transfer sets the worst-case swing of the arm through the canopy, so a
   sequence of short hops is preferred among tours of equal length.

Encoding and operators: a permutation of the nodes after the depot
(pymoo's ``PermutationRandomSampling``), order crossover (OX, Davis 1985;
``OrderCrossover``) and inversion mutation (``InversionMutation``, which reverses
a random slice: a random 2-opt move), binary tournament on rank and crowding,
duplicates eliminated. Population 100, the NSGA-II paper's setting for its test
problems; pymoo's defaults for these operators apply every crossover and
every mutation (probability 1 each).

The result is the length-best member of the final non-dominated front; the
whole front (cost, longest move, tour) is returned in ``extra["front"]``.

Budget: ``evaluations`` tours (pymoo's ``n_eval`` termination, checked after
each generation, so it can run over by up to one generation of offspring). Where
the budget covers every tour (at most 7 nodes after the depot at the default
budget), every tour is evaluated instead and the front is exact: a genetic search
there only wastes its budget on duplicates, and pymoo, asked for 100 distinct
members out of 120 (6 nodes in all), retried for minutes.
``polish`` applies 2-opt to the chosen tour (off by default). pymoo's
``minimize(seed=...)`` seeds its own generator, so a seed gives one result.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from safpick.planner.base import CycleAnswer, CyclePlanner
from safpick.planner.budget import MEMORY_BUDGET_BYTES, Work
from safpick.planner.local_search import two_opt
from safpick.planner.pso import DEFAULT_EVALUATIONS
from safpick.planner.types import PickInstance, ProgressCallback, cycle_cost

MAX_POPULATION = math.isqrt(MEMORY_BUDGET_BYTES // 18)
"""pymoo holds about 18 bytes per pair of population and offspring (work() below): beyond this the
population alone passes the memory budget, whatever the stop."""


@dataclass(frozen=True)
class NSGAParams:
    evaluations: int = DEFAULT_EVALUATIONS
    population: int = 100
    polish: bool = False

    def __post_init__(self) -> None:
        if not 4 <= self.population <= MAX_POPULATION:
            raise ValueError(f"nsga2: population must lie in 4..{MAX_POPULATION}, got {self.population!r}")
        if self.evaluations < self.population:
            raise ValueError(
                f"nsga2: evaluations ({self.evaluations}) must cover one population ({self.population})"
            )


def _objectives(matrix: NDArray[np.float64], orders: NDArray[np.int64]) -> NDArray[np.float64]:
    cycles = np.hstack([np.zeros((len(orders), 1), dtype=np.int64), orders + 1])
    edges = matrix[cycles, np.roll(cycles, -1, axis=1)]
    return np.column_stack([edges.sum(axis=1), edges.max(axis=1)])


class NSGAPlanner(CyclePlanner):
    """NSGA-II (pymoo) on tour cost and longest single move."""

    name = "nsga2"
    Params = NSGAParams

    def work(self, nodes: int) -> Work:
        p = self.params
        n_var = nodes - 1
        what = f"evaluations = {p.evaluations}, population = {p.population}"
        if math.factorial(n_var) <= p.evaluations:  # enumerated: every order held at once
            count = math.factorial(n_var)
            return Work(seconds=count * nodes / 4e6, bytes=32.0 * count * nodes, what=what)
        # pymoo's duplicate elimination compares the offspring with the population pairwise: about 18
        # bytes per pair held (1.18 GB resident at 8000), 7e8-1e9 pair-node comparisons per second, and
        # about 4 ms a generation besides (bench_budget).
        generations = p.evaluations / p.population
        return Work(
            seconds=p.evaluations * (p.population * nodes / 1.2e9 + nodes / 4e6) + 3e-3 * generations,
            bytes=18.0 * p.population**2,
            what=what,
        )

    def solve_cycle(
        self, instance: PickInstance, rng: np.random.Generator, callback: ProgressCallback | None
    ) -> CycleAnswer:
        p = self.params
        matrix = instance.cycle_matrix
        n_var = len(matrix) - 1
        if math.factorial(n_var) <= p.evaluations:
            orders = np.array(list(itertools.permutations(range(n_var))), dtype=np.int64).reshape(-1, n_var)
            return self._answer(instance, orders, _objectives(matrix, orders), len(orders), 1)

        from pymoo.algorithms.moo.nsga2 import NSGA2
        from pymoo.core.callback import Callback
        from pymoo.core.problem import Problem
        from pymoo.operators.crossover.ox import OrderCrossover
        from pymoo.operators.mutation.inversion import InversionMutation
        from pymoo.operators.sampling.rnd import PermutationRandomSampling
        from pymoo.optimize import minimize

        class Sequencing(Problem):
            def __init__(self) -> None:
                super().__init__(n_var=n_var, n_obj=2, xl=0, xu=n_var - 1, vtype=int)

            def _evaluate(self, x, out, *args, **kwargs):
                out["F"] = _objectives(matrix, np.asarray(x, dtype=np.int64))

        class Progress(Callback):
            def notify(self, algorithm):
                if callback is not None:
                    f = algorithm.pop.get("F")
                    callback.on_progress(algorithm.n_gen, algorithm.evaluator.n_eval, float(f[:, 0].min()))

        algorithm = NSGA2(
            pop_size=p.population,
            sampling=PermutationRandomSampling(),
            crossover=OrderCrossover(),
            mutation=InversionMutation(),
            eliminate_duplicates=True,
        )
        seed = int(rng.integers(0, 2**31 - 1))
        result = minimize(
            Sequencing(),
            algorithm,
            ("n_eval", p.evaluations),
            seed=seed,
            callback=Progress(),
            verbose=False,
        )
        front_x = np.atleast_2d(np.asarray(result.X, dtype=np.int64))
        front_f = np.atleast_2d(result.F)
        n_eval, n_gen = int(result.algorithm.evaluator.n_eval), int(result.algorithm.n_gen)
        return self._answer(instance, front_x, front_f, n_eval, n_gen)

    def _answer(
        self, instance: PickInstance, xs: NDArray[np.int64], fs: NDArray[np.float64], n_eval: int, n_gen: int
    ) -> CycleAnswer:
        """The length-best of the non-dominated members of ``xs`` (orders after the depot) and the
        front itself, length first."""
        matrix = instance.cycle_matrix
        by_cost = np.lexsort((fs[:, 1], fs[:, 0]))
        # Sorted by cost, a member is non-dominated when its longest move beats every cheaper one's.
        longest_before = np.minimum.accumulate(np.concatenate([[np.inf], fs[by_cost, 1]]))[:-1]
        keep = by_cost[fs[by_cost, 1] < longest_before]
        front_x, front_f = xs[keep], fs[keep]
        best = front_x[0]
        cycle = np.concatenate([[0], best + 1]).astype(np.int64)
        unpolished = cycle_cost(matrix, cycle)
        if self.params.polish:
            cycle, _ = two_opt(matrix, cycle)
        front = [
            {
                "cost": float(front_f[k, 0]),
                "longest_move": float(front_f[k, 1]),
                "tour": instance.tour_from_cycle(np.concatenate([[0], front_x[k] + 1])).tolist(),
            }
            for k in range(len(keep))
        ]
        return CycleAnswer(
            cycle=cycle,
            evaluations=n_eval,
            iterations=n_gen,
            extra={"front": front, "unpolished_cost": unpolished},
        )
