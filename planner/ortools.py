"""Google OR-Tools routing: one vehicle, guided local search, a solution limit.

OR-Tools needs integer arc costs; they are scaled like LKH's (a power of ten
bringing the largest to about 1e7). The search stops after ``solution_limit``
solutions rather than after a wall-clock time, so for a given seed and limit
the result does not depend on machine load. OR-Tools' routing search is itself
deterministic; the seed only breaks ties in the first solution by permuting
node indices before the model is built (seed 0 keeps them as they are).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.base import CycleAnswer, CyclePlanner
from planner.lkh import integer_scale
from planner.types import PickInstance, ProgressCallback


@dataclass(frozen=True)
class ORToolsParams:
    solution_limit: int = 1000
    """Solutions the search may find before it stops (guided local search keeps finding them)."""
    first_solution: str = "PATH_CHEAPEST_ARC"
    """An OR-Tools FirstSolutionStrategy name."""

    def __post_init__(self) -> None:
        if self.solution_limit < 1:
            raise ValueError(f"ortools: solution_limit must be >= 1, got {self.solution_limit!r}")


def solve_ortools(
    matrix: NDArray[np.float64], solution_limit: int, first_solution: str, permutation: NDArray[np.int64]
) -> NDArray[np.int64]:
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    m = len(matrix)
    # Node k of the model is original node permutation[k]; node 0 stays the depot.
    scaled = np.rint(matrix * integer_scale(matrix)).astype(np.int64)[np.ix_(permutation, permutation)]
    costs = scaled.tolist()
    manager = pywrapcp.RoutingIndexManager(m, 1, 0)
    routing = pywrapcp.RoutingModel(manager)

    # A matrix evaluator stays in C++; a Python callback would be called per arc look-up.
    transit = routing.RegisterTransitMatrix(costs)
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    search = pywrapcp.DefaultRoutingSearchParameters()
    try:
        search.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy, first_solution)
    except AttributeError:
        raise ValueError(f"ortools: unknown first_solution strategy {first_solution!r}") from None
    search.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    search.solution_limit = solution_limit
    solution = routing.SolveWithParameters(search)
    if solution is None:
        raise RuntimeError("OR-Tools found no solution")
    order, index = [], routing.Start(0)
    while not routing.IsEnd(index):
        order.append(manager.IndexToNode(index))
        index = solution.Value(routing.NextVar(index))
    return permutation[np.array(order, dtype=np.int64)]


class ORToolsPlanner(CyclePlanner):
    """OR-Tools routing with guided local search, stopped by a solution limit."""

    name = "ortools"
    Params = ORToolsParams

    def solve_cycle(
        self, instance: PickInstance, rng: np.random.Generator, callback: ProgressCallback | None
    ) -> CycleAnswer:
        m = len(instance.cycle_matrix)
        permutation = np.arange(m)
        if rng is not None:
            seed_perm = rng.permutation(m - 1) + 1
            permutation = np.concatenate([[0], seed_perm])
        cycle = solve_ortools(
            instance.cycle_matrix, self.params.solution_limit, self.params.first_solution, permutation
        )
        return CycleAnswer(cycle=cycle, evaluations=self.params.solution_limit)
