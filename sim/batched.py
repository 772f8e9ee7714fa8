"""Statistics of consecutive rollouts joined into one array, equal to the bit to taking them one by one.

The executor rolls out thousands of short trajectories a stop (every 10 ms of a wait is one) and
takes their statistics together, so that numpy's per-call cost is paid once for many. Peaks and
counts come out the same whichever way they are grouped; a floating-point sum does not, so every
sum is taken over each rollout's own steps and added to the running total in rollout order, as the
executor once did after each rollout (results.csv is compared bit for bit with the first stage's).
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray


def add_per_rollout(total: float, values: NDArray, bounds: NDArray, scale: float = 1.0) -> float:
    """``total`` plus, rollout after rollout, ``float(sum(values[a:b]) * scale)``; ``bounds`` holds
    each rollout's first step and, last, the number of steps (rows of ``values``)."""
    for a, b in itertools.pairwise(bounds):
        total += float(np.sum(values[a:b]) * scale)
    return total


def add_rows_per_rollout(total: NDArray, values: NDArray, bounds: NDArray) -> NDArray:
    """Column sums (as ``np.sum(values[a:b], axis=0)``) added to ``total`` rollout after rollout."""
    for a, b in itertools.pairwise(bounds):
        total = total + np.sum(values[a:b], axis=0)
    return total
