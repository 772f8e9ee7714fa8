"""The parameters every learned planner takes: its model file and how its tours are decoded.

Without torch, so that listing planners and checking a ``name[key=value]`` spec stay fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

DECODES = ("greedy", "sample", "multistart")


@dataclass(frozen=True)
class LearnedPlannerParams:
    """What every learned planner takes: its model file and how its tours are decoded."""

    label: ClassVar[str] = "learned planner"
    """How refusals name the planner."""
    checkpoint: str = ""
    decode: str = "greedy"
    """'greedy', 'sample' (``samples`` tours drawn) or 'multistart' (greedy from ``starts`` first
    nodes on each of ``symmetries`` symmetric copies of the instance, in one batch)."""
    samples: int = 128
    starts: int | None = None
    """Multistart: how many first nodes, spread evenly over the nodes; None: every node (POMO's)."""
    symmetries: int = 8
    """Multistart: how many of the cube's 48 symmetries the instance is decoded under (1: as given)."""
    polish: bool = False
    polish_top: int = 1
    """With ``polish``: how many of the cheapest distinct proposed tours are polished, the cheapest
    polished one kept (1: the best alone). A tour a little longer than the best can sit in a
    deeper 2-opt basin, so polishing a few of a sample's best finds shorter tours than polishing
    its best alone (benchmarks/bench_polish.py)."""

    def __post_init__(self) -> None:
        who = self.label
        if not self.checkpoint:
            raise ValueError(f"{who}: checkpoint must name a trained model file")
        if self.decode not in DECODES:
            raise ValueError(f"{who}: decode must be one of {', '.join(DECODES)}, got {self.decode!r}")
        if self.samples < 1:
            raise ValueError(f"{who}: samples must be >= 1, got {self.samples!r}")
        if self.starts is not None and self.starts < 1:
            raise ValueError(f"{who}: starts must be >= 1 (or None for every node), got {self.starts!r}")
        if self.polish_top < 1:
            raise ValueError(f"{who}: polish_top must be >= 1, got {self.polish_top!r}")
        if self.polish_top > 1 and not self.polish:
            raise ValueError(f"{who}: polish_top = {self.polish_top} polishes nothing without polish = true")
        if self.polish_top > 1 and self.decode == "greedy":
            raise ValueError(
                f"{who}: polish_top = {self.polish_top} needs several proposed tours; greedy proposes one"
            )
        if not 1 <= self.symmetries <= 48:
            raise ValueError(f"{who}: symmetries must lie in 1..48, got {self.symmetries!r}")
