"""A planner that keeps the cheapest of the tours a network proposes, as a cycle of the instance.

Points are mapped into the unit cube the way the models are trained (shifted to the origin and
scaled by the largest side, one scale for all axes so the shape is kept), whatever the
scenario's units. With a home, the home is one more node of the tour; for an open path without
home the closed tour is cut at its costliest edge. Every proposed tour is priced under the
instance's own objective (its cost matrix), and ``polish`` runs 2-opt and Or-opt over that
matrix, so a time objective is honoured.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch

from safpick.planner.base import CycleAnswer, CyclePlanner
from safpick.planner.budget import Work
from safpick.planner.local_search import local_search
from safpick.planner.normalise import unit_cube
from safpick.planner.types import PickInstance, ProgressCallback


def start_nodes(nodes: int, starts: int | None) -> torch.Tensor:
    """Multistart's first nodes: every node, or ``starts`` of them spread evenly (distinct, as
    their spacing is at least one node)."""
    if starts is None or starts >= nodes:
        return torch.arange(nodes)
    return torch.from_numpy(np.linspace(0, nodes - 1, starts).round().astype(np.int64))


SAMPLE_BATCH = 1024
"""Tours sampled in one forward pass: 1024 at 1000 nodes hold about 4 GB."""


class NeuralTourPlanner(CyclePlanner):
    """A planner that keeps the cheapest of the tours a network proposes (:meth:`_candidate_batches`,
    over the unit-cube nodes), cut into the instance's cycle, then optionally polished."""

    def _candidate_batches(self, points: torch.Tensor, rng: np.random.Generator) -> Iterator[torch.Tensor]:
        raise NotImplementedError

    def work(self, nodes: int) -> Work:
        # Measured 2.6-4.3e6 sample x node^2 steps per second and 3.1-3.3 kB per sampled node held by
        # the pointer networks; the attention model about 4.6e6 through rl4co (its sampling), and
        # its lean greedy decoder about 1e7 (8 copies from every node at n = 41: 60 ms), which
        # this over-estimates: a budget errs towards refusing.
        p = self.params
        if p.decode == "multistart":
            k = len(start_nodes(nodes, p.starts)) * p.symmetries
            what = f"decode = 'multistart', starts = {p.starts}, symmetries = {p.symmetries}"
        else:
            k = p.samples if p.decode == "sample" else 1
            what = f"decode = {p.decode!r}, samples = {k}"
        return Work(seconds=k * nodes**2 / 5e6, bytes=4096.0 * min(k, SAMPLE_BATCH) * nodes, what=what)

    def solve_cycle(
        self, instance: PickInstance, rng: np.random.Generator, callback: ProgressCallback | None
    ) -> CycleAnswer:
        matrix = instance.cycle_matrix
        coords = instance.points if instance.home is None else np.vstack([instance.home, instance.points])
        keep = self.params.polish_top if self.params.polish else 1
        kept: dict[tuple[int, ...], float] = {}  # the ``keep`` cheapest distinct cycles so far
        k = 0
        for tours in self._candidate_batches(torch.from_numpy(unit_cube(coords)).float(), rng):
            cycles = self._to_cycles(tours.numpy(), instance, matrix, instance.point_offset)
            edges = matrix[cycles, np.roll(cycles, -1, axis=1)]
            for cycle, row in zip(cycles, edges, strict=True):
                cost = float(np.sum(row))  # as cycle_cost sums it
                if len(kept) < keep or cost < max(kept.values()):
                    kept.setdefault(tuple(int(v) for v in cycle), cost)
                    if len(kept) > keep:  # drop the dearest; on a tie the later one, so the first tour wins
                        del kept[max(reversed(kept), key=kept.__getitem__)]
            k += len(cycles)
        ranked = sorted(kept, key=kept.__getitem__)  # stable: among equal costs, the earliest proposed
        best = np.array(ranked[0], dtype=np.int64)
        if self.params.polish:
            best_cost = np.inf
            for cycle in ranked:
                polished, _ = local_search(matrix, np.array(cycle, dtype=np.int64))
                cost = float(np.sum(matrix[polished, np.roll(polished, -1)]))
                if cost < best_cost:
                    best, best_cost = polished, cost
        return CycleAnswer(cycle=best, evaluations=k, iterations=len(coords))

    @staticmethod
    def _to_cycles(orders: np.ndarray, instance: PickInstance, matrix: np.ndarray, offset: int) -> np.ndarray:
        """Each order (B, M) of the network's nodes as a cycle over the matrix's nodes from node 0."""
        orders = orders.astype(np.int64)
        dummy_start = instance.home is None and offset != 0  # an open path without home
        if dummy_start:  # cut the closed tour at its costliest edge, after a dummy node 0
            orders = orders + 1
            first = np.argmax(matrix[orders, np.roll(orders, -1, axis=1)], axis=1) + 1
        else:  # coordinates are the cycle's nodes already
            first = np.argmax(orders == 0, axis=1)
        steps = np.arange(orders.shape[1])
        cycles = np.take_along_axis(orders, (steps + first[:, None]) % orders.shape[1], axis=1)
        if dummy_start:
            cycles = np.hstack([np.zeros((len(cycles), 1), dtype=np.int64), cycles])
        return cycles
