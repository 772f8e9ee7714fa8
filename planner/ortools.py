"""Google OR-Tools routing: one vehicle, guided local search, a solution limit.

OR-Tools needs integer arc costs; they are made like LKH's
(:func:`planner.lkh.integer_costs`: outliers capped, a power of ten bringing
the rest to about 1e7). The search stops after ``solution_limit`` solutions
rather than after a wall-clock time, so for a given limit the result does not
depend on machine load. OR-Tools' routing search is deterministic: the seed is
accepted for the common planner API and has no effect.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from safpick.planner.base import CycleAnswer, CyclePlanner
from safpick.planner.budget import Work
from safpick.planner.lkh import integer_costs
from safpick.planner.types import PickInstance, ProgressCallback


@dataclass(frozen=True)
class ORToolsParams:
    solution_limit: int = 1000
    """Solutions the search may find before it stops (guided local search keeps finding them)."""
    first_solution: str = "PATH_CHEAPEST_ARC"
    """An OR-Tools FirstSolutionStrategy name."""

    def __post_init__(self) -> None:
        if self.solution_limit < 1:
            raise ValueError(f"ortools: solution_limit must be >= 1, got {self.solution_limit!r}")
        from ortools.constraint_solver import routing_enums_pb2

        known = [k for k in routing_enums_pb2.FirstSolutionStrategy.Value.keys() if k != "UNSET"]
        if self.first_solution not in known:
            raise ValueError(
                f"ortools: unknown first_solution {self.first_solution!r} (known: {', '.join(known)})"
            )


def solve_ortools(matrix: NDArray[np.float64], solution_limit: int, first_solution: str) -> NDArray[np.int64]:
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    m = len(matrix)
    scaled = integer_costs(matrix)
    costs = scaled.tolist()
    manager = pywrapcp.RoutingIndexManager(m, 1, 0)
    routing = pywrapcp.RoutingModel(manager)

    # A matrix evaluator stays in C++; a Python callback would be called per arc look-up.
    transit = routing.RegisterTransitMatrix(costs)
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    search = pywrapcp.DefaultRoutingSearchParameters()
    search.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy, first_solution)
    search.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    search.solution_limit = solution_limit
    solution = routing.SolveWithParameters(search)
    if solution is None:
        raise RuntimeError("OR-Tools found no solution")
    order, index = [], routing.Start(0)
    while not routing.IsEnd(index):
        order.append(manager.IndexToNode(index))
        index = solution.Value(routing.NextVar(index))
    return np.array(order, dtype=np.int64)


class ORToolsPlanner(CyclePlanner):
    """OR-Tools routing with guided local search, stopped by a solution limit."""

    name = "ortools"
    Params = ORToolsParams

    def work(self, nodes: int) -> Work:
        # Measured 1.1-1.3e6 solutions x node^2 per second at 40 and 160 nodes (bench_budget).
        return Work(
            seconds=self.params.solution_limit * nodes**2 / 1.8e6,
            what=f"solution_limit = {self.params.solution_limit}",
        )

    def solve_cycle(
        self, instance: PickInstance, rng: np.random.Generator, callback: ProgressCallback | None
    ) -> CycleAnswer:
        cycle = solve_ortools(instance.cycle_matrix, self.params.solution_limit, self.params.first_solution)
        return CycleAnswer(cycle=cycle, evaluations=self.params.solution_limit)
