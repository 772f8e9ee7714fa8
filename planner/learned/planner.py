"""A planner that keeps the cheapest of the tours a network proposes, as a cycle of the instance.

Points are mapped into the unit cube the way the models are trained (shifted to the origin and
scaled by the largest side, one scale for all axes so the shape is kept), whatever the
scenario's units. With a home, the home is one more node of the tour; for an open path without
home the closed tour is cut at its costliest edge. Every proposed tour is priced under the
instance's own objective (its cost matrix), and ``polish`` runs 2-opt and Or-opt over that
matrix, so a time objective is honoured.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Iterator

import numpy as np
import torch

from safpick.planner.base import CycleAnswer, CyclePlanner
from safpick.planner.budget import Work
from safpick.planner.local_search import local_search
from safpick.planner.normalise import unit_cube
from safpick.planner.types import PickInstance, ProgressCallback, cycle_cost


def start_nodes(nodes: int, starts: int | None) -> torch.Tensor:
    """Multistart's first nodes: every node, or ``starts`` of them spread evenly (distinct, as
    their spacing is at least one node)."""
    if starts is None or starts >= nodes:
        return torch.arange(nodes)
    return torch.from_numpy(np.linspace(0, nodes - 1, starts).round().astype(np.int64))


SAMPLE_BATCH = 1024
"""Tours sampled in one forward pass: 1024 at 1000 nodes hold about 4 GB."""


def cheapest_distinct(
    batches: Iterable[np.ndarray], matrix: np.ndarray, keep: int
) -> tuple[list[np.ndarray], int]:
    """The ``keep`` cheapest distinct cycles of ``batches`` (each (B, M) cycles over ``matrix``),
    cheapest first, the earliest proposed first among equal costs, and how many were proposed."""
    heap: list[tuple[float, int, tuple[int, ...]]] = []  # (-cost, -order, cycle): the dearest on top
    held: set[tuple[int, ...]] = set()
    order = 0
    for cycles in batches:
        costs = matrix[cycles, np.roll(cycles, -1, axis=1)].sum(axis=1)
        for cycle, cost in zip(cycles, costs.tolist(), strict=True):
            order += 1
            if len(heap) == keep and cost >= -heap[0][0]:
                continue  # no cheaper than the dearest held: an equal one came earlier
            key = tuple(cycle.tolist())
            if key in held:
                continue
            held.add(key)
            heapq.heappush(heap, (-cost, -order, key))
            if len(heap) > keep:  # the dearest goes; among equal costs the latest
                held.discard(heapq.heappop(heap)[2])
    ranked = sorted(heap, key=lambda entry: (-entry[0], -entry[1]))
    return [np.array(entry[2], dtype=np.int64) for entry in ranked], order


class NeuralTourPlanner(CyclePlanner):
    """A planner that keeps the cheapest of the tours a network proposes (:meth:`_candidate_batches`,
    over the unit-cube nodes), cut into the instance's cycle, then optionally polished."""

    def _candidate_batches(self, points: torch.Tensor, rng: np.random.Generator) -> Iterator[torch.Tensor]:
        raise NotImplementedError

    def work(self, nodes: int) -> Work:
        # Measured 2.6-4.3e6 sample x node^2 steps per second and 3.1-3.3 kB per sampled node held by
        # the pointer networks; the attention model about 4.6e6 through rl4co (its sampling), and
        # its lean greedy decoder about 1e7 (8 copies from every node at n = 41: 60 ms), which
        # the decoding term over-estimates. Polishing: 2-opt / Or-opt from a nearest-neighbour
        # tour took 1.5 ms at 50 nodes to 0.38 s at 400 on the AMD EPYC, about n^3 / 1.5e8 s at
        # the larger sizes (low at the small ones, as planner.budget's rates err).
        p = self.params
        if p.decode == "multistart":
            k = len(start_nodes(nodes, p.starts)) * p.symmetries
            what = f"decode = 'multistart', starts = {p.starts}, symmetries = {p.symmetries}"
        else:
            k = p.samples if p.decode == "sample" else 1
            what = f"decode = {p.decode!r}, samples = {k}"
        seconds = k * nodes**2 / 5e6
        if p.polish:
            seconds += min(p.polish_top, k) * nodes**3 / 1.5e8
            what += f", polish_top = {p.polish_top}"
        return Work(seconds=seconds, bytes=4096.0 * min(k, SAMPLE_BATCH) * nodes, what=what)

    def solve_cycle(
        self, instance: PickInstance, rng: np.random.Generator, callback: ProgressCallback | None
    ) -> CycleAnswer:
        matrix = instance.cycle_matrix
        coords = instance.points if instance.home is None else np.vstack([instance.home, instance.points])
        proposals = (
            self._to_cycles(tours.numpy(), instance, matrix, instance.point_offset)
            for tours in self._candidate_batches(torch.from_numpy(unit_cube(coords)).float(), rng)
        )
        # polish_top > 1 is refused without polish (LearnedPlannerParams), so it is 1 there.
        ranked, k = cheapest_distinct(proposals, matrix, self.params.polish_top)
        if not self.params.polish:
            return CycleAnswer(cycle=ranked[0], evaluations=k, iterations=len(coords))
        polished = [local_search(matrix, cycle)[0] for cycle in ranked]
        costs = [cycle_cost(matrix, cycle) for cycle in polished]
        best = polished[int(np.argmin(costs))]  # the first of equal costs: the cheaper proposal's
        return CycleAnswer(
            cycle=best, evaluations=k, iterations=len(coords), extra={"polished_tours": len(polished)}
        )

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
