"""Ant colony optimisation: MAX-MIN Ant System (Stuetzle & Hoos 2000).

Construction: every ant starts at node 0 and moves to an unvisited node j
with probability proportional to ``tau_ij^alpha * eta_ij^beta``, where
``eta_ij = 1 / c_ij`` (zero costs, such as the free return of an open path,
get the largest finite heuristic). All ants of an iteration are built together
as numpy arrays.

Pheromone update: evaporation ``tau <- (1 - rho) tau`` everywhere, then one ant
deposits ``1 / L`` on its edges: the iteration-best ant, and the best-so-far
ant every ``global_best_every`` iterations, the mixed schedule Stuetzle & Hoos
recommend over the best-so-far ant alone. Trails are kept in
``[tau_min, tau_max]`` with ``tau_max = 1 / (rho L_best)`` and
``tau_min = tau_max (1 - p^(1/n)) / ((n/2 - 1) p^(1/n))``, ``p = p_best``;
they start at ``tau_max``. On stagnation (no improvement for
``restart_after`` iterations) trails are reset to ``tau_max``.

Parameters are those of Stuetzle & Hoos for the TSP without local search:
alpha = 1, beta = 2, rho = 0.02, m = number of nodes ants, p_best = 0.05.
For symmetric costs deposits go both ways. Two simplifications of their
scheme, stated: the best-so-far ant deposits on a fixed period rather than an
increasing schedule, and the restart fires on stagnation of the best cost
alone, without their branching-factor test.

Budget: ``evaluations`` complete tours (ants x iterations), never exceeded
except that one iteration always runs. ``polish`` applies 2-opt to the best
tour at the end (off by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from safpick.planner.base import BestSoFar, CycleAnswer, CyclePlanner
from safpick.planner.budget import Work
from safpick.planner.local_search import two_opt
from safpick.planner.pso import DEFAULT_EVALUATIONS, batch_costs
from safpick.planner.types import PickInstance, ProgressCallback, cycle_cost


@dataclass(frozen=True)
class ACOParams:
    evaluations: int = DEFAULT_EVALUATIONS
    ants: int | None = None
    """Ants per iteration; None means one per node."""
    alpha: float = 1.0
    beta: float = 2.0
    rho: float = 0.02
    p_best: float = 0.05
    global_best_every: int = 10
    restart_after: int = 250
    polish: bool = False

    def __post_init__(self) -> None:
        for key in ("alpha", "beta"):
            value = getattr(self, key)
            if not 0 <= value <= 10:  # MMAS uses 1 and 2-5; beyond 10 the weights underflow to 0
                raise ValueError(f"aco: {key} must lie in [0, 10], got {value!r}")
        for key in ("global_best_every", "restart_after"):
            if getattr(self, key) < 1:
                raise ValueError(f"aco: {key} must be >= 1, got {getattr(self, key)!r}")
        if self.ants is not None and self.ants < 1:
            raise ValueError(f"aco: ants must be >= 1, got {self.ants!r}")
        if not 0 < self.rho < 1:
            raise ValueError(f"aco: rho must lie in (0, 1), got {self.rho!r}")
        if not 0 < self.p_best < 1:
            raise ValueError(f"aco: p_best must lie in (0, 1), got {self.p_best!r}")
        if self.evaluations < 1:
            raise ValueError(f"aco: evaluations must be >= 1, got {self.evaluations!r}")


def construct_tours(weights: NDArray[np.float64], ants: int, rng: np.random.Generator) -> NDArray[np.int64]:
    """``ants`` cycles from node 0, each step drawn in proportion to ``weights[current]``."""
    m = len(weights)
    tours = np.zeros((ants, m), dtype=np.int64)
    allowed = np.ones((ants, m), dtype=bool)
    allowed[:, 0] = False
    current = np.zeros(ants, dtype=np.int64)
    rows = np.arange(ants)
    for step in range(1, m):
        w = weights[current] * allowed
        cumulative = np.cumsum(w, axis=1)
        total = cumulative[:, -1]
        draw = rng.random(ants) * total
        nxt = np.argmax(cumulative > draw[:, None], axis=1)
        # If every allowed weight underflowed to zero, take the first allowed node.
        stuck = total <= 0
        if np.any(stuck):
            nxt[stuck] = np.argmax(allowed[stuck], axis=1)
        tours[:, step] = nxt
        allowed[rows, nxt] = False
        current = nxt
    return tours


class ACOPlanner(CyclePlanner):
    """MAX-MIN Ant System."""

    name = "aco"
    Params = ACOParams

    def work(self, nodes: int) -> Work:
        # Measured 0.8-2.2e8 ant steps x candidate nodes per second at 40-400 nodes (bench_budget).
        ants = self.params.ants or nodes
        return Work(
            seconds=self.params.evaluations * nodes**2 / 2.5e8,
            bytes=32.0 * nodes**2 + 24.0 * ants * nodes,
            what=f"evaluations = {self.params.evaluations}, ants = {ants}",
        )

    def solve_cycle(
        self, instance: PickInstance, rng: np.random.Generator, callback: ProgressCallback | None
    ) -> CycleAnswer:
        p = self.params
        matrix = instance.cycle_matrix
        m = len(matrix)
        ants = p.ants or m
        positive = matrix[matrix > 0]
        floor = 1e-6 * (float(positive.mean()) if positive.size else 1.0)
        eta = 1.0 / np.maximum(matrix, floor)
        np.fill_diagonal(eta, 0.0)
        heuristic = eta**p.beta
        root = p.p_best ** (1.0 / m)
        avg = max(m / 2.0, 1.5)
        tracker = BestSoFar(callback)
        tau_max = tau_min = None
        tau = None
        evaluations = iteration = stale = 0
        while evaluations + ants <= max(p.evaluations, ants):
            iteration += 1
            if tau is None:
                # First iteration: pure heuristic construction to set tau_max.
                weights = heuristic
            else:
                weights = tau**p.alpha * heuristic
            tours = construct_tours(weights, ants, rng)
            costs = batch_costs(matrix, tours)
            evaluations += ants
            best = int(np.argmin(costs))
            before = tracker.cost
            tracker.offer(tours[best], float(costs[best]), iteration, evaluations)
            stale = 0 if tracker.cost < before else stale + 1
            tau_max = 1.0 / (p.rho * max(tracker.cost, floor))
            tau_min = tau_max * (1.0 - root) / ((avg - 1.0) * root)
            if tau is None or stale >= p.restart_after:
                tau = np.full((m, m), tau_max)
                stale = 0
            tau *= 1.0 - p.rho
            if iteration % p.global_best_every == 0:
                deposit_tour, deposit_cost = tracker.cycle, tracker.cost
            else:
                deposit_tour, deposit_cost = tours[best], float(costs[best])
            a, b = deposit_tour, np.roll(deposit_tour, -1)
            amount = 1.0 / max(deposit_cost, floor)
            tau[a, b] += amount
            if instance.is_symmetric:
                tau[b, a] += amount
            np.clip(tau, tau_min, tau_max, out=tau)
            if evaluations >= p.evaluations:
                break
        cycle = tracker.cycle
        if p.polish:
            cycle, _ = two_opt(matrix, cycle)
        return CycleAnswer(
            cycle=cycle,
            evaluations=evaluations,
            iterations=iteration,
            extra={"unpolished_cost": tracker.cost, "final_cost": cycle_cost(matrix, cycle)},
        )
