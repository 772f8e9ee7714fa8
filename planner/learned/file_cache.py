"""A model file read once per content on disk: cached by resolved path and modification time.

Planners are built per stop and per run, so each learned planner reads its checkpoint through this
cache; a file rewritten in place (a training's new export) has a new modification time and is read
again.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache, wraps
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def cached_by_file(load: Callable[[str], T]) -> Callable[[str], T]:
    """``load(path)``, cached per resolved file and modification time (the 8 latest)."""

    @lru_cache(maxsize=8)
    def cached(path: str, stamp: int) -> T:
        return load(path)

    @wraps(load)
    def by_file(path: str) -> T:
        resolved = Path(path).resolve()
        stamp = resolved.stat().st_mtime_ns if resolved.exists() else 0  # a missing file: load says so
        return cached(str(resolved), stamp)

    return by_file
