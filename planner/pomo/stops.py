"""Training on the bench's own field stops: the stops as the planner sees them, batches, costs.

A stop's nodes are the home and the reachable heads in the arm frame (home first), mapped into
the unit cube as the planners map them (planner.normalise: shifted, one scale for all
axes), with the time objective's matrix over the same nodes in seconds. The simulator builds them
(sim.stop_pool); this module only needs their arrays, grouped by node count.

A batch shares one node count, drawn in proportion to how many stops have it, and each stop in it
is turned by one of the 8 symmetries that keep the vertical (x and y reflected or swapped): they
leave a tour's length and, for the Cartesian timing's arch moves (lift, straight traverse,
descent), its time unchanged, so the stop's own matrix still prices the turned copy, while a
field's up and down is not a symmetry of the problem.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch

from safpick.planner.learned.symmetry import UPRIGHT_SYMMETRIES, apply_symmetry
from safpick.planner.normalise import unit_cube_batch


@dataclass
class TrainingStops:
    points: dict[int, torch.Tensor]
    """(k, n, 3) unit-cube nodes of the stops with n nodes."""
    time: dict[int, torch.Tensor]
    """(k, n, n) the time objective's matrix of each (s)."""
    key: str = ""
    """What the stops were drawn from (sim.stop_pool.pool_key), recorded in the checkpoints so that
    a resumed run is refused when the scenario files now draw other stops."""

    @classmethod
    def of(
        cls, coords: Mapping[int, np.ndarray], time: Mapping[int, np.ndarray], key: str = ""
    ) -> TrainingStops:
        """From arm-frame nodes (metres) and time matrices grouped by node count (sim.stop_pool)."""
        if not coords:
            raise ValueError("no stops to train on (the pool is empty)")
        points = {
            int(n): torch.from_numpy(unit_cube_batch(c.astype(np.float64))).float() for n, c in coords.items()
        }
        matrices = {int(n): torch.from_numpy(np.asarray(t, dtype=np.float32)) for n, t in time.items()}
        return cls(points, matrices, key)

    @property
    def sizes(self) -> list[int]:
        return sorted(self.points)

    @property
    def count(self) -> int:
        return sum(len(p) for p in self.points.values())

    def draw(self, batch: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """``batch`` stops of one node count, each under a random upright symmetry: points (B, n, 3)
        and their matrices (B, n, n)."""
        sizes = self.sizes
        weights = torch.tensor([len(self.points[n]) for n in sizes], dtype=torch.float64)
        n = sizes[int(torch.multinomial(weights, 1, generator=generator))]
        pick = torch.randint(len(self.points[n]), (batch,), generator=generator)
        turn = torch.randint(len(UPRIGHT_SYMMETRIES), (batch,), generator=generator)
        return upright_turn(self.points[n][pick], turn), self.time[n][pick]


def upright_turn(points: torch.Tensor, turn: torch.Tensor) -> torch.Tensor:
    """Points (B, n, 3) each under upright symmetry ``turn[b]`` (an index into UPRIGHT_SYMMETRIES)."""
    out = points.clone()
    for k, index in enumerate(UPRIGHT_SYMMETRIES):
        chosen = turn == k
        if chosen.any():
            out[chosen] = apply_symmetry(points[chosen], index)
    return out


def matrix_tour_cost(
    matrices: torch.Tensor, tours: torch.Tensor, which: torch.Tensor | None = None
) -> torch.Tensor:
    """Closed-tour cost (R,) of tours (R, n), tour r over matrix ``which[r]`` of (B, n, n) (default:
    tour r over matrix r)."""
    following = torch.roll(tours, -1, dims=1)
    which = torch.arange(len(tours), device=tours.device) if which is None else which
    return matrices[which[:, None], tours, following].sum(dim=1)


def rollout_costs(matrices: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """Cost of each multi-start rollout (S * B, n) over its instance's matrix (B, n, n): rl4co lays
    rollouts out start-major, rollout ``s * B + b`` being instance b's (no copy of the matrices)."""
    instances = len(matrices)
    which = torch.arange(instances, device=actions.device).repeat(len(actions) // instances)
    return matrix_tour_cost(matrices, actions, which)
