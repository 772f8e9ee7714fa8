"""Which trained weights a learned planner runs with, named by content, so a result says what it ran.

A learned planner's parameters name its model file, and the shipped ones leave it at its default,
so two runs with the same parameters can have run different weights (a model retrained into the
same file, another install's copy). A run record carries the file's SHA-256 beside the
parameters; a resumed sweep and a report compare it. No torch: the file is hashed, not loaded.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class WeightsIdentity:
    """A model file and its content's SHA-256."""

    file: str
    """The path the planner read, as its parameters resolved it."""
    sha256: str

    @classmethod
    def of_file(cls, path: Path | str) -> WeightsIdentity:
        digest = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        return cls(file=str(path), sha256=digest.hexdigest())


def planner_weights(name: str, params: dict[str, Any]) -> WeightsIdentity | None:
    """The weights planner ``name`` with ``params`` runs with; None for a planner without trained
    weights. The planner is built (as a sweep's check already does), not run."""
    from safpick import planner
    from safpick.planner.learned.params import LearnedPlannerParams

    resolved = planner.get(name, **params).params
    if not isinstance(resolved, LearnedPlannerParams):
        return None
    return WeightsIdentity.of_file(resolved.checkpoint)
