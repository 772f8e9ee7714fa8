"""The attention model's training settings (POMO's for the TSP by default), each checked in one line."""

from __future__ import annotations

import typing
from collections.abc import Collection
from dataclasses import dataclass
from typing import ClassVar

from safpick.planner.learned.config import check_ranges, check_types
from safpick.planner.pomo.model import PolicyConfig

DISTRIBUTIONS = ("uniform", "field")

RANGES: dict[str, tuple[float, float]] = {
    "n": (2, 1000),
    "batch": (1, 65536),
    "steps": (1, 10**8),
    "lr": (0, 1),
    "weight_decay": (0, 1),
    "validation_size": (1, 100_000),
    "validate_every": (1, 10**8),
    "checkpoint_every": (1, 10**8),
    "seed": (0, 2**63 - 1),
    "pool_fields": (1, 100_000),
}
"""Valid range of each number of a POMO training configuration (both ends included)."""


@dataclass(frozen=True)
class PomoTrainConfig:
    variant: ClassVar[str] = "pomo"
    """Not a setting: the model a configuration file names with ``variant = "pomo"``."""
    n: int = 40
    batch: int = 64
    steps: int = 20_000
    lr: float = 1e-4
    weight_decay: float = 1e-6
    validation_size: int = 256
    validate_every: int = 200
    checkpoint_every: int = 100
    seed: int = 0
    embed_dim: int = 128
    encoder_layers: int = 6
    heads: int = 8
    feedforward: int = 512
    distribution: str = "uniform"
    """'uniform' (unit-cube points, n each) or 'field' (the bench's field stops, planner.pomo.stops)."""
    objective: str = "length"
    """'length' (tour length) or 'time' (the time objective's matrix; field stops only)."""
    pool_fields: int = 2000
    """Field distribution: seeded fields of each field scenario the training stops come from."""

    def __post_init__(self) -> None:
        check_types(self, _FIELD_TYPES)
        check_ranges(self, RANGES)
        if self.lr <= 0:
            raise ValueError(f"lr must be > 0, got {self.lr!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(f"distribution must be one of {DISTRIBUTIONS}, got {self.distribution!r}")
        if self.objective not in ("length", "time"):
            raise ValueError(f"objective must be 'length' or 'time', got {self.objective!r}")
        if self.objective == "time" and self.distribution != "field":
            raise ValueError("objective 'time' needs distribution = 'field' (a time matrix for each stop)")
        self.policy_config()  # its own checks, named

    def check_unread(self, given: Collection[str]) -> None:
        """Refuse a setting ``given`` (in a configuration file or an option) that this run's
        distribution does not read. Checked on input only: a checkpoint's saved settings are not
        refused, so a run trained before this check still loads, resumes and warm-starts."""
        if self.distribution == "field" and "n" in given:
            raise ValueError(
                f"n = {self.n} is not read with distribution = 'field': a field run's instances are "
                "the stops' own sizes (13 to 68 nodes); leave n out"
            )
        if self.distribution == "uniform" and "pool_fields" in given:
            raise ValueError(
                f"pool_fields = {self.pool_fields} is read only with distribution = 'field'; leave it out"
            )

    def policy_config(self) -> PolicyConfig:
        return PolicyConfig(self.embed_dim, self.encoder_layers, self.heads, self.feedforward)


_FIELD_TYPES: dict[str, type] = typing.get_type_hints(PomoTrainConfig)


def cost_label(config: PomoTrainConfig) -> str:
    """What a run's training cost is, in words: the curves' label."""
    if config.distribution == "uniform":
        return "training tour length (mean)"
    what = "time objective (s)" if config.objective == "time" else "tour length (unit cube)"
    return f"training {what},\nmean of a batch of one stop size"
