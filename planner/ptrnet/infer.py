"""Sequencing with a trained pointer network: greedy, sampling, optional 2-opt polish.

Points are mapped into the unit cube the way the model was trained (shifted to
the origin and scaled by the largest side, one scale for all axes so the
shape is kept), whatever the scenario's units. With a home, the home is one
more node of the tour; for an open path without home the closed tour is cut at
its costliest edge. ``sample`` draws ``samples`` tours and keeps the cheapest
under the instance's own objective; ``multistart`` decodes greedily from
``starts`` first nodes (every node by default) on ``symmetries`` of the cube's 48
symmetric copies of the instance (planner.learned.symmetry), and keeps the
cheapest likewise: a tour's length depends neither on where it starts nor on a
rotation or reflection, but the network's choices do. ``polish`` then runs
2-opt (and Or-opt) over the instance's cost matrix, so a time objective is
honoured.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from safpick.planner.learned import planner as learned
from safpick.planner.learned.file_cache import cached_by_file
from safpick.planner.learned.planner import NeuralTourPlanner, start_nodes
from safpick.planner.learned.symmetry import symmetric_copies
from safpick.planner.ptrnet.model import ActorConfig, PointerActor
from safpick.planner.ptrnet.params import (  # noqa: F401  (re-exported: where callers found them)
    AC_RL_PTRNET_ABOUT,
    CHECKPOINTS,
    PTRNET_ABOUT,
    SHIPPED_BASELINE,
    SHIPPED_FULL,
    ACRLPtrNetParams,
    PtrNetParams,
)
from safpick.planner.ptrnet.train import load_checkpoint


@dataclass(frozen=True)
class TrainedActor:
    actor: PointerActor
    """The checkpoint's actor, in eval mode."""
    variant: str
    """The model variant it was trained as (planner.ptrnet.train.VARIANTS: "full", "gat", ...)."""


@cached_by_file
def load_trained(path: str) -> TrainedActor:
    """A checkpoint's actor and variant; cached per file and modification time."""
    payload = load_checkpoint(path)
    try:
        actor = PointerActor(ActorConfig(**payload["actor_config"]))
        actor.load_state_dict(payload["actor"])
        variant = str(payload["train_config"]["variant"])
    except (TypeError, ValueError, RuntimeError, KeyError) as exc:
        raise ValueError(f"{path}: checkpoint does not match the model ({type(exc).__name__})") from None
    actor.eval()
    return TrainedActor(actor, variant)


def load_actor(path: str) -> PointerActor:
    """The actor of a checkpoint, in eval mode."""
    return load_trained(path).actor


class PtrNetPlanner(NeuralTourPlanner):
    __doc__ = PTRNET_ABOUT
    name = "ptrnet"
    Params = PtrNetParams

    def __init__(self, **params) -> None:
        super().__init__(**params)
        self.actor = load_actor(self.params.checkpoint)

    def _candidate_batches(self, points: torch.Tensor, rng: np.random.Generator) -> Iterator[torch.Tensor]:
        """The tours (B, M) to keep the best of, for unit-cube ``points`` (M, 3), SAMPLE_BATCH at a
        time: memory stays bounded however many are asked for, and up to SAMPLE_BATCH samples draw
        exactly as one batch would."""
        p = self.params
        generator = torch.Generator().manual_seed(int(rng.integers(0, 2**62)))
        if p.decode == "multistart":  # every start on the first copy, then the next copy
            starts = start_nodes(len(points), p.starts)
            copies = symmetric_copies(points, p.symmetries)
            for lo in range(0, len(copies) * len(starts), learned.SAMPLE_BATCH):
                rows = torch.arange(lo, min(lo + learned.SAMPLE_BATCH, len(copies) * len(starts)))
                with torch.no_grad():  # one pass's rows only: 48 x N copies of N nodes never exist at once
                    yield self.actor(
                        copies[rows // len(starts)], decode="greedy", first=starts[rows % len(starts)]
                    )[0]
            return
        batch = points[None].expand(p.samples if p.decode == "sample" else 1, -1, -1)
        for lo in range(0, len(batch), learned.SAMPLE_BATCH):
            with torch.no_grad():
                yield self.actor(batch[lo : lo + learned.SAMPLE_BATCH], decode=p.decode, generator=generator)[
                    0
                ]


class ACRLPtrNetPlanner(PtrNetPlanner):
    __doc__ = AC_RL_PTRNET_ABOUT
    name = "ac-rl-ptrnet"
    Params = ACRLPtrNetParams

    def __init__(self, **params) -> None:
        super().__init__(**params)
        variant = load_trained(self.params.checkpoint).variant
        if (
            variant != "full"
        ):  # the name promises the paper's model: another variant's results would be mislabelled
            raise ValueError(
                f"{self.params.checkpoint}: a {variant!r} pointer network, not the full AC-RL-PtrNet that "
                "ac-rl-ptrnet names (load any variant with ptrnet[checkpoint=...])"
            )
