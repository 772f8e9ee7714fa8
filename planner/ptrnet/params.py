"""The pointer-network planners' parameters and one-line descriptions, without torch.

Kept apart from :mod:`planner.ptrnet.infer` (which imports torch, seconds to load)
so that listing planners and checking a ``name[key=value]`` spec stay fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import ClassVar

from safpick.planner.learned.params import LearnedPlannerParams

# Shipped as package data: the exported weights of the best validation checkpoint of each training run.
CHECKPOINTS = Path(str(files("safpick.planner.ptrnet") / "checkpoints"))
SHIPPED_BASELINE = CHECKPOINTS / "baseline" / "model.pt"
SHIPPED_FULL = CHECKPOINTS / "full" / "model.pt"

PTRNET_ABOUT = "Pointer network (Bahdanau attention, LSTM critic), the paper's baseline; shipped checkpoint."
AC_RL_PTRNET_ABOUT = (
    "AC-RL-PtrNet (DEMA attention, Group C pruning, enhanced critic), the paper's model; shipped."
)


@dataclass(frozen=True)
class PtrNetParams(LearnedPlannerParams):
    label: ClassVar[str] = "ptrnet"
    checkpoint: str = str(SHIPPED_BASELINE)


@dataclass(frozen=True)
class ACRLPtrNetParams(PtrNetParams):
    label: ClassVar[str] = "ac-rl-ptrnet"
    checkpoint: str = str(SHIPPED_FULL)
