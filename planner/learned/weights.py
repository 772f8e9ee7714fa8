"""Which trained weights a learned planner runs with, named by content, so a result says what it ran.

A learned planner's parameters name its model file, and the shipped ones leave it at its default,
so two runs with the same parameters can have run different weights (a model retrained into the
same file). A run record carries the file's SHA-256 beside the parameters; a resumed sweep and a
report compare the SHA-256 alone, so the same weights installed elsewhere are the same weights.
The module imports no torch and hashes the file without loading it; naming a learned planner's
file (:func:`planner_weights`) builds the planner, which imports its network's code.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

_SHA256 = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class WeightsIdentity:
    """A model file and its content's SHA-256."""

    file: str
    """``safpick/...`` for a file shipped in the package (the same on every install), else the
    file's absolute path."""
    sha256: str

    def __post_init__(self) -> None:
        if not _SHA256.fullmatch(self.sha256):
            raise ValueError(f"sha256 must be 64 lowercase hex digits, got {self.sha256!r}")

    @classmethod
    def of_file(cls, path: Path | str) -> WeightsIdentity:
        """The file's identity; a file that cannot be read is a one-line ``ValueError`` naming it."""
        digest = hashlib.sha256()
        try:
            with open(path, "rb") as f:
                for block in iter(lambda: f.read(1 << 20), b""):
                    digest.update(block)
        except OSError as exc:
            raise ValueError(f"{path}: cannot read the model file ({exc.strerror or exc})") from None
        return cls(file=_shown(Path(path)), sha256=digest.hexdigest())


def _shown(path: Path) -> str:
    """How a record names the file: shipped weights by their place in the package, so that results
    shared between machines do not carry one machine's install path."""
    from importlib.resources import files

    package = Path(str(files("safpick.planner"))).resolve().parent  # safpick itself has no __init__
    resolved = path.resolve()
    if resolved.is_relative_to(package):
        return "safpick/" + resolved.relative_to(package).as_posix()
    return str(resolved)


def planner_checkpoint(name: str, params: dict[str, Any]) -> Path | None:
    """The model file planner ``name`` with ``params`` reads; None for a planner without trained
    weights. The planner is built (as a sweep's check already does), not run."""
    from safpick import planner
    from safpick.planner.learned.params import LearnedPlannerParams

    resolved = planner.get(name, **params).params
    return Path(resolved.checkpoint) if isinstance(resolved, LearnedPlannerParams) else None


def planner_weights(name: str, params: dict[str, Any]) -> WeightsIdentity | None:
    """The weights planner ``name`` with ``params`` runs with; None for a planner without trained
    weights."""
    checkpoint = planner_checkpoint(name, params)
    return None if checkpoint is None else WeightsIdentity.of_file(checkpoint)
