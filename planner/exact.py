"""Exact TSP by MILP with lazily added subtour-elimination cuts (scipy's HiGHS).

Symmetric matrices use one binary per undirected edge and degree-2 rows;
asymmetric ones one binary per arc, out- and in-degree 1, and the 2-cycle cuts
``x_ij + x_ji <= 1`` from the start. Each round solves the MILP, finds the
connected components of the chosen edges, and adds a Dantzig-Fulkerson-Johnson
cut ``sum_{i,j in S} x_ij <= |S| - 1`` for every component ``S`` that is not
the whole node set; it stops when the solution is one tour.

That tour is optimal: it is optimal for a relaxation of the TSP (only some
subtour cuts) and feasible for the TSP itself. The MILP's dual bound is
reported as ``lower_bound``; with ``mip_rel_gap = 0`` it equals the cost up to
HiGHS's feasibility tolerance, and ``optimal`` is claimed only if the two agree
to a relative 1e-6. Costs are normalised to a mean of 1 before the solve,
because HiGHS also stops at an absolute gap of 1e-6 that scipy cannot change.
A time limit (or the round limit), if it strikes first, ends the search with the
best tour known (LKH's or a polished nearest-neighbour tour, whichever is shorter),
the best lower bound proven so far, and no optimality claim.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from safpick.planner.base import CycleAnswer, CyclePlanner
from safpick.planner.construct import nearest_neighbour_cycle
from safpick.planner.lkh import solve_lkh
from safpick.planner.local_search import local_search
from safpick.planner.types import PickInstance, ProgressCallback, cycle_cost


@dataclass(frozen=True)
class ExactParams:
    time_limit: float | None = None
    """Wall-clock seconds for the whole search, the start tour (LKH's) included; None proves
    optimality however long it takes. A lower bound is returned either way (the degree LP's at least,
    solved after the limit if it struck before any cut round)."""
    max_rounds: int = 500
    """Cut rounds before giving up (each is one MILP solve)."""

    def __post_init__(self) -> None:
        if self.time_limit is not None and not self.time_limit > 0:
            raise ValueError(f"exact: time_limit must be positive, got {self.time_limit!r}")
        if self.max_rounds < 1:
            raise ValueError(f"exact: max_rounds must be >= 1, got {self.max_rounds!r}")


def _components(m: int, i: NDArray, j: NDArray) -> list[NDArray[np.int64]]:
    from scipy import sparse  # scipy's solver stack costs about 0.4 s to import: only when solving
    from scipy.sparse.csgraph import connected_components

    graph = sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(m, m))
    count, labels = connected_components(graph, directed=False)
    return [np.flatnonzero(labels == c) for c in range(count)]


def _cycle_from_edges(m: int, i: NDArray, j: NDArray, directed: bool) -> NDArray[np.int64]:
    if directed:
        succ = np.full(m, -1)
        succ[i] = j
        cycle = [0]
        while len(cycle) < m:
            cycle.append(int(succ[cycle[-1]]))
        return np.array(cycle, dtype=np.int64)
    neighbours = [[] for _ in range(m)]
    for a, b in zip(i.tolist(), j.tolist(), strict=True):
        neighbours[a].append(b)
        neighbours[b].append(a)
    cycle, prev = [0], -1
    while len(cycle) < m:
        step = next(n for n in neighbours[cycle[-1]] if n != prev)
        prev = cycle[-1]
        cycle.append(step)
    return np.array(cycle, dtype=np.int64)


def _start_tour(matrix: NDArray[np.float64], symmetric: bool, seed: int) -> tuple[NDArray[np.int64], float]:
    """The better of LKH's tour and a nearest-neighbour tour after local search, with its cost."""
    polished, _ = local_search(matrix, nearest_neighbour_cycle(matrix))
    tours = [polished]
    if len(matrix) >= 3:
        tours.append(solve_lkh(matrix, symmetric, seed, runs=1, max_trials=None))
    costs = [cycle_cost(matrix, t) for t in tours]
    best = int(np.argmin(costs))
    return tours[best], float(costs[best])


def solve_exact(
    matrix: NDArray[np.float64],
    symmetric: bool,
    time_limit: float | None = None,
    max_rounds: int = 500,
    callback: ProgressCallback | None = None,
    seed: int = 0,
) -> CycleAnswer:
    # HiGHS stops within an absolute gap of 1e-6 that scipy cannot change, so the
    # costs are normalised to a mean of 1 before solving and the bound scaled back.
    positive = matrix[matrix > 0]
    unit = float(positive.mean()) if positive.size else 1.0
    start = time.perf_counter()
    # The best tour known, to return if a limit strikes before the proof, found on the matrix as given
    # so that LKH's is the tour the lkh planner gives for the same seed.
    incumbent, incumbent_cost = _start_tour(matrix, symmetric, seed)
    remaining = None if time_limit is None else max(0.0, time_limit - (time.perf_counter() - start))
    answer = _solve_normalised(matrix / unit, symmetric, remaining, max_rounds, callback, incumbent_cost)
    if not answer.optimal:
        answer.cycle = incumbent
    if answer.lower_bound is not None:
        answer.lower_bound *= unit
        cost = cycle_cost(matrix, answer.cycle)
        # Claim optimality only when the bound proves it to a relative 1e-6, about
        # the accuracy of HiGHS's dual bound (its feasibility tolerances).
        answer.optimal = answer.optimal and cost - answer.lower_bound <= 1e-6 * max(cost, 1e-300)
    return answer


def _solve_normalised(
    matrix: NDArray[np.float64],
    symmetric: bool,
    time_limit: float | None,
    max_rounds: int,
    callback: ProgressCallback | None,
    known_cost: float,
) -> CycleAnswer:
    """The search on costs of mean 1 (``known_cost``: the caller's best tour's, in its own units, for
    progress); a tour only when it proves the optimum (else the caller keeps its best known), and a
    lower bound whenever one exists: the degree relaxation's when no cut round finished."""
    from scipy import sparse
    from scipy.optimize import Bounds, LinearConstraint, milp

    m = len(matrix)
    start = time.perf_counter()
    if symmetric:
        ei, ej = np.triu_indices(m, k=1)
    else:
        mask = ~np.eye(m, dtype=bool)
        ei, ej = np.nonzero(mask)
    n_var = len(ei)
    cost = matrix[ei, ej]
    # Degree rows: symmetric -> each node touches 2 edges; asymmetric -> 1 out, 1 in.
    var = np.arange(n_var)
    if symmetric:
        rows = sparse.coo_matrix(
            (np.ones(2 * n_var), (np.concatenate([ei, ej]), np.concatenate([var, var]))),
            shape=(m, n_var),
        ).tocsr()
        constraints = [LinearConstraint(rows, 2, 2)]
    else:
        out_rows = sparse.coo_matrix((np.ones(n_var), (ei, var)), shape=(m, n_var))
        in_rows = sparse.coo_matrix((np.ones(n_var), (ej, var)), shape=(m, n_var))
        constraints = [LinearConstraint(sparse.vstack([out_rows, in_rows]).tocsr(), 1, 1)]
        index = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(ei, ej, strict=True))}
        pairs = [(index[(a, b)], index[(b, a)]) for a in range(m) for b in range(a + 1, m)]
        if pairs:
            r = np.repeat(np.arange(len(pairs)), 2)
            c = np.array(pairs).reshape(-1)
            two = sparse.coo_matrix((np.ones(len(c)), (r, c)), shape=(len(pairs), n_var)).tocsr()
            constraints.append(LinearConstraint(two, -np.inf, 1))
    integrality = np.ones(n_var)
    bounds = Bounds(0, 1)
    lower = None
    rounds = 0
    cut_count = 0
    stopped = "max_rounds"
    while rounds < max_rounds:
        options = {"mip_rel_gap": 0.0, "disp": False}
        if time_limit is not None:
            remaining = time_limit - (time.perf_counter() - start)
            if remaining <= 0:
                stopped = "time_limit"
                break
            options["time_limit"] = remaining
        result = milp(cost, constraints=constraints, integrality=integrality, bounds=bounds, options=options)
        rounds += 1
        if result.status != 0 or result.x is None:
            # Out of time inside the solve (or HiGHS failed): its dual bound, if it has one, still
            # bounds this relaxation, so the TSP, from below.
            stopped = "time_limit" if result.status == 1 else f"solver status {result.status}"
            bound = getattr(result, "mip_dual_bound", None)
            if bound is not None and np.isfinite(bound):
                lower = float(bound) if lower is None else max(lower, float(bound))
            break
        lower = float(result.mip_dual_bound) if result.mip_dual_bound is not None else float(result.fun)
        chosen = np.flatnonzero(result.x > 0.5)
        parts = _components(m, ei[chosen], ej[chosen])
        if callback is not None:
            callback.on_progress(rounds, rounds, known_cost)
        if len(parts) == 1:
            cycle = _cycle_from_edges(m, ei[chosen], ej[chosen], directed=not symmetric)
            return CycleAnswer(
                cycle=cycle,
                iterations=rounds,
                evaluations=rounds,
                lower_bound=lower,
                optimal=True,
                extra={"cuts": cut_count},
            )
        rows, cols, upper = [], [], []
        for r, part in enumerate(parts):
            inside = np.isin(ei, part) & np.isin(ej, part)
            members = np.flatnonzero(inside)
            rows.append(np.full(len(members), r))
            cols.append(members)
            upper.append(len(part) - 1)
        cut = sparse.coo_matrix(
            (np.ones(sum(len(c) for c in cols)), (np.concatenate(rows), np.concatenate(cols))),
            shape=(len(parts), n_var),
        ).tocsr()
        constraints.append(LinearConstraint(cut, -np.inf, np.array(upper, dtype=float)))
        cut_count += len(parts)
    if lower is None:
        # Stopped before any bound: the degree relaxation as a linear programme (no time limit; an
        # LP of the same size solves in seconds at 700 nodes) still bounds every tour from below.
        relaxed = milp(cost, constraints=constraints[:2] if not symmetric else constraints[:1], bounds=bounds)
        lower = float(relaxed.fun) if relaxed.status == 0 else None
    return CycleAnswer(
        cycle=np.arange(m, dtype=np.int64),  # replaced by the caller's best known tour
        iterations=rounds,
        evaluations=rounds,
        lower_bound=lower,
        optimal=False,
        extra={"cuts": cut_count, "stopped": stopped},
    )


class ExactPlanner(CyclePlanner):
    """Proven optimum by MILP (HiGHS) with subtour-elimination cuts; symmetric or asymmetric."""

    name = "exact"
    Params = ExactParams

    def solve_cycle(
        self, instance: PickInstance, rng: np.random.Generator, callback: ProgressCallback | None
    ) -> CycleAnswer:
        return solve_exact(
            instance.cycle_matrix,
            instance.is_symmetric,
            time_limit=self.params.time_limit,
            max_rounds=self.params.max_rounds,
            callback=callback,
            seed=int(rng.integers(0, 2**31 - 2)),
        )
