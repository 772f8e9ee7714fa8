"""The attention-model (POMO) planners' parameters and descriptions, without torch or rl4co.

Kept apart from :mod:`planner.pomo.infer` (which imports rl4co and torch, seconds to load) so
that listing planners and checking a ``name[key=value]`` spec stay fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import ClassVar

from safpick.planner.learned.params import LearnedPlannerParams

CHECKPOINTS = Path(str(files("safpick.planner.pomo") / "checkpoints"))
SHIPPED_CUBE40 = CHECKPOINTS / "cube40" / "model.pt"
SHIPPED_FIELD = CHECKPOINTS / "field" / "model.pt"
SHIPPED_FIELD_TIME = CHECKPOINTS / "field-time" / "model.pt"
"""The shipped weights: each run's best validation checkpoint when its training stopped, short of its
20 000-step schedule (the steps: docs/learned-planner.md)."""

POMO_CUBE40_ABOUT = "Attention model trained POMO-style (rl4co) on uniform unit-cube n = 40; multi-start x8."
POMO_FIELD_ABOUT = (
    "Attention model trained POMO-style (rl4co) on the bench's field stops, reward tour length."
)
POMO_FIELD_TIME_ABOUT = (
    "Attention model trained POMO-style (rl4co) on the bench's field stops, reward the time."
)


@dataclass(frozen=True)
class PomoParams(LearnedPlannerParams):
    label: ClassVar[str] = "pomo-cube40"
    checkpoint: str = str(SHIPPED_CUBE40)
    decode: str = "multistart"
    """'multistart' (POMO's inference, the default), 'greedy' (one tour, from node 0: the home) or
    'sample' (tour i from node i mod M); the first node is always given, never the network's own
    choice, as POMO trains it. As for the pointer networks otherwise."""


UPRIGHT_COUNT = 8
"""The symmetries that keep the vertical (planner.learned.symmetry.UPRIGHT_SYMMETRIES), how many."""


@dataclass(frozen=True)
class PomoFieldParams(PomoParams):
    label: ClassVar[str] = "pomo-field"
    checkpoint: str = str(SHIPPED_FIELD)

    def __post_init__(self) -> None:
        super().__post_init__()
        # The shipped field weights are known to be field-trained, so a trial spec fails here before
        # it runs; any other checkpoint is judged by what it was trained on, when it is loaded.
        if self.checkpoint == type(self).checkpoint and self.symmetries > UPRIGHT_COUNT:
            raise ValueError(
                f"{self.label}: symmetries must lie in 1..{UPRIGHT_COUNT} for a model trained on field "
                f"stops (the upright symmetries), got {self.symmetries!r}"
            )


@dataclass(frozen=True)
class PomoFieldTimeParams(PomoFieldParams):
    label: ClassVar[str] = "pomo-field-time"
    checkpoint: str = str(SHIPPED_FIELD_TIME)
