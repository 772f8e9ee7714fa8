"""The attention-model (POMO) planners' parameters and descriptions, without torch or rl4co.

Kept apart from :mod:`planner.pomo.infer` (which imports rl4co and torch, seconds to load) so
that listing planners and checking a ``name[key=value]`` spec stay fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import ClassVar

from safpick.planner.ptrnet.params import LearnedPlannerParams

CHECKPOINTS = Path(str(files("safpick.planner.pomo") / "checkpoints"))
SHIPPED_CUBE40 = CHECKPOINTS / "cube40" / "model.pt"

POMO_CUBE40_ABOUT = (
    "Attention model trained POMO-style (rl4co) on uniform unit-cube n = 40; multi-start x8; shipped."
)


@dataclass(frozen=True)
class PomoParams(LearnedPlannerParams):
    label: ClassVar[str] = "pomo"
    checkpoint: str = str(SHIPPED_CUBE40)
    decode: str = "multistart"
    """'multistart' (POMO's inference, the default), 'greedy' (one tour from the network's own first
    node) or 'sample'; as for the pointer networks otherwise."""
