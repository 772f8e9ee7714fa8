"""LKH-3 (Helsgaun's Lin-Kernighan-Helsgaun) through elkai.

LKH works on integer costs: the matrix is scaled by a power of ten so that its
largest entry is about 1e7, then rounded (micrometres for metre-sized tours,
sub-microsecond for motion times); outlying entries are capped first
(:func:`integer_costs`) so one big-M cost cannot coarsen all the others. The tour is then costed in floats by
:class:`~planner.base.CyclePlanner`, so rounding only affects which tour LKH
prefers among ones within ~1e-7 relative of each other. Asymmetric matrices are
given to LKH as ATSP, which it solves through its own symmetric transformation.

elkai's public ``DistanceMatrix.solve_tsp`` fixes LKH's random seed; we call
the same entry point, ``elkai._elkai.solve_problem``, with ``SEED`` added, so
the seed reaches LKH.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from elkai import _elkai
from numpy.typing import NDArray

from safpick.planner.base import CycleAnswer, CyclePlanner
from safpick.planner.budget import Work
from safpick.planner.types import PickInstance, ProgressCallback

TRIAL_BUDGET = 100
"""Trials per run when ``max_trials`` is not given: LKH's own default is one per node, which on a
whole 10 m row (683 clustered heads) took 79.8 s here for the tour that 50 trials found in 11.0 s
(benchmarks/bench_rows.py --lkh-budget); 100 keeps twice that margin, as only one row and one seed
were timed. A count, not a time limit, so a seed still fixes the tour; the shipped fields' stops
hold at most 57 heads, so stops keep LKH's default. The count used is in the answer's extra."""

INTEGER_RANGE = 1e7
"""Largest scaled cost; keeps sums of up to ~200 edges below LKH's 2^31."""


@dataclass(frozen=True)
class LKHParams:
    runs: int = 1
    """Independent LKH runs (restarts); the best tour is kept."""
    max_trials: int | None = None
    """Trials per run; None is LKH's default, the number of nodes, capped at TRIAL_BUDGET."""
    max_candidates: int = 8
    """Alpha-nearest candidate edges per node. LKH's default is 5; on 300 random 3D
    instances (benchmarks/bench_planners.py) 5 left 3 of 100 at n = 40 up to 0.18%
    above the optimum and 8 closed them, for about 1.5x the time."""

    def __post_init__(self) -> None:
        if not 2 <= self.max_candidates <= 50:  # LKH's default is 5; more than 50 only slows it
            raise ValueError(f"lkh: max_candidates must lie in [2, 50], got {self.max_candidates!r}")
        if self.runs < 1:
            raise ValueError(f"lkh: runs must be >= 1, got {self.runs!r}")
        if self.max_trials is not None and self.max_trials < 1:
            raise ValueError(f"lkh: max_trials must be >= 1, got {self.max_trials!r}")


def integer_costs(matrix: NDArray[np.float64]) -> NDArray[np.int64]:
    """The matrix as integers for LKH and OR-Tools, resolution set by the typical cost.

    A single huge entry (a forbidden move priced at a big M) would otherwise set
    the scale and round every ordinary cost away. Entries are capped at
    ``M x`` the 99th percentile of the off-diagonal costs, where ``M`` is the
    number of nodes: more than any tour of typical edges, so a capped edge stays
    one to avoid. Then a power of ten maps the cap to at most ``INTEGER_RANGE``.
    """
    m = len(matrix)
    off = matrix[~np.eye(m, dtype=bool)]
    typical = float(np.percentile(off, 99)) if off.size else 0.0
    cap = max(typical * m, float(np.max(matrix)) if typical <= 0 else 0.0)
    capped = np.minimum(matrix, cap) if cap > 0 else matrix
    largest = float(np.max(capped))
    scale = 1.0 if largest <= 0 else 10.0 ** math.floor(math.log10(INTEGER_RANGE / largest))
    return np.rint(capped * scale).astype(np.int64)


def trials_per_run(nodes: int, max_trials: int | None) -> int | None:
    """The MAX_TRIALS LKH is given: ``max_trials`` if set; else none (LKH's default, one per node)
    up to TRIAL_BUDGET nodes, and the budget beyond."""
    if max_trials is not None:
        return max_trials
    return None if nodes <= TRIAL_BUDGET else TRIAL_BUDGET


def solve_lkh(
    matrix: NDArray[np.float64],
    symmetric: bool,
    seed: int,
    runs: int,
    max_trials: int | None,
    max_candidates: int = 8,
) -> NDArray[np.int64]:
    m = len(matrix)
    scaled = integer_costs(matrix)
    if symmetric:
        scaled = np.minimum(scaled, scaled.T)  # exact symmetry after rounding
    params = f"RUNS = {runs}\nSEED = {seed + 1}\nMAX_CANDIDATES = {max_candidates}\nPROBLEM_FILE = :stdin:\n"
    trials = trials_per_run(m, max_trials)
    if trials is not None:
        params += f"MAX_TRIALS = {trials}\n"
    kind = "TSP" if symmetric else "ATSP"
    rows = "\n".join(" ".join(map(str, row)) for row in scaled.tolist())
    problem = (
        f"TYPE : {kind}\nDIMENSION : {m}\nEDGE_WEIGHT_TYPE : EXPLICIT\n"
        f"EDGE_WEIGHT_FORMAT : FULL_MATRIX\nEDGE_WEIGHT_SECTION\n{rows}\n"
    )
    order = np.array(_elkai.solve_problem(params, problem), dtype=np.int64) - 1
    return np.roll(order, -int(np.flatnonzero(order == 0)[0]))


class LKHPlanner(CyclePlanner):
    """LKH-3 via elkai, on integer-scaled costs."""

    name = "lkh"
    Params = LKHParams

    def work(self, nodes: int) -> Work:
        # Measured 1.5-4e7 trial x node^2 per second at 40-400 nodes, and 2-3 ms a run besides on
        # small stops (3 ms a run on paper-25) (bench_budget).
        trials = trials_per_run(nodes, self.params.max_trials) or nodes
        return Work(
            seconds=self.params.runs * (trials * nodes**2 / 5e7 + 1.5e-3),
            bytes=8.0 * nodes**2 * 4,
            what=f"runs = {self.params.runs}, {trials} trials a run",
        )

    def solve_cycle(
        self, instance: PickInstance, rng: np.random.Generator, callback: ProgressCallback | None
    ) -> CycleAnswer:
        seed = int(rng.integers(0, 2**31 - 2))
        p = self.params
        cycle = solve_lkh(
            instance.cycle_matrix, instance.is_symmetric, seed, p.runs, p.max_trials, p.max_candidates
        )
        # The trials LKH was given, as a count: a budgeted run says so, though max_trials reads None.
        trials = trials_per_run(len(instance.cycle_matrix), p.max_trials) or len(instance.cycle_matrix)
        return CycleAnswer(
            cycle=cycle, iterations=p.runs, evaluations=p.runs, extra={"trials_per_run": trials}
        )
