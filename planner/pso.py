"""Particle swarm optimisation for permutations, random-key encoding.

Encoding (Bean 1994's random keys, as used for PSO on sequencing problems by
Tasgetiren et al. 2007): a particle is a real vector with one key per node
other than the depot; sorting the keys gives the visiting order, so every
position decodes to a valid tour and the standard continuous PSO applies
unchanged.

Update (Kennedy & Eberhart 1995, with the constriction coefficients of Clerc &
Kennedy 2002, chi = 0.7298 and c1 = c2 = 2.05 * chi = 1.4962, the defaults of
Standard PSO 2007/2011)::

    v <- w v + c1 r1 (p_best - x) + c2 r2 (g_best - x)
    x <- x + v

with r1, r2 uniform per dimension, global-best topology and speeds clamped to
+-``max_speed`` (a common guard against swarm explosion). Keys are left
unbounded: any real vector decodes to a tour, and clipping them to [0, 1]
piled a sixth of them onto the bounds, where ties are broken by node index
rather than by the search. Initial keys are uniform in [0, 1). Swarm size 40
(Standard PSO 2011's default for moderate dimensions).

Budget: ``evaluations`` complete tours (swarm size x iterations, the initial
swarm included), never exceeded. ``polish`` applies 2-opt to the best tour at the end (off by
default, so the baseline is judged on its own).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from safpick.planner.base import BestSoFar, CycleAnswer, CyclePlanner
from safpick.planner.budget import Work
from safpick.planner.local_search import two_opt
from safpick.planner.types import PickInstance, ProgressCallback, cycle_cost

DEFAULT_EVALUATIONS = 20_000
"""Equal default budget of the paper's three baselines (PSO, ACO, NSGA-II), in tour evaluations."""


@dataclass(frozen=True)
class PSOParams:
    evaluations: int = DEFAULT_EVALUATIONS
    swarm_size: int = 40
    inertia: float = 0.7298
    cognitive: float = 1.4962
    social: float = 1.4962
    max_speed: float = 0.5
    polish: bool = False

    def __post_init__(self) -> None:
        for key in ("inertia", "cognitive", "social", "max_speed"):
            value = getattr(self, key)
            if not math.isfinite(value):
                raise ValueError(f"pso: {key} must be finite, got {value!r}")
        if self.swarm_size < 2:
            raise ValueError(f"pso: swarm_size must be >= 2, got {self.swarm_size!r}")
        if self.evaluations < self.swarm_size:
            raise ValueError(
                f"pso: evaluations ({self.evaluations}) must cover at least one swarm ({self.swarm_size})"
            )
        if not self.max_speed > 0:
            raise ValueError(f"pso: max_speed must be positive, got {self.max_speed!r}")


def decode(keys: NDArray[np.float64]) -> NDArray[np.int64]:
    """Cycles ``(P, M)`` from keys ``(P, M - 1)``: depot first, then nodes by rising key."""
    order = np.argsort(keys, axis=1, kind="stable") + 1
    return np.hstack([np.zeros((len(keys), 1), dtype=np.int64), order])


def batch_costs(matrix: NDArray[np.float64], cycles: NDArray[np.int64]) -> NDArray[np.float64]:
    return matrix[cycles, np.roll(cycles, -1, axis=1)].sum(axis=1)


class PSOPlanner(CyclePlanner):
    """Random-key particle swarm (constriction PSO, global best)."""

    name = "pso"
    Params = PSOParams

    def work(self, nodes: int) -> Work:
        # Measured 1.2-2.2e7 particle keys decoded per second at 40-400 nodes, 72 bytes held a key
        # (bench_budget).
        p = self.params
        return Work(
            seconds=p.evaluations * nodes / 2.5e7,
            bytes=80.0 * p.swarm_size * nodes,
            what=f"evaluations = {p.evaluations}, swarm_size = {p.swarm_size}",
        )

    def solve_cycle(
        self, instance: PickInstance, rng: np.random.Generator, callback: ProgressCallback | None
    ) -> CycleAnswer:
        p = self.params
        matrix = instance.cycle_matrix
        dims = len(matrix) - 1
        x = rng.random((p.swarm_size, dims))
        v = rng.uniform(-p.max_speed, p.max_speed, (p.swarm_size, dims))
        cost = batch_costs(matrix, decode(x))
        best_x, best_cost = x.copy(), cost.copy()
        tracker = BestSoFar(callback)
        g = int(np.argmin(best_cost))
        evaluations, iteration = p.swarm_size, 0
        tracker.offer(decode(best_x[g : g + 1])[0], float(best_cost[g]), iteration, evaluations)
        while evaluations + p.swarm_size <= p.evaluations:
            iteration += 1
            r1 = rng.random(x.shape)
            r2 = rng.random(x.shape)
            v = p.inertia * v + p.cognitive * r1 * (best_x - x) + p.social * r2 * (best_x[g] - x)
            np.clip(v, -p.max_speed, p.max_speed, out=v)
            x = x + v
            cost = batch_costs(matrix, decode(x))
            evaluations += p.swarm_size
            improved = cost < best_cost
            best_x[improved], best_cost[improved] = x[improved], cost[improved]
            g = int(np.argmin(best_cost))
            tracker.offer(decode(best_x[g : g + 1])[0], float(best_cost[g]), iteration, evaluations)
        cycle = tracker.cycle
        if p.polish:
            cycle, _ = two_opt(matrix, cycle)
        return CycleAnswer(
            cycle=cycle,
            evaluations=evaluations,
            iterations=iteration,
            extra={"unpolished_cost": tracker.cost, "final_cost": cycle_cost(matrix, cycle)},
        )
