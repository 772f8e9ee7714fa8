"""The parameters every learned planner takes: its model file and how its tours are decoded.

Without torch, so that listing planners and checking a ``name[key=value]`` spec stay fast.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import ClassVar

DECODES = ("greedy", "sample", "multistart")
READ_BY = {"samples": "sample", "starts": "multistart", "symmetries": "multistart"}
"""The decoding that reads each decoding setting (greedy reads none)."""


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
        self._refuse_unused()

    def _refuse_unused(self) -> None:
        """A decoding setting changed from its default where the decode does not read it (samples
        with multistart, symmetries with greedy) would silently do nothing: refuse it."""
        for name, reader in READ_BY.items():
            default = next(f.default for f in fields(self) if f.name == name)
            if self.decode != reader and getattr(self, name) != default:
                raise ValueError(
                    f"{self.label}: {name} = {getattr(self, name)!r} does nothing with decode = "
                    f"{self.decode!r}; it is read by decode = {reader!r}"
                )
